"""Hosoda & Asada's experiment: a 4-DoF arm finds its own redundancy and spares it.

Two runs, as in the paper's §3.2:

- ``case1``: the adaptive visual servo without redundancy detection. The posture
  task Q = (θ₃ + π/3)² is in the stack too, below the servo, but the servo never
  spares anything (its estimate keeps full rank), so the posture gets no room and
  θ₃ stays away from −π/3.
- ``case2``: the same servo with detection; once the estimate has converged it
  finds one redundant direction and spares it, and the posture drives θ₃ to −π/3
  while the image error stays as small as in case 1.

Setup (paper §3.1; the arm and cameras: robots/arm4dof/README.md): ρ = 0.8,
P(0) = I, Ĵ(0) = 100·[I; I], two points on the hand seen by two cameras (8
features), the points moving on a circle of 0.1 m diameter, 5 s a turn, 10 turns;
K = 10 1/s, damping 20 px/rad, posture gain 1 1/s; sampling period 33 ms (video
rate) by default.

Two choices the paper leaves open, measured on this rig (see docs/summary.md):

- ``gap = 0.02``: the gap detector's threshold (also the library's default).
  σ₃/σ₂ of the true feature Jacobian is only 0.05–0.07 here, so 0.05 latches a
  second, false direction.
- ``probe = 0.05`` rad/s: a ±probe/K excitation of the posture on alternate control
  steps (``sparedof.tasks.AlternatingDither``; why, and what it costs:
  docs/notes/excitation.md). ``--param probe=0`` turns it off.

    sparedof run tasks/paper_4dof.py --param case=2 --param detector=pivot --param dt=0.01
    sparedof run tasks/paper_4dof.py --param fault_joint=joint2 --param fault_at=15
    sparedof run tasks/paper_4dof.py --param case=2 --param sensor=image --param outliers=0.05

``feedforward=1`` adds the target's image velocity to the paper's eq. (3) law
(u = Ĵ⁺ (K e + ẋ_d)): the servo no longer lags the circle. ``sensor=image`` measures
the features through rendered frames and a blob tracker (``sparedof.imaging``);
``outliers``, ``outlier_px``, ``missing`` and ``occlude`` inject tracker faults
(``sparedof.faults``).

A joint fault (``fault_joint``) brakes (or unpowers) that joint from ``fault_at`` on:
the plant ignores its command, and the estimator has to notice by itself.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from sparedof.scenario import JointGoal, Param, Run, Scenario
from sparedof.sensing import FAULT_PARAMETERS, SENSOR_PARAMETERS

DESCRIPTION = (
    "Hosoda & Asada's 4-DoF arm tracking a circle with two cameras: case 1 without "
    "redundancy detection, case 2 with it and the posture task Q = (θ3 + π/3)²."
)

JOINTS = ("joint1", "joint2", "joint3", "joint4")

PARAMETERS: dict[str, Any] = {
    "case": Param("both", "", "1: no detection, 2: with it + posture", choices=("1", "2", "both")),
    "dt": Param(0.033, "s", "control and camera period", low=1e-4, high=1.0),
    "duration": Param(50.0, "s", "simulated time (10 turns of 5 s)", low=0.0),
    "detector": Param(
        "gap", "", "redundancy detector of case 2", choices=("gap", "pivot", "certified")
    ),
    "covariance": Param("ud", "", "ud (Bierman) or plain (eq. 5)", choices=("ud", "plain")),
    "rho": Param(0.8, "", "forgetting factor of the estimator", low=0.0, high=1.0),
    "gain": Param(10.0, "1/s", "servo gain K", low=0.0),
    "damping": Param(20.0, "px/rad", "damped least squares of the servo level", low=0.0),
    "posture_gain": Param(1.0, "1/s", "gain of the posture task Q = (θ3 - goal)²", low=0.0),
    "gap": Param(0.02, "", "gap detector: latch when σ_{r+1} / σ_r < gap", low=0.0, high=1.0),
    "probe": Param(0.05, "rad/s", "alternating excitation of the posture (0: none)", low=0.0),
    "theta3_goal": Param(-math.pi / 3, "rad", "the posture task's goal for θ3"),
    "solver": Param("pinv", "", "stack resolution", choices=("pinv", "qp")),
    "limits": Param(False, "", "add joint-limit avoidance (not in the paper)"),
    "noise_px": Param(0.0, "px", "camera noise, standard deviation", low=0.0),
    "quantize_px": Param(0.0, "px", "pixel grid of the camera (0: none)", low=0.0),
    "seed": Param(0, "", "seed of the camera noise"),
    "fault_joint": Param("", "", "a joint that fails (empty: none)", choices=("", *JOINTS)),
    "fault_at": Param(25.0, "s", "when the joint fails", low=0.0),
    "fault_mode": Param("lock", "", "lock: braked, free: unpowered", choices=("lock", "free")),
    "repair_at": Param(0.0, "s", "when the failed joint works again (0: never)", low=0.0),
    "guard": Param(True, "", "find stuck joints from the encoders and hold them (JointGuard)"),
    "feedforward": Param(False, "", "feed the target's image velocity forward (paper: no, eq. 3)"),
    "outlier_gate": Param(True, "", "reject feature points the prediction cannot explain"),
    "estimator_noise_px": Param(0.0, "px", "feature noise the estimator is told (0: online)",
                                low=0.0),
    **SENSOR_PARAMETERS,
    **FAULT_PARAMETERS,
}  # fmt: skip

SERVO = "servo"
POSTURE = "posture"
THETA3 = "joint3"


def _case(params: dict[str, Any], detect: bool) -> Run:
    from sparedof.estimation import CertifiedEstimator, JacobianEstimator
    from sparedof.features import paper_rig
    from sparedof.resolve import Stack
    from sparedof.sensing import make_sensor
    from sparedof.sim import Simulation, TaskTruth
    from sparedof.tasks import AdaptiveVisualServo, AlternatingDither, JointLimits, Posture
    from sparedof.tasks.joint_guard import JointGuard

    rig = paper_rig()
    robot = rig.robot
    n = robot.nv
    sensor = make_sensor(rig.features, params, seed=params["seed"])
    prior = 100.0 * np.vstack([np.eye(n), np.eye(n)])  # the paper's Ĵ(0), P(0) = I
    estimator: Any
    if detect and params["detector"] == "certified":
        estimator = CertifiedEstimator(
            prior, rho=params["rho"], P0=np.eye(n), covariance=params["covariance"]
        )
    else:
        options = {"gap": params["gap"]} if detect and params["detector"] == "gap" else {}
        estimator = JacobianEstimator(
            prior,
            rho=params["rho"],
            P0=np.eye(n),
            covariance=params["covariance"],
            detector=params["detector"] if detect else None,
            noise_px=params["estimator_noise_px"] or None,
            **options,
        )
    servo = AdaptiveVisualServo(
        sensor,
        rig.target,
        estimator,
        gain=params["gain"],
        damping=params["damping"],
        seed=params["seed"],
        name=SERVO,
        feedforward=params["feedforward"],
        outlier_gate=params["outlier_gate"],
    )
    posture = AlternatingDither(
        Posture(robot, {THETA3: params["theta3_goal"]}, gain=params["posture_gain"], name=POSTURE),
        params["probe"],
        params["dt"],
    )
    limits = [JointLimits(robot)] if params["limits"] else []
    # the guard pauses the detection of an estimator that can pause it while a joint is held
    pausable = [estimator] if hasattr(estimator, "pause_detection") else []
    guard = [JointGuard(robot, params["probe"] or 0.05, estimators=pausable)]
    guard = guard if params["guard"] else []
    stack = Stack([*guard, servo, posture], limits=limits, solver=params["solver"])
    path = np.array([rig.path(t) for t in np.linspace(0.0, rig.path.period, 121)])
    name = "case2" if detect else "case1"
    sim = Simulation(
        robot,
        stack,
        dt=params["dt"],
        q0=rig.q0,
        events=_faults(params),
        truth=[TaskTruth(SERVO, rig.features, rig.target)],
        meta={"name": name, "path": path, "case": 2 if detect else 1},
    )
    return Run(
        name=name,
        simulation=sim,
        duration=params["duration"],
        description=(
            f"case 2: detection ({params['detector']}) + posture"
            if detect
            else "case 1: no detection (posture gets no room)"
        ),
        primary=SERVO,
        joint_goals=[JointGoal(THETA3, params["theta3_goal"], tol=0.01, key="theta3")],
        after_s=1.0,
        label=name,
    )


def _faults(params: dict[str, Any]) -> list[Any]:
    """The JointFault (and JointRepair) events the parameters ask for."""
    from sparedof.sim import JointFault, JointRepair

    joint = params["fault_joint"]
    if not joint:
        return []
    events: list[Any] = [JointFault(params["fault_at"], joint, params["fault_mode"])]
    if params["repair_at"] > params["fault_at"]:
        events.append(JointRepair(params["repair_at"], joint))
    return events


def build(params: dict[str, Any]) -> Scenario:
    """The runs the ``case`` parameter asks for (both by default)."""
    runs = []
    if params["case"] in ("1", "both"):
        runs.append(_case(params, detect=False))
    if params["case"] in ("2", "both"):
        runs.append(_case(params, detect=True))
    return Scenario(runs=runs, name="paper_4dof")


def figures(logs: dict[str, Any], out: Path, formats: Sequence[str] = ("png",)) -> list[Path]:
    """fig2, fig3 and detection, once per format (the paper's figures, the detector's view);
    with ``detector=certified``, evidence too (``sparedof.plots.evidence``)."""
    from sparedof.plots.evidence import evidence_figure
    from sparedof.plots.paper import paper_figures

    written = paper_figures(logs, out, formats=formats)
    return written + evidence_figure(logs, out / "evidence.png", formats=formats)
