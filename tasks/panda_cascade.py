"""The Panda cascade: sub-controllers that find their redundancy and spare it down a stack.

The paper's closing promise, on a 7-DoF Franka Panda: "At first, only the first
subtask controller is working, then it finds out its redundancy. Then it will spare
the redundancy with second subtask controller, and so on."

The stack, top to bottom (joint limits throughout: hard QP bounds with
``solver=qp``, avoidance and saturation with ``pinv``):

1. ``hand``: an adaptive visual servo on a point of the hand (4 features, two fixed
   cameras), tracking a small circle. Rank 3: it should find 7 − 3 = 4 redundant
   directions by itself.
2. ``hand2``: a second adaptive visual servo on another hand point, 0.2 m away (the
   two points sit at the ends of a crossbar on the hand).
   Its target follows the circle too, and swings ±``sweep_deg`` about the vertical
   (the crossbar turns), so it has work of its own. It acts only in the 4 directions
   level 1 spared; there its rank is 2 (with one hand point held, the other can only
   swing about it), so it finds its own redundancy within that space: 2 directions.
3. ``posture``: a posture task (elbow up, wrist centred, near the start otherwise)
   in the 2 directions that are left, with a small multisine beside it in the same
   level (``dither``): persistent excitation of what is spared.

The cascade of dimensions is 7 → 4 → 2 → 0. A recorder at the bottom of the stack
(``cascade``, zero Jacobian: it commands nothing) logs, at every step, the free
space each level leaves and the angle between each adaptive level's detected null
space and the true one from Pinocchio *within the space the level was given*
(ground truth is read for this report only; no controller sees it).

Estimators (``detector``):

- ``certified`` (default): the library's defaults, as in ``tasks/urdf_swap.py``: each
  servo's ``CertifiedEstimator`` starts from no prior (Ĵ(0) = 0) and identifies its
  Jacobian by small exploratory motions first (the targets hold still meanwhile,
  ``probe``), then spares only what its evidence certifies. ``prior``, ``rho``,
  ``P0`` and ``d_max`` default to the library's values. What it finds today (level 1
  mostly nothing, level 2 nothing) and why: docs/notes/discovery.md, "Defaults".
- ``gap``: the gap detector with the settings this scenario was tuned with (a
  ``probe`` level that excites every joint for ``probe_time`` s while the servos are
  off, ``gap``, ``release_ratio``, ``track_gap``, and :data:`GAP_TUNED`), kept to
  compare: it finds 7 → 4 → 2 → 0 noise-free.

    sparedof run tasks/panda_cascade.py --out out/cascade           # pinv and qp
    sparedof run tasks/panda_cascade.py --param detector=gap --param prior=1000 \\
        --param rho=0.8 --param d_max=1e7                           # the tuned gap detector
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from sparedof.report import rms_after
from sparedof.scenario import Param, Run, Scenario
from sparedof.tasks.base import State, Task

DESCRIPTION = (
    "Franka Panda, 3-level cascade of sub-controllers: adaptive hand servo (4 redundant "
    "directions to find), second adaptive hand servo in what it spares (2), posture in "
    "the rest; joint limits throughout; the library's default estimators."
)

PARAMETERS: dict[str, Any] = {
    "solver": Param("both", "", "resolution (both: a run each)", choices=("pinv", "qp", "both")),
    "qp_solver": Param("osqp", "", "the QP solver of qpsolvers used by qp"),
    "dt": Param(0.02, "s", "control and camera period", low=1e-4, high=1.0),
    "duration": Param(20.0, "s", "simulated time (4 turns of the circle after the probe)", low=0.0),
    "detector": Param("certified", "", "certified: the library's defaults; gap: the earlier "
                      "tuned gap detector", choices=("certified", "gap")),
    "probe": Param(True, "", "identification phase first (the targets hold still meanwhile)"),
    "probe_time": Param(1.0, "s", "gap only: length of that phase (the servos are off, but learn)",
                        low=0.0),
    "probe_amplitude": Param(0.3, "rad/s", "gap only: probe speed per joint", low=0.0),
    "probe_frequency": Param(3.0, "Hz", "lowest frequency of the dither's (and probe's) multisine",
                             low=0.0),
    "prior": Param(0.0, "px/rad", "initial estimate Ĵ(0) = prior · [I₄ 0] (0: none, identify)"),
    "rho": Param(0.95, "", "forgetting factor of the control estimate", low=0.0, high=1.0),
    "P0": Param(1e4, "rad⁻²", "initial covariance P(0) = P0 · I", low=0.0),
    "d_max": Param(0.0, "rad⁻²", "clamp of the UD pivots (0: the library's)", low=0.0),
    "gap": Param(0.05, "", "gap only: threshold σ_{r+1}/σ_r", low=0.0, high=1.0),
    "release_ratio": Param(1.0, "", "gap only: release threshold (estimation.detectors)", low=0.0),
    "track_gap": Param(0.3, "", "gap only: re-estimate latched directions while σ_{r+1}/σ_r < "
                       "this", low=0.0),
    "intersect_deg": Param(10.0, "deg", "tolerance of span(Z1) ∩ span(N2)", low=0.0),
    "gain": Param(5.0, "1/s", "level 1 gain (10: half the lag, twice the scatter)", low=0.0),
    "gain2": Param(10.0, "1/s", "level 2 gain", low=0.0),
    "damping": Param(20.0, "px/rad", "damped least squares of the servo levels", low=0.0),
    "posture_gain": Param(2.0, "1/s", "gain of the posture task", low=0.0),
    "dither": Param(0.1, "rad/s", "persistent excitation beside the posture (0: none)", low=0.0),
    "bar": Param(0.1, "m", "hand points at ±bar on a crossbar along the hand's y", low=0.0),
    "sweep_deg": Param(5.0, "deg", "the crossbar's swing about the vertical (level 2's work)"),
    "sweep_period": Param(4.0, "s", "period of that swing", low=1e-3),
    "diameter": Param(0.1, "m", "target circle", low=0.0),
    "period": Param(5.0, "s", "time per turn of the circle", low=1e-3),
    "noise_px": Param(0.0, "px", "camera noise, standard deviation", low=0.0),
    "seed": Param(0, "", "seed of the camera noise"),
    "feedforward": Param(False, "", "feed the targets' image velocity forward (tuned without)"),
}  # fmt: skip

#: the settings besides ``detector=gap`` the earlier version of this scenario was tuned
#: with (its other gap-only parameters keep their defaults); the library's defaults
#: are the others
GAP_TUNED: dict[str, Any] = {"detector": "gap", "prior": 1000.0, "rho": 0.8, "d_max": 1e7}

HAND, HAND2, POSTURE, MONITOR = "hand", "hand2", "posture", "cascade"
FRAME = "panda_hand_tcp"
#: the two hand points are at ±``bar`` m along the TCP frame's y (a crossbar on the hand)
#: start: the Panda's usual "ready" pose, rad
Q0 = (0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785)
#: posture: elbow up (joint 3 rolled to +0.3 rad puts the elbow above the shoulder-wrist
#: line), wrist centred (joint 7 at the middle of its range), the rest as at the start
POSTURE_GOAL = (0.0, -0.785, 0.3, -2.356, 0.0, 1.571, 0.0)


class HeldPath:
    """A path that holds its start for ``hold`` s, then runs: ``path(max(0, t − hold))``."""

    def __init__(self, path: Any, hold: float) -> None:
        self.path = path
        self.hold = float(hold)

    def __call__(self, t: float) -> np.ndarray:
        return np.asarray(self.path(max(0.0, t - self.hold)), dtype=float)


class SweptPath:
    """``path(t)`` plus the lever ``d`` turned about the vertical by ±``amplitude_deg``.

    ``SweptPath(path, d, ...)(t) = path(t) + (R_z(φ(t)) − I) d``, with
    φ(t) = amplitude · sin(2π (t − hold) / period) after ``hold`` (0 before): the
    point at ``p1 + d`` follows ``p1``'s path while the bar ``d`` swings.
    """

    def __init__(
        self, path: Any, d: np.ndarray, amplitude_deg: float, period: float, hold: float
    ) -> None:
        self.path = path
        self.d = np.asarray(d, dtype=float)
        self.amplitude = np.radians(amplitude_deg)
        self.period = float(period)
        self.hold = float(hold)

    def __call__(self, t: float) -> np.ndarray:
        phi = self.amplitude * np.sin(2 * np.pi * max(0.0, t - self.hold) / self.period)
        c, s = np.cos(phi), np.sin(phi)
        d = self.d
        turned = np.array([c * d[0] - s * d[1], s * d[0] + c * d[1], d[2]])
        return np.asarray(self.path(t), dtype=float) + turned - d


def svd(A: np.ndarray) -> np.ndarray:
    """Singular values of A, descending."""
    return np.linalg.svd(A, compute_uv=False)


def _trailing(A: np.ndarray, k: int) -> np.ndarray:
    """The k right singular vectors of A with the smallest singular values (n, k)."""
    if k == 0:
        return np.zeros((A.shape[1], 0))
    _, _, Vt = np.linalg.svd(A, full_matrices=True)
    return Vt[A.shape[1] - k :].T


def angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    """Largest angle from span(a) to span(b), deg: 0 iff span(a) ⊆ span(b) (NaN if a is empty).

    With dim a = dim b this is the largest principal angle between the two; with
    dim a < dim b it says how far the detected directions are from lying in the truth.
    """
    from sparedof.subspace import largest_angle_deg

    angle = largest_angle_deg(a, b) if a.shape[1] <= b.shape[1] else None
    return float("nan") if angle is None else angle


class CascadeRecorder(Task):
    """Records the cascade at every step; commands nothing (zero Jacobian, zero error).

    It sits at the bottom of the stack and reads, after each solve, the stack's
    report (free space Z_k of each level) and, for the report only, the true feature
    Jacobians of the adaptive levels from Pinocchio.

    Metrics (one entry per level in ``levels``):

    - ``dims``: dim Z_k, the free space left after the level (joint directions);
    - ``given``: dim Z_{k−1}, the space the level was given;
    - ``count``: directions the level spared (= ``dims`` for an adaptive level);
    - ``true_count``: dim Z_{k−1} − rank(J_true Z_{k−1}) with the true free space of
      the levels above (what it should spare);
    - ``angle``: from the detected free space Z_k to the true null space of the
      level within the space it was given, Z_{k−1}·null(J_true Z_{k−1}) (the largest
      principal angle; with fewer directions detected than true, how far they are
      from lying in it), deg; NaN when nothing is spared.
    """

    def __init__(self, n: int, levels: list[tuple[str, Any]], name: str = MONITOR) -> None:
        super().__init__(name, gain=0.0, damping=0.0)
        self.n = n
        self.levels = levels  # (task name, true features or None for a model task)
        self.stack: Any = None
        self._J = np.zeros((1, n))
        self._e = np.zeros(1)
        self._q = np.zeros(n)
        L = len(levels)
        self._out = {k: np.full(L, np.nan) for k in ("dims", "given", "count", "true_count")}
        self._out["angle"] = np.full(L, np.nan)

    def observe(self, state: State) -> None:
        self._q = np.array(state.q, dtype=float)

    def error(self, state: State) -> np.ndarray:
        return self._e

    def jacobian(self, state: State) -> np.ndarray:
        return self._J

    def metrics(self) -> dict[str, Any]:
        from sparedof.sim import TRUE_NULL_RTOL
        from sparedof.subspace import rank

        report = {r.name: r for r in getattr(self.stack, "report", [])}
        given = np.eye(self.n)
        true_rows: list[np.ndarray] = []
        for i, (name, feats) in enumerate(self.levels):
            r = report.get(name)
            Z = r.free_space if r is not None else given
            self._out["given"][i] = given.shape[1]
            self._out["dims"][i] = Z.shape[1]
            self._out["count"][i] = Z.shape[1]
            if feats is not None:
                J = feats.jacobian(self._q)
                true_rows.append(J)
                stacked = np.vstack(true_rows)
                self._out["true_count"][i] = self.n - rank(svd(stacked), TRUE_NULL_RTOL, 0.0)
                k = Z.shape[1]
                A = J @ given
                r = rank(svd(A), TRUE_NULL_RTOL, 0.0) if A.size else 0
                # the true null within the space given, at least as large as the detection
                t = max(k, given.shape[1] - r)
                truth = given @ _trailing(A, t) if k and given.shape[1] else Z[:, :0]
                self._out["angle"][i] = angle_deg(Z, truth)
            else:
                self._out["true_count"][i] = Z.shape[1]
            given = Z
        return {k: v.copy() for k, v in self._out.items()}


def _estimator(params: dict[str, Any], n: int, hold: float) -> Any:
    """One servo's estimator: the library's defaults, or the earlier tuned gap detector.

    ``detector=certified`` (default): a ``CertifiedEstimator`` with ``prior`` (0: none,
    so the servo identifies its Jacobian first), ``rho``, ``P0`` and ``d_max`` (0: the
    library's), whose defaults here are the library's. ``detector=gap``: the gap
    detector with ``gap``, ``release_ratio``, ``track_gap`` (the earlier version of
    this scenario; it also needed ``prior=1000 rho=0.8 d_max=1e7``).
    """
    from sparedof.estimation import CertifiedEstimator, JacobianEstimator

    prior = np.hstack([params["prior"] * np.eye(4), np.zeros((4, n - 4))])
    d_max = params["d_max"] or None
    if params["detector"] == "certified":
        return CertifiedEstimator(
            prior, rho=params["rho"], P0=params["P0"] * np.eye(n), d_max=d_max
        )
    return JacobianEstimator(
        prior,
        noise_px=params["noise_px"],  # the simulated camera's noise, known here
        rho=params["rho"],
        P0=params["P0"] * np.eye(n),
        detector="gap",
        d_max=d_max,
        gap=params["gap"],
        release_ratio=params["release_ratio"],
        track_gap=params["track_gap"],
        min_steps=round(hold / params["dt"]) + 50,
    )


def _hold(params: dict[str, Any], n: int) -> float:
    """How long the targets hold still at the start, s: the identification phase.

    Certified: the servos' own identification (the shortest evidence window, 6 n + 8
    pairs, plus 2 steps) when ``probe`` (else the targets move at once); gap: the
    probe's ``probe_time``.
    """
    if not params["probe"]:
        return 0.0
    if params["detector"] == "gap":
        return float(params["probe_time"])
    pairs = _estimator(params, n, 0.0).identification_pairs
    return (pairs + 2) * params["dt"] if pairs else 0.0


def _targets(robot: Any, params: dict[str, Any], hold: float) -> dict[str, Any]:
    """The cameras, the two hand points' features and their paths (held for ``hold`` s)."""
    from sparedof.features import FramePoints, ImageFeatures
    from sparedof.placement import place_stereo
    from sparedof.trajectories import Circle

    offsets = ((0.0, params["bar"], 0.0), (0.0, -params["bar"], 0.0))
    q0 = np.array(Q0)
    p1, p2 = (robot.frame_position(q0, FRAME, o) for o in offsets)
    # the circle starts at the first point and lies in the plane facing the cameras
    radius = 0.5 * params["diameter"]
    circle = Circle(
        p1 - np.array([0.0, radius, 0.0]),
        params["diameter"],
        params["period"],
        cycles=1000.0,
        normal=(1.0, 0.0, 0.0),
    )
    path = HeldPath(circle, hold)
    ring = circle.sample(64)
    placement = place_stereo(
        robot,
        FRAME,
        q0,
        offset=offsets[0],
        extra_points=np.vstack([ring, ring + (p2 - p1)]),
        spread=0.1,
        baseline_deg=90.0,
    )
    cams = placement.cameras
    feats = [ImageFeatures(cams, FramePoints(robot, FRAME, [o])) for o in offsets]
    # the second point's target: carried by the circle, and swung about the vertical
    # through the first point by ±sweep (the crossbar turns): level 2 has work to do
    path2 = SweptPath(path, p2 - p1, params["sweep_deg"], params["sweep_period"], hold)
    return {
        "q0": q0, "points": (p1, p2), "paths": (path, path2), "features": feats,
        "cameras": cams, "placement": placement, "ring": ring,
    }  # fmt: skip


def _servos(params: dict[str, Any], n: int, rig: dict[str, Any], hold: float) -> tuple[Any, Any]:
    """The two adaptive hand servos (levels 1 and 2) and their TaskTruth (report only)."""
    from sparedof.features import ImageTarget
    from sparedof.sim import FeatureSensor, TaskTruth
    from sparedof.tasks import AdaptiveVisualServo

    servos, truth = [], []
    levels = ((HAND, params["gain"]), (HAND2, params["gain2"]))
    for i, (name, gain) in enumerate(levels):
        f = rig["features"][i]
        sensor = FeatureSensor(f, noise_px=params["noise_px"], seed=params["seed"] + i)
        target = ImageTarget(rig["cameras"], [rig["points"][i]], rig["paths"][i])
        truth.append(TaskTruth(name, f, target))
        servos.append(
            AdaptiveVisualServo(
                sensor,
                target,
                _estimator(params, n, hold),
                gain=gain,
                damping=params["damping"],
                seed=params["seed"] + 10 * i,
                name=name,
                feedforward=params["feedforward"],
            )
        )
    return servos, truth


def _levels(params: dict[str, Any], robot: Any, servos: list[Any], hold: float) -> tuple[Any, Any]:
    """The stack's levels above the recorder, and the events that switch them on."""
    from sparedof.resolve import Level
    from sparedof.sim import TaskSwitch
    from sparedof.tasks import Posture, Switchable
    from sparedof.tasks.probe import Probe

    gap = params["detector"] == "gap"
    posture = Posture(robot, np.array(POSTURE_GOAL), gain=params["posture_gain"], name=POSTURE)
    switched = gap and hold > 0  # the gap servos wait for the probe, learning meanwhile
    levels: list[Any] = [Switchable(t, on=not switched) for t in (*servos, posture)]
    if params["dither"] > 0:
        # persistent excitation in what is left: the posture's level also asks for a
        # small multisine, so the estimators keep seeing that motion along their null
        # spaces does nothing
        dither = Probe.dither(
            servos[0].estimator,
            params["dither"],
            params["probe_frequency"],
            seed=params["seed"] + 1,
        )
        levels[-1] = Level([levels[-1], Switchable(dither, on=not switched)], name=POSTURE)
    if not switched:
        return levels, []
    probe = Probe(
        servos[0].estimator,
        amplitude=params["probe_amplitude"],
        frequency=params["probe_frequency"],
        directions="all",
        duration=hold,
        threshold=1e9,
        seed=params["seed"],
    )
    names = (HAND, HAND2, POSTURE) + (("dither",) if params["dither"] > 0 else ())
    return [probe, *levels], [TaskSwitch(hold, name) for name in names]


def _build_run(params: dict[str, Any], solver: str) -> Run:
    from sparedof.resolve import Stack
    from sparedof.robot import Robot
    from sparedof.sim import Simulation
    from sparedof.tasks import JointLimits

    robot = Robot.load("panda")
    n = robot.nv
    hold = _hold(params, n)
    rig = _targets(robot, params, hold)
    servos, truth = _servos(params, n, rig, hold)
    levels, events = _levels(params, robot, servos, hold)
    feats = rig["features"]
    recorder = CascadeRecorder(n, [(HAND, feats[0]), (HAND2, feats[1]), (POSTURE, None)])
    # Stack keeps span(Z1) ∩ span(N2) within 0.08° by default: right for exact subspaces,
    # but two *estimated* null spaces, each a few degrees off, then share fewer
    # directions than the truth (level 2 would spare 1, not 2). The tolerance must be of
    # the order of the estimation error; the result still lies exactly in Z1, so strict
    # priority holds whatever the tolerance.
    stack = Stack(
        [*levels, recorder],
        intersect_deg=params["intersect_deg"],
        limits=[JointLimits(robot)],
        solver=solver,
        qp_solver=params["qp_solver"],
    )
    recorder.stack = stack
    ring = rig["ring"]
    sim = Simulation(
        robot,
        stack,
        dt=params["dt"],
        q0=rig["q0"],
        events=events,
        truth=truth,
        meta={
            "name": solver,
            "path": np.vstack([ring, ring[:1]]),
            "cameras_placement": rig["placement"].describe(),
            "probe_time_s": hold,
        },
    )
    return Run(
        name=solver,
        simulation=sim,
        duration=params["duration"],
        description=f"Panda cascade, {solver}" + (", identification first" if hold else ""),
        primary=HAND,
        after_s=hold + 1.0,
        label=solver,  # the column of the table is named as the file: pinv.npz
    )


def build(params: dict[str, Any]) -> Scenario:
    """One run per resolution asked for (``solver=both``: pinv and qp)."""
    solvers = ("pinv", "qp") if params["solver"] == "both" else (params["solver"],)
    return Scenario(runs=[_build_run(params, s) for s in solvers], name="panda_cascade")


# --------------------------------------------------------------------------- report
LEVELS = (HAND, HAND2, POSTURE)


def cascade_report(log: Any) -> dict[str, Any]:
    """Per level: when it found its redundancy, how many directions, the angle at the end.

    Reads only the log (the recorder's metrics and the detection events).

    Returns:
        ``{"dims": [7, 4, 2, 0], "levels": [{name, given, count, true_count,
        first_detection_s, detections_s, releases, angle_deg, rms_error}, ...],
        "probe_time_s", "rms_primary_probe_px"}``.
    """
    rec = log.tasks[MONITOR]
    n = log.q.shape[1]
    levels = []
    for i, name in enumerate(LEVELS):
        events = log.detections_of(name)
        det = [float(d.t) for d in events if d.kind == "detect"]
        err = log.tasks.get(name, {}).get("error")
        after = float(log.meta.get("probe_time_s", 0.0)) + 1.0
        # the library's RMS: over the steps after the transient with every row trusted
        # (an untrusted point's error is NaN in the servo's metrics)
        rms = None if err is None else rms_after(log.t, np.asarray(err), after)
        angle = float(rec["angle"][-1, i])
        levels.append(
            {
                "name": name,
                "given": int(rec["given"][-1, i]),
                "count": int(rec["count"][-1, i]),
                "true_count": int(rec["true_count"][-1, i]),
                "first_detection_s": det[0] if det else None,
                "detections_s": det,
                "releases": sum(1 for d in events if d.kind == "release"),
                "angle_deg": None if np.isnan(angle) else angle,
                "rms_error": rms,
            }
        )
    probe_t = float(log.meta.get("probe_time_s", 0.0))
    e1 = np.asarray(log.tasks[HAND]["error"])
    during = e1[log.t < probe_t] if probe_t else e1[:0]
    return {
        "dims": [n] + [lv["count"] for lv in levels],
        "levels": levels,
        "probe_time_s": probe_t,
        "rms_primary_probe_px": float(np.sqrt(np.mean(during**2))) if during.size else None,
        "max_primary_probe_px": float(np.abs(during).max()) if during.size else None,
    }


def report(log: Any) -> dict[str, Any]:
    """The scenario's summary fields (``summary[run]["report"]``): the cascade report."""
    return cascade_report(log)


#: unit of each level's error: the hand servos' image features, the posture's joints
ERROR_UNITS = {HAND: "px", HAND2: "px", POSTURE: "rad"}


def format_report(name: str, rep: dict[str, Any]) -> str:
    """The cascade report as a few lines of text (printed after the run table)."""
    dims = " → ".join(str(d) for d in rep["dims"])
    lines = [f"{name}: cascade of free dimensions {dims}"]
    for lv in rep["levels"]:
        t = lv["first_detection_s"]
        a = lv["angle_deg"]
        rms = lv["rms_error"]
        unit = ERROR_UNITS.get(lv["name"], "")
        lines.append(
            f"  {lv['name']:8s} given {lv['given']} free directions, spares {lv['count']} (truth "
            f"{lv['true_count']}), found at {'-' if t is None else f'{t:.2f} s'}, "
            f"releases {lv['releases']}, angle {'-' if a is None else f'{a:.2f}°'}, "
            f"RMS error {'-' if rms is None else f'{rms:.3g} {unit}'.rstrip()}"
        )
    if rep["rms_primary_probe_px"] is not None:
        lines.append(
            f"  identification: {rep['probe_time_s']:.2f} s, primary error during it RMS "
            f"{rep['rms_primary_probe_px']:.1f} px, max {rep['max_primary_probe_px']:.1f} px"
        )
    return "\n".join(lines)


def figures(logs: dict[str, Any], out: Path) -> list[Path]:
    """``cascade.png``: free dimensions over time and null-space angles, per run."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written = []
    fig, axes = plt.subplots(2, len(logs), figsize=(6 * len(logs), 6.5), squeeze=False)
    for col, (name, log) in enumerate(logs.items()):
        rep = cascade_report(log)
        rec = log.tasks[MONITOR]
        n = log.q.shape[1]
        ax = axes[0, col]
        ax.step(log.t, np.full(len(log), n), where="post", label="joints", color="k")
        for i, lv in enumerate(LEVELS):
            ax.step(log.t, rec["dims"][:, i], where="post", label=f"free after {lv}")
        ax.set_title(f"{name}: cascade {' → '.join(map(str, rep['dims']))}")
        ax.set_ylabel("free joint directions")
        ax.set_ylim(-0.3, n + 0.5)
        ax.legend(loc="center right", fontsize=8)
        ax.grid(alpha=0.3)
        ax = axes[1, col]
        for i, lv in enumerate(LEVELS[:2]):
            ax.plot(log.t, rec["angle"][:, i], label=f"{lv} (within the space given)")
        ax.axhline(5.0, color="grey", ls="--", lw=0.8, label="5°")
        ax.set_ylabel("detected vs true null space, deg")
        ax.set_xlabel("t, s")
        ax.set_yscale("log")
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3, which="both")
    fig.suptitle("Panda cascade: each level finds its redundancy and spares it to the next")
    fig.tight_layout()
    path = Path(out) / "cascade.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    written.append(path)
    return written
