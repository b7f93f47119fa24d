"""One full control step of a priority stack, pinv and qp, against pink's ``solve_ik``.

    python -m benchmarks.bench_stack            # from the repo root

A step is everything a controller does per sample: the tasks observe the state
(the adaptive servo measures its features through Pinocchio and updates its
estimator), then the stack resolves. Each step is timed in closed loop
(q ← q + dt·v), so estimators, active sets and warm starts evolve as in a run.

Groups:

- **paper rig, 2 levels**: AdaptiveVisualServo (8 features, UD estimator, gap
  detector) + Posture Q = (θ₃ + π/3)².
- **Panda, 3 levels, model**: FrameTask (pose, 6) + Posture (7) + JointLimits.
- **Panda, 3 levels, adaptive**: AdaptiveVisualServo (3 hand points, 2 cameras,
  12 features, UD estimator) + Posture (7) + JointLimits; the full simulated step,
  whose servo reads the simulated cameras (Pinocchio forward kinematics and the
  projection) inside the timed step.
- **Panda, hand out of reach, limits bind**: the model stack with the hand's pose
  target 0.58 m away (joint 4 started 0.05 rad inside its upper limit, issue 13's
  case): the limits bind at every step, pinv saturates in the null space (SNS).
- **Panda, 3 levels, adaptive, controller step (sensor replayed)**: the same stacks,
  timed as a controller on a real robot runs: the camera reading is not the
  controller's cost. Each closed-loop run is recorded first (encoders and the
  cameras' features at every step); the timed controller gets them back through a
  plain measurement function (a list lookup, no robot model), then observes
  (Δθ, Δx → estimator update), computes the target x_d(t) and solves. It computes
  the very same commands as the simulated run (checked on the first 300 steps).
  pink's rows are the same as above: its forward kinematics is part of its
  controller (it needs the model's Jacobians); the adaptive controller needs none.

pink (an optional benchmark dependency) solves the equivalent weighted Panda
problem in the same process: its FrameTask on the hand (position and orientation
cost 1) and PostureTask (cost 1e-3), with its configuration and velocity limits,
one QP per step; the time includes ``Configuration.update`` (its forward
kinematics), as ours includes the tasks' kinematics.

"qp" rows: ``ws`` = one osqp.OSQP workspace per level updated between steps,
``qpsolvers`` = through ``qpsolvers.solve_problem`` (a setup per call);
``shortcut`` = a level takes its unconstrained optimum (from its SVD) without a
solver call when no limit would be violated, ``forced`` = the solver is called
on every level of every step.
"""

from __future__ import annotations

import gc
import math
import os
import statistics
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from benchmarks.harness import Bench, interleaved, quick
from sparedof.resolve import Stack
from sparedof.tasks import AdaptiveVisualServo, FrameTask, JointLimits, Posture, State

DT = 0.01
CONTROLLER_GROUP = "Panda, 3 levels, adaptive, controller step (sensor replayed)"
REPLAY_STEPS = 6000  # recorded steps of the controller-step replay (60 s of control)


def _loop(stack: Stack, q0: np.ndarray, dt: float = DT) -> Callable[[], object]:
    """A closure doing one closed-loop control step per call."""
    box = {"q": q0.copy(), "k": 0}

    def step() -> object:
        k = box["k"]
        q = box["q"]
        v = stack.solve(State(k * dt, q), dt)
        box["q"] = q + dt * v
        box["k"] = k + 1
        return v

    return step


def _quartiles(samples: list[float]) -> tuple[float, float, float]:
    q = statistics.quantiles(samples, n=4)
    return statistics.median(samples), q[0], q[2]


def _interleaved(fns: dict[str, Callable[[], object]], rounds: int = 31) -> dict[str, list[float]]:
    """Time per call of each function, measured in alternating rounds (same load for all).

    With ``SPAREDOF_BENCH_CPU=1`` the rounds are timed in this process's CPU time
    (``time.process_time``) instead of wall-clock time: on a shared machine other
    processes' load then counts for nothing (cache contention still does).
    """
    if os.environ.get("SPAREDOF_BENCH_CPU") == "1":
        out = _cpu_rounds(fns, rounds)
    else:
        out = interleaved(fns, rounds=rounds, warmup=20)  # warm-up: imports, first setups
    for label, times in out.items():
        print(f"[stack] {label}: {statistics.median(times) * 1e6:.1f} µs", flush=True)
    return out


def _cpu_rounds(
    fns: dict[str, Callable[[], object]], rounds: int, batch_s: float = 0.02
) -> dict[str, list[float]]:
    """As ``harness.interleaved``, in process CPU time: s per call, one list per case
    (a quick run: 3 rounds of small batches)."""
    if quick():
        rounds, batch_s = min(rounds, 3), min(batch_s, 0.002)
    numbers = {}
    for label, fn in fns.items():
        for _ in range(20):  # warm-up: imports, first setups
            fn()
        t0 = time.process_time()
        for _ in range(20):
            fn()
        numbers[label] = max(1, int(batch_s / max((time.process_time() - t0) / 20, 1e-7)))
    out: dict[str, list[float]] = {label: [] for label in fns}
    gc.disable()
    try:
        for _ in range(rounds):
            for label, fn in fns.items():
                t0 = time.process_time()
                for _ in range(numbers[label]):
                    fn()
                out[label].append((time.process_time() - t0) / numbers[label])
    finally:
        gc.enable()
    return out


# ------------------------------------------------------------------- paper
def paper_stack(solver: str, **kw: Any) -> tuple[Stack, np.ndarray]:
    from sparedof.features import paper_rig

    rig = paper_rig()
    servo = AdaptiveVisualServo(
        lambda s: rig.features.value(s.q),
        rig.target,
        J0=100.0 * np.vstack([np.eye(4)] * 2),
        rho=0.8,
        detector="gap",
        gain=10.0,
        damping=20.0,
    )
    stack = Stack([servo, Posture(4, {2: -math.pi / 3}, gain=1.0)], solver=solver, **kw)
    return stack, rig.q0.copy()


# ------------------------------------------------------------------- panda
def panda_setup() -> dict[str, Any]:
    from sparedof.robot import Robot

    robot = Robot.load("panda")
    q0 = 0.5 * (robot.q_min + robot.q_max)
    q0[3] = -1.8
    M0 = robot.frame_placement(q0, "panda_hand")
    center = np.array(M0.translation)

    def pose(t: float) -> np.ndarray:
        T = np.array(M0.homogeneous)
        T[:3, 3] = center + 0.1 * np.array([0.0, math.cos(t) - 1.0, math.sin(t)])
        return T

    return {"robot": robot, "q0": q0, "pose": pose, "center": center}


def panda_model_stack(setup: dict[str, Any], solver: str, **kw: Any) -> Stack:
    robot = setup["robot"]
    frame = FrameTask(robot, "panda_hand", setup["pose"], gain=10.0, mode="pose")
    posture = Posture(robot, setup["q0"], gain=1.0)
    return Stack([frame, posture], limits=JointLimits(robot), solver=solver, **kw)


def panda_far_stack(setup: dict[str, Any], solver: str, **kw: Any) -> tuple[Stack, np.ndarray]:
    """The model stack with the hand's pose target out of reach: the limits bind."""
    robot = setup["robot"]
    q0 = 0.5 * (robot.q_min + robot.q_max)
    q0[3] = robot.q_max[3] - 0.05
    target = np.array(robot.frame_placement(q0, "panda_hand").homogeneous)
    target[:3, 3] += [0.3, -0.4, 0.3]
    frame = FrameTask(robot, "panda_hand", target, gain=10.0, mode="pose")
    posture = Posture(robot, q0, gain=1.0)
    stack = Stack([frame, posture], limits=JointLimits(robot), solver=solver, **kw)
    return stack, q0


def panda_adaptive_parts(setup: dict[str, Any]) -> dict[str, Any]:
    """The simulated cameras, features, moving target and prior Ĵ(0) (built once)."""
    if "adaptive" in setup:
        return setup["adaptive"]
    from sparedof.camera import StereoRig
    from sparedof.features import FramePoints, ImageFeatures, ImageTarget
    from sparedof.trajectories import Circle

    robot, q0, center = setup["robot"], setup["q0"], setup["center"]
    points = FramePoints(
        robot, "panda_hand", offsets=[[0.05, 0.0, 0.05], [-0.05, 0.0, 0.05], [0.0, 0.05, 0.1]]
    )
    eyes = [center + np.array([1.0, 0.3, 0.2]), center + np.array([1.0, -0.3, 0.2])]
    cameras = StereoRig.looking_at(center, eyes, f=800.0)
    features = ImageFeatures(cameras, points)
    path = Circle(center, 0.1, 2 * math.pi, 1000, normal=(1.0, 0.0, 0.0))
    parts = {
        "features": features,
        "target": ImageTarget(cameras, points.positions(q0), path),
        "J0": features.jacobian(q0),  # the prior: the model at the start, then learned
    }
    setup["adaptive"] = parts
    return parts


def panda_adaptive_stack(
    setup: dict[str, Any], solver: str, sensor: Callable[[State], Any] | None = None, **kw: Any
) -> Stack:
    """The adaptive Panda stack; ``sensor`` replaces the simulated cameras if given."""
    robot, q0 = setup["robot"], setup["q0"]
    parts = panda_adaptive_parts(setup)
    features = parts["features"]
    servo = AdaptiveVisualServo(
        sensor if sensor is not None else (lambda s: features.value(s.q)),
        parts["target"],
        J0=parts["J0"],
        rho=0.95,
        detector="gap",
        gain=5.0,
        damping=5.0,
    )
    posture = Posture(robot, q0, gain=1.0)
    return Stack([servo, posture], limits=JointLimits(robot), solver=solver, **kw)


def panda_replay(
    setup: dict[str, Any], solver: str, steps: int | None = None, **kw: Any
) -> Callable[[], object]:
    """The controller step alone: the closed-loop run's encoders and camera measurements
    are recorded first, then fed back through a plain measurement function.

    The recording is the simulated run itself (the same stack with the simulated
    cameras), so the replayed controller computes the very same commands; this is
    checked on the first 300 steps. At the end of the recording the replay starts
    over with a fresh stack.
    """
    if steps is None:
        steps = 300 if quick() else REPLAY_STEPS
    features = panda_adaptive_parts(setup)["features"]
    sim = panda_adaptive_stack(setup, solver, **kw)
    Q, X, V = [], [], []
    q = setup["q0"].copy()
    for k in range(steps):
        Q.append(q)
        v = np.array(sim.solve(State(k * DT, q), DT))
        V.append(v)
        q = q + DT * v
    X = [features.value(qk) for qk in Q]  # what the cameras saw at each step
    box: dict[str, Any] = {"k": 0}

    def sensor(state: State) -> np.ndarray:  # a tracker's output: no robot model behind
        return X[box["k"]]

    def fresh() -> Stack:
        return panda_adaptive_stack(setup, solver, sensor=sensor, **kw)

    check = fresh()
    for k in range(min(300, steps)):
        box["k"] = k
        v = check.solve(State(k * DT, Q[k]), DT)
        if not np.array_equal(v, V[k]):
            raise RuntimeError(f"replay diverged from the simulated run at step {k} ({solver})")
    box["k"] = 0
    box["stack"] = fresh()

    def step() -> object:
        k = box["k"]
        if k == steps:
            box["stack"], k = fresh(), 0
            box["k"] = 0
        v = box["stack"].solve(State(k * DT, Q[k]), DT)
        box["k"] = k + 1
        return v

    return step


def pink_step(setup: dict[str, Any], qp_solver: str) -> Callable[[], object]:
    import pink
    import pinocchio as pin
    from pink.tasks import FrameTask as PinkFrame
    from pink.tasks import PostureTask

    robot = setup["robot"]
    model, data = robot.model, robot.model.createData()
    conf = pink.Configuration(model, data, robot.to_pinocchio(setup["q0"]))
    frame = PinkFrame("panda_hand", position_cost=1.0, orientation_cost=1.0, gain=1.0)
    posture = PostureTask(cost=1e-3)
    posture.set_target(robot.to_pinocchio(setup["q0"]))
    tasks = [frame, posture]
    box = {"k": 0}

    def step() -> object:
        k = box["k"]
        frame.set_target(pin.SE3(setup["pose"](k * DT)))
        v = pink.solve_ik(conf, tasks, DT, solver=qp_solver, safety_break=False)
        conf.integrate_inplace(v, DT)  # also updates its kinematics
        box["k"] = k + 1
        return v

    return step


def main() -> None:
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    notes = __doc__.split("Groups:", 1)[1] if __doc__ else ""
    cpu = os.environ.get("SPAREDOF_BENCH_CPU") == "1"
    notes += (
        f"\nLoad average (1 min) at the start: {load:.2f} on {os.cpu_count()} cores. Every "
        "group is measured in 31 interleaved rounds (every row, then again), and the notes "
        "give the median of the per-round ratios to the group's first row, which the "
        "machine's load cancels"
        + (", timed in process CPU time (SPAREDOF_BENCH_CPU=1)." if cpu else ".")
        + "\nTargets (issue 4): Panda pinv at least 2× faster than pink+daqp (ratio ≤ 0.5), "
        "for the controller step (the sensor replayed); qp with OSQP no slower than "
        "pink+OSQP (note ≤ 1)."
        "\n\nBefore the control-step work (resolve/, tasks/, features, camera, robot as of "
        "commit 49ddcf5, on the same estimator, measured the same way just before; load "
        "2.8): full simulated adaptive pinv step 1.43× pink+daqp (paired), controller "
        "step 0.86×, model pinv 0.48×; parts: sensor 49 µs, target 20 µs, estimator "
        "update 41 µs, servo bookkeeping 7 µs, stack resolution 44 µs. The estimator's "
        "update (its UD step, the gap detector's SVD every 5th step and, since a5397bb, "
        "the noise-error covariance C) was then the largest part of the controller step; "
        "now the stack resolution is (see the parts below)."
        "\n\nRound 3 (pinv step, commit d7c9842): damped factors folded into Uᵀb on plain "
        "floats, saturation and no-room reports without calls: the resolution alone on a "
        "fixed state 20–22 µs before and after (timeit minima, A/B in separate processes), "
        "i.e. within the noise; the controller step 64.0 µs (0.57×) before, see the table "
        "after. The largest single part of the resolution is one LAPACK call: the servo "
        "level's thin SVD (12×7, gesdd; row 'of which' below: ~12 µs in the loop, ~10 µs "
        "alone, ~8.5 µs of it in LAPACK itself: a direct ctypes call to the same routine "
        "would save ~1 µs). The rest is ~25 small numpy calls and Python (assembly, "
        "damped step, posture column step, reports, checks) at ~0.3–0.5 µs each. "
        "The cheaper eigen-decomposition of the 7×7 "
        "ĴᵀĴ (0.7 + 5.1 µs instead of ~10 µs) was measured against the SVD over the "
        "6000-step Panda run: the same ranks at every step, but the servo level's step "
        "differs by up to "
        "3e-11 (relative) and the kept σ by up to 8e-5 (relative), because before a "
        "detection Ĵ keeps a σ only 1.1× above the 1e-6·σ_max tolerance, where "
        "σ² has lost half its digits; a guard that falls back to the SVD unless the "
        "result is exact to ~1e-12 never lets it through, so the SVD stays. The rest "
        "of the step is the estimator update and the target (not resolve/ or tasks/). "
        "The 0.5× target is not reached without changing results."
        "\n\nIssues 10 and 13 (branch resolve): the old tree (commit b8ba864) loaded as a "
        "renamed package beside the new one in one process, every row of both in 31–41 "
        "interleaved rounds timed in process CPU time (the machine ran 8 helpers, load "
        "10–17 on 2 cores, so wall-clock medians meant little), median of the per-round "
        "ratios to pink+daqp, old → new. After the refactor (pinv and qp behind one "
        "interface, public LAPACK through scipy.linalg.lapack, limits as a contract), "
        "before hard limits: model pinv 0.466 → 0.488, model qp osqp 0.983 → 0.991, model "
        "qp daqp forced 1.580 → 1.554, adaptive pinv 0.868 → 0.874, adaptive qp osqp "
        "1.214 → 1.227, controller pinv 0.704 → 0.725, controller qp osqp 1.028 → 1.091, "
        "paper pinv 0.422 → 0.444, paper qp 0.522 → 0.524 (new/old paired 0.98–1.06). "
        "With hard limits in pinv (saturation in the null space; no saturation needed in "
        "these runs, so the cost is the box: the limits' bounds, ~3.5 µs, and the "
        "membership test, ~1 µs; 27 → 35 µs for the model stack's resolution at a fixed "
        "state), final run (41 rounds): model pinv 0.446 → 0.567 (new/old 1.28), adaptive "
        "pinv 0.866 → 1.021 (1.19), controller pinv 0.703 → 0.837 (1.22); model qp osqp "
        "0.951 → 1.020 (1.10), model qp daqp forced 1.706 → 1.802 (1.05), adaptive qp osqp "
        "1.234 → 1.492 (1.09), controller qp osqp 1.063 → 1.204 (1.11); paper rig (no "
        "limits) pinv 1.05, qp 1.04. The full simulated adaptive pinv step is no longer "
        "ahead of pink+daqp under this load (the old tree: 0.87×); the model step and the "
        "controller step are."
    )
    bench = Bench(
        "stack", "One control step of a priority stack (pinv, qp) and pink's solve_ik", notes
    )
    # ---------------------------------------------------------- paper rig
    g = "paper rig, 2 levels (adaptive servo + posture)"
    stack, q0 = paper_stack("pinv")
    paper_fns: dict[str, Callable[[], object]] = {"pinv": _loop(stack, q0, 0.033)}
    for label, kw in [
        ("qp osqp ws shortcut", {"qp_solver": "osqp"}),
        ("qp osqp ws forced", {"qp_solver": "osqp", "qp_shortcut": False}),
        (
            "qp osqp qpsolvers forced",
            {"qp_solver": "osqp", "qp_shortcut": False, "osqp_workspace": False},
        ),
        ("qp daqp shortcut", {"qp_solver": "daqp"}),
        ("qp daqp forced", {"qp_solver": "daqp", "qp_shortcut": False}),
        ("qp proxqp forced", {"qp_solver": "proxqp", "qp_shortcut": False}),
    ]:
        stack, q0 = paper_stack("qp", **kw)
        paper_fns[label] = _loop(stack, q0, 0.033)
    _add_paired(bench, g, _interleaved(paper_fns), "pinv")

    # ---------------------------------------------------------- Panda
    setup = panda_setup()
    rows: list[tuple[str, Callable[[dict[str, Any], str], Stack], str, dict[str, Any]]] = []
    for kind, build in (("model", panda_model_stack), ("adaptive", panda_adaptive_stack)):
        rows += [
            (kind, build, "pinv", {}),
            (kind, build, "qp osqp ws shortcut", {"qp_solver": "osqp"}),
            (kind, build, "qp osqp ws forced", {"qp_solver": "osqp", "qp_shortcut": False}),
            (
                kind,
                build,
                "qp osqp qpsolvers forced",
                {"qp_solver": "osqp", "qp_shortcut": False, "osqp_workspace": False},
            ),
            (kind, build, "qp daqp forced", {"qp_solver": "daqp", "qp_shortcut": False}),
        ]
    pinks = {"daqp": pink_step(setup, "daqp"), "osqp": pink_step(setup, "osqp")}
    for kind in ("model", "adaptive", "controller"):
        g = f"Panda, 3 levels, {kind}" if kind != "controller" else CONTROLLER_GROUP
        fns = {"pink solve_ik + daqp": pinks["daqp"], "pink solve_ik + osqp": pinks["osqp"]}
        for k2, build, label, kw in rows:
            solver = "pinv" if label == "pinv" else "qp"
            if k2 == kind:
                fns[label] = _loop(build(setup, solver, **kw), setup["q0"])
            elif kind == "controller" and k2 == "adaptive":
                fns[label] = panda_replay(setup, solver, **kw)
        samples = _interleaved(fns)
        ref = {"daqp": samples["pink solve_ik + daqp"], "osqp": samples["pink solve_ik + osqp"]}
        for i, (label, times) in enumerate(samples.items()):
            med, q1, q3 = _quartiles(times)
            # ratios paired round by round: both rows saw the same machine load
            r_d = statistics.median(t / b for t, b in zip(times, ref["daqp"], strict=True))
            r_o = statistics.median(t / b for t, b in zip(times, ref["osqp"], strict=True))
            note = "" if i == 0 else f"paired: {r_d:.2f}× pink+daqp, {r_o:.2f}× pink+osqp"
            bench.add(label, med, q1, q3, group=g, baseline=i == 0, note=note)
    _limits_bind(bench, setup)
    _breakdown(bench, setup)
    bench.write()


def _limits_bind(bench: Bench, setup: dict[str, Any]) -> None:
    """The hand out of reach: the limits bind at every step (pinv's SNS, qp's solver)."""
    g = "Panda, hand out of reach, limits bind"
    fns: dict[str, Callable[[], object]] = {}
    for label, solver, kw in (
        ("pinv", "pinv", {}),
        ("qp osqp ws shortcut", "qp", {"qp_solver": "osqp"}),
        ("qp daqp shortcut", "qp", {"qp_solver": "daqp"}),
    ):
        stack, q0 = panda_far_stack(setup, solver, **kw)
        fns[label] = _loop(stack, q0)
    _add_paired(bench, g, _interleaved(fns), "pinv")


def _add_paired(bench: Bench, group: str, samples: dict[str, list[float]], ref: str) -> None:
    """One row per case, the first the baseline; notes: the median per-round ratio."""
    base = samples[next(iter(samples))]
    for i, (label, times) in enumerate(samples.items()):
        med, q1, q3 = _quartiles(times)
        r = statistics.median(t / b for t, b in zip(times, base, strict=True))
        note = "" if i == 0 else f"paired: {r:.2f}× {ref}"
        bench.add(label, med, q1, q3, group=group, baseline=i == 0, note=note)


def _breakdown(bench: Bench, setup: dict[str, Any], steps: int = 3000) -> None:
    """Where the adaptive Panda pinv step goes: camera, target, estimator, resolution.

    A closed-loop run cut into its parts with timers around each call: the cameras
    are read first (``features.value`` at the new q: forward kinematics and the
    projection), and the servo gets that reading through a plain measurement
    function; the estimator's ``update`` is wrapped by a timer (~0.1 µs of overhead).
    """
    if quick():
        steps = 300
    features = panda_adaptive_parts(setup)["features"]
    box: dict[str, Any] = {}
    stack = panda_adaptive_stack(setup, "pinv", sensor=lambda s: box["x"])
    servo = stack.levels[0].tasks[0]
    target, est = servo._target, servo.estimator
    spent = [0.0]
    update = est.update

    def timed_update(dtheta: Any, dx: Any) -> bool:
        t0 = time.perf_counter()
        out = update(dtheta, dx)
        spent[0] = time.perf_counter() - t0
        return bool(out)

    est.update = timed_update
    # the servo level's SVD, timed inside the resolution (the level maths' own name)
    import sparedof.resolve.level_maths as stack_mod

    svd_thin = stack_mod.svd_thin
    svd_spent = [0.0]

    def timed_svd(A: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        t0 = time.perf_counter()
        out = svd_thin(A)
        svd_spent[0] += time.perf_counter() - t0
        return out

    stack_mod.svd_thin = timed_svd
    q = setup["q0"].copy()
    parts: dict[str, list[float]] = {
        "sensor (features.value, Pinocchio)": [],
        "target (ImageTarget)": [],
        "estimator update (JacobianEstimator.update, detector included)": [],
        "servo bookkeeping (Δθ, Δx, detections, error)": [],
        "stack resolution (pinv, 3 levels)": [],
        "of which: SVD of the servo level (12×7, LAPACK gesdd)": [],
        "controller step (target + estimator + bookkeeping + resolution)": [],
    }
    keys = list(parts)
    gc.disable()
    try:
        for k in range(steps):
            state = State(k * DT, q)
            t0 = time.perf_counter()
            box["x"] = features.value(q)
            t1 = time.perf_counter()
            target(state.t)
            t2 = time.perf_counter()
            spent[0] = svd_spent[0] = 0.0
            stack.observe(state)  # the servo reads box["x"], then updates its estimator
            t3 = time.perf_counter()
            v = stack.solve(state, DT)  # observed already: the resolution alone
            t4 = time.perf_counter()
            sens, targ, upd, res = t1 - t0, t2 - t1, spent[0], t4 - t3
            book = (t3 - t2) - targ - upd
            for key, dt_ in zip(
                keys,
                (sens, targ, upd, book, res, svd_spent[0], targ + upd + book + res),
                strict=True,
            ):
                parts[key].append(dt_)
            q = q + DT * v
    finally:
        gc.enable()
        del est.update
        stack_mod.svd_thin = svd_thin
    g = "Panda adaptive pinv step, parts"
    for key, times in parts.items():
        med, q1, q3 = _quartiles(times[100:])
        note = "observe − target − update" if key.startswith("servo") else ""
        if key.startswith("of which"):
            note = "inside the resolution (timer overhead ~0.1 µs)"
        if key.startswith("controller"):
            note = "per-step sum of the parts, sensor excluded"
        bench.add(key, med, q1, q3, group=g, note=note)


if __name__ == "__main__":
    main()
