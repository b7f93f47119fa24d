"""URDF swap-in: the adaptive servo and the posture below it, on any serial robot.

Give a URDF and the tool frame; nothing else changes::

    sparedof run tasks/urdf_swap.py --param urdf=path/to/robot.urdf --param tool_frame=tool0 \\
        --json out/summary.json

Optional: ``q0`` (start, comma-separated, rad | m; default: found automatically, see
:func:`start_configuration`), ``locked`` (joints to remove: ``name`` or
``name=value``, comma-separated), ``package_dirs`` (folders that ``package://``
mesh URIs resolve against), ``offset`` (the tool point in the tool frame, m).
``urdf`` may also name an example-robot-data robot (``panda``, ``ur5`` ...).

What it builds, for a robot of n joints (revolute, continuous and prismatic joints,
fixed joints between them, locked joints removed):

- two fixed cameras, placed automatically (``sparedof.placement.place_stereo``) to see
  the tool point's workspace around q0 with the target circle inside both images;
- an adaptive visual servo on the tool point (4 features: rank 3) tracking a small
  circle, with the library's defaults: no prior (Ĵ(0) = 0), it identifies its
  Jacobian by small exploratory motions first (the target holds still meanwhile),
  then spares only the directions its evidence certifies
  (``sparedof.estimation.CertifiedEstimator``; docs/notes/discovery.md);
- a posture task (hold the start posture) in the detected null space, with a small
  multisine beside it (``dither``: persistent excitation of the spared directions, so
  the estimate of the null space stays fresh; 0 turns it off); joint limits.

``sensor=image`` measures the tool point through rendered frames (the robot's links
drawn as occluders) and a blob tracker; ``outliers``, ``outlier_px``, ``missing`` and
``occlude`` inject tracker faults (``sparedof.faults``; the point is named after the
tool frame). ``feedforward`` feeds the target's image velocity forward (default off here, see
docs/notes/trackers.md: on chain7 it stops the certified detection).

``--json`` gives, under ``redundancy``: ``count`` (directions found),
``true_count`` (from Pinocchio: n − 3 for a spatial arm away from singularities) and
``null_angle_deg`` (largest principal angle to the true null space, at the end of the
run). The controller never reads the truth; the simulator measures it for the report.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from sparedof.scenario import Param, Run, Scenario
from sparedof.sensing import FAULT_PARAMETERS, SENSOR_PARAMETERS

DESCRIPTION = (
    "Any serial URDF: automatic stereo cameras, an adaptive servo on the tool point "
    "tracking a small circle (finds n − 3 redundant directions), posture in its null space."
)

PARAMETERS: dict[str, Any] = {
    "urdf": Param("panda", "", "a URDF path, or an example-robot-data name"),
    "tool_frame": Param("", "", "the tool frame (empty: the model's last frame)"),
    "q0": Param([0.0], "rad | m", "start ([] or [0.0] with n != 1: automatic)"),
    "locked": Param([""], "", "joints to lock: name (at neutral) or name=value"),
    "package_dirs": Param([""], "", "folders for package:// URIs"),
    "offset": Param([0.0, 0.0, 0.0], "m", "tool point in the tool frame"),
    "solver": Param("pinv", "", "stack resolution", choices=("pinv", "qp")),
    "dt": Param(0.02, "s", "control and camera period", low=1e-4, high=1.0),
    "duration": Param(12.0, "s", "simulated time", low=0.0),
    "probe_frequency": Param(3.0, "Hz", "lowest frequency of the posture's dither", low=0.0),
    "rho": Param(0.95, "", "forgetting factor of the servo's control estimate", low=0.0, high=1.0),
    "gain": Param(10.0, "1/s", "servo gain", low=0.0),
    "damping": Param(20.0, "px/rad", "damped least squares of the servo level", low=0.0),
    "posture_gain": Param(1.0, "1/s", "gain of the posture task", low=0.0),
    "dither": Param(0.1, "rad/s | m/s", "excitation beside the posture (0: none)", low=0.0),
    "diameter": Param(0.05, "m", "the target circle", low=0.0),
    "period": Param(5.0, "s", "time per turn of the circle", low=1e-3),
    "noise_px": Param(0.0, "px", "camera noise, standard deviation", low=0.0),
    "quantize_px": Param(0.0, "px", "pixel grid of the camera (0: none)", low=0.0),
    "seed": Param(0, "", "seed of the camera noise"),
    # off here: with it on, the certified detection finds nothing on chain7 (open issue)
    "feedforward": Param(False, "", "feed the target's image velocity forward"),
    "outlier_gate": Param(True, "", "reject feature points the prediction cannot explain"),
    **SENSOR_PARAMETERS,
    **FAULT_PARAMETERS,
}  # fmt: skip

SERVO, POSTURE = "servo", "posture"


def _clean(items: Any) -> list[str]:
    return [str(s).strip() for s in items if str(s).strip()]


def _locked_value(joint: str, text: str) -> float:
    """The value of ``locked=joint=value``, rad | m; ConfigurationError if not a finite number."""
    from sparedof.errors import ConfigurationError

    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not math.isfinite(value):
        raise ConfigurationError(
            f"locked: joint {joint!r} needs a finite number (rad | m), got {text.strip()!r}"
        )
    return value


def load_robot(params: dict[str, Any]) -> Any:
    """The robot the parameters name (URDF path or example-robot-data name), joints locked.

    Raises:
        ModelFileNotFound, ModelError, RobotNotFound, JointNotFound: from ``sparedof.robot``.
        ConfigurationError: fewer than 3 joints remain (a tool point has 3 coordinates).
    """
    from sparedof.errors import ConfigurationError
    from sparedof.robot import Robot

    locked: dict[str, float] | list[str] | None = None
    items = _clean(params["locked"])
    if items:
        if all("=" in s for s in items):
            locked = {
                k.strip(): _locked_value(k.strip(), v) for k, v in (s.split("=", 1) for s in items)
            }
        elif any("=" in s for s in items):
            raise ConfigurationError(
                f"locked: give all joints as name=value or all as names, got {items}"
            )
        else:
            locked = items
    dirs = _clean(params["package_dirs"]) or None
    spec = str(params["urdf"])
    if spec.endswith(".urdf") or "/" in spec:
        robot = Robot.from_urdf(spec, package_dirs=dirs, locked_joints=locked)
    else:
        if locked or dirs:
            raise ConfigurationError(
                f"locked and package_dirs need a URDF path; {spec!r} is a robot name"
            )
        robot = Robot.load(spec)
    if robot.nv < 3:
        raise ConfigurationError(
            f"{robot.name!r} has {robot.nv} joint(s) {robot.joint_names} after locking; a tool "
            "point moves in 3-D, so the swap-in needs a chain of at least 3 joints"
        )
    return robot


def tool_frame(robot: Any, params: dict[str, Any]) -> str:
    """The tool frame: the parameter, checked (FrameNotFound lists the frames), or the last."""
    name = str(params["tool_frame"]).strip()
    if not name:
        return str(robot.frame_names[-1])
    robot.frame_id(name)  # FrameNotFound with the valid names
    return name


LIMIT_MARGIN = 0.15  # an automatic start keeps this fraction of each joint's range to its limits


def check_tool_moves(robot: Any, frame: str, offset: np.ndarray, seed: int = 0) -> None:
    """ConfigurationError unless some joint moves the tool point (at neutral or at any of
    20 random configurations): a tool frame on the base gives nothing to servo."""
    from sparedof.errors import ConfigurationError

    lo, hi = np.asarray(robot.q_min, float), np.asarray(robot.q_max, float)
    lo, hi = np.where(np.isfinite(lo), lo, -np.pi), np.where(np.isfinite(hi), hi, np.pi)
    rng = np.random.default_rng(seed)
    for q in [np.asarray(robot.q_neutral, float)] + [rng.uniform(lo, hi) for _ in range(20)]:
        if np.max(np.abs(robot.point_jacobian(q, frame, offset))) > 1e-9:
            return
    raise ConfigurationError(
        f"tool_frame {frame!r} does not move with any joint of {robot.name!r} (its point "
        f"Jacobian is zero: a frame on the base?); pick a frame after the joints, e.g. "
        f"{robot.frame_names[-1]!r}"
    )


def check_start(robot: Any, q0: np.ndarray) -> None:
    """ConfigurationError naming every joint of ``q0`` outside its limits (rad | m)."""
    from sparedof.errors import ConfigurationError

    bad = [
        f"{name} = {q:.4g} not in [{lo:.4g}, {hi:.4g}]"
        for name, q, lo, hi in zip(robot.joint_names, q0, robot.q_min, robot.q_max, strict=True)
        if not lo <= q <= hi
    ]
    if bad:
        raise ConfigurationError(f"q0 violates the joint limits of {robot.name!r}: {bad}")


def start_configuration(robot: Any, frame: str, offset: np.ndarray, seed: int = 0) -> np.ndarray:
    """A start where the tool point is far from singular and every joint is at least
    ``LIMIT_MARGIN`` of its range from its limits: neutral, or the best of a search.

    Scenario set-up (reads the model, like placing the cameras): the neutral
    configuration if it keeps the margin and the tool point's position Jacobian there
    has σ₃/σ₁ > 0.3, otherwise the best-conditioned of 400 configurations drawn in the
    middle half of the joint ranges (±1 rad | m around neutral where a joint is
    unbounded).
    """
    lo, hi = np.asarray(robot.q_min, float), np.asarray(robot.q_max, float)
    with np.errstate(invalid="ignore"):  # inf − inf where a joint is unbounded
        mid = np.where(np.isfinite(lo) & np.isfinite(hi), 0.5 * (lo + hi), robot.q_neutral)
    half = np.where(np.isfinite(hi - lo), 0.25 * (hi - lo), 1.0)
    margin = np.where(np.isfinite(hi - lo), LIMIT_MARGIN * (hi - lo), 0.0)

    def score(q: np.ndarray) -> float:
        if np.any(q < lo + margin) or np.any(q > hi - margin):
            return 0.0
        s = np.linalg.svd(robot.point_jacobian(q, frame, offset), compute_uv=False)
        return float(s[2] / s[0]) if s[0] > 0 else 0.0

    best = np.array(robot.q_neutral, dtype=float)
    best_score = score(best)
    if best_score > 0.3:
        return best
    if best_score == 0.0:  # neutral is too near a limit: start the search from the middle
        best, best_score = mid.copy(), score(mid)
    rng = np.random.default_rng(seed)
    for _ in range(400):
        q = mid + half * rng.uniform(-1.0, 1.0, robot.nv)
        sc = score(q)
        if sc > best_score:
            best, best_score = q, sc
    return best


def build(params: dict[str, Any]) -> Scenario:
    """One run on the robot the parameters name."""
    from sparedof.errors import ShapeError
    from sparedof.estimation import CertifiedEstimator
    from sparedof.features import FramePoints, ImageFeatures, ImageTarget
    from sparedof.placement import place_stereo
    from sparedof.resolve import Level, Stack
    from sparedof.sensing import make_sensor
    from sparedof.sim import Simulation, TaskTruth
    from sparedof.tasks import AdaptiveVisualServo, JointLimits, Posture
    from sparedof.tasks.probe import Probe
    from sparedof.trajectories import Circle

    robot = load_robot(params)
    n = robot.nv
    frame = tool_frame(robot, params)
    offset = np.array(params["offset"], dtype=float)
    if offset.shape != (3,):
        raise ShapeError("offset", "(3,)", offset.shape)
    check_tool_moves(robot, frame, offset, params["seed"])
    q0 = np.array(params["q0"], dtype=float)
    if q0.size == 0 or (q0.size == 1 and n != 1):
        q0 = start_configuration(robot, frame, offset, params["seed"])
    elif q0.shape != (n,):
        raise ShapeError(f"q0 of {robot.name!r} (joints {robot.joint_names})", f"({n},)", q0.shape)
    check_start(robot, q0)
    dt = params["dt"]
    estimator = CertifiedEstimator(np.zeros((4, n)), rho=params["rho"])
    # the servo identifies its Jacobian first (exploratory motion until the shortest
    # evidence window is full); the target holds still meanwhile
    hold = (estimator.identification_pairs + 2) * dt

    p0 = robot.frame_position(q0, frame, offset)
    # the circle starts at the tool point, in the vertical plane facing the cameras
    facing = np.array([p0[0], p0[1], 0.0])
    facing = facing / np.linalg.norm(facing) if np.linalg.norm(facing) > 0.05 else np.eye(3)[0]
    circle = Circle(
        p0, params["diameter"], params["period"], cycles=1000.0, normal=facing, start_angle=0.0
    )
    shift = p0 - circle.position(0.0)
    ring = circle.sample(64) + shift

    def path(t: float) -> np.ndarray:
        return circle.position(max(0.0, t - hold)) + shift

    placement = place_stereo(
        robot, frame, q0, offset=offset, extra_points=ring, spread=0.1, baseline_deg=90.0
    )
    cams = placement.cameras
    features = ImageFeatures(cams, FramePoints(robot, frame, [offset]))
    target = ImageTarget(cams, [p0], path)
    servo = AdaptiveVisualServo(
        make_sensor(features, params, seed=params["seed"]),
        target,
        estimator,
        gain=params["gain"],
        damping=params["damping"],
        seed=params["seed"],
        name=SERVO,
        feedforward=params["feedforward"],
        outlier_gate=params["outlier_gate"],
    )
    posture = Posture(robot, q0, gain=params["posture_gain"], name=POSTURE)
    lowest: Any = posture
    if params["dither"] > 0:
        # persistent excitation in what the servo spares: the posture's level also asks
        # for a small multisine, so the evidence keeps seeing that motion along N does
        # nothing (it moves only in what the servo spares: it costs the servo nothing)
        dither = Probe.dither(
            estimator, params["dither"], params["probe_frequency"], seed=params["seed"] + 1
        )
        lowest = Level([posture, dither], name="posture+dither")
    stack = Stack([servo, lowest], limits=[JointLimits(robot)], solver=params["solver"])
    sim = Simulation(
        robot,
        stack,
        dt=dt,
        q0=q0,
        truth=[TaskTruth(SERVO, features, target)],
        meta={
            "name": robot.name,
            "path": np.vstack([ring, ring[:1]]),
            "tool_frame": frame,
            "cameras_placement": placement.describe(),
            "probe_time_s": hold,
        },
    )
    run = Run(
        name=str(robot.name),
        simulation=sim,
        duration=params["duration"],
        description=f"{robot.name}: {n} joints, tool {frame!r}",
        primary=SERVO,
        after_s=hold + 1.0,
        label=str(robot.name),
    )
    return Scenario(runs=[run], name="urdf_swap")


def figures(logs: dict[str, Any], out: Path, formats: Sequence[str] = ("png",)) -> list[Path]:
    """evidence.png (what the certified detector's evidence said over the run:
    ``sparedof.plots.evidence``); prints, per run, the directions found against the true
    count (Pinocchio, report only)."""
    from sparedof.plots.evidence import evidence_figure

    for name, log in logs.items():
        n = log.q.shape[1]
        final = (log.meta.get("final") or {}).get(SERVO, {})
        k = np.asarray(final.get("redundant_directions", []), dtype=float)
        count = k.reshape(n, -1).shape[1] if k.size else 0
        t = np.asarray(final.get("true_null_space", []), dtype=float)
        truth = t.reshape(n, -1).shape[1] if t.size else 0
        print(f"{name}: {count} redundant directions found, true {truth}")
    return evidence_figure(logs, out / "evidence.png", formats=formats, task=SERVO)
