"""Randomized hard-limit suite: both resolutions, the Panda and a generated chain,
starts inside, on and outside the limits, 1-3 levels.

After every sample: no position beyond a limit (1e-9 rad) for starts inside or on;
a joint outside its limit only moves back (its distance out never grows); the
commands hold the velocity box (and with acceleration limits the acceleration box)
to 1e-9.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import sparedof as sd
from sparedof.limits import AccelerationLimit
from sparedof.resolve import Stack
from sparedof.tasks import JointLimits, LinearTask, Posture, State
from stacks import frame_task

CHAIN = Path(__file__).resolve().parents[1] / "robots" / "chains" / "chain14.urdf"
TOL = 1e-9
DT = 0.01
STEPS = 30


@pytest.fixture(scope="module")
def chain() -> sd.Robot:
    return sd.Robot.from_urdf(CHAIN)


def _start(robot, rng: np.random.Generator, kind: str) -> np.ndarray:
    lo, hi = robot.q_min, robot.q_max
    q = rng.uniform(lo + 0.05 * (hi - lo), hi - 0.05 * (hi - lo))
    joints = rng.choice(robot.nv, size=min(3, robot.nv), replace=False)
    for j in joints:
        up = bool(rng.integers(2))
        if kind == "near":
            q[j] = hi[j] - 0.01 if up else lo[j] + 0.01
        elif kind == "on":
            q[j] = hi[j] if up else lo[j]
        elif kind == "outside":
            out = rng.uniform(0.05, 0.3)
            q[j] = hi[j] + out if up else lo[j] - out
    return q


def _levels(robot, frame: str, rng: np.random.Generator, q: np.ndarray, count: int) -> list:
    """Hand pushed far away (the limits must bind), a random linear task, a posture."""
    p = robot.frame_position(q, frame)
    levels = [frame_task(robot, frame, p + rng.normal(scale=0.5, size=3), gain=20.0)]
    if count >= 2:
        m = int(rng.integers(1, 4))
        J, e = rng.normal(size=(m, robot.nv)), 3.0 * rng.normal(size=m)
        levels.append(LinearTask(J, e, gain=2.0, name="rand"))
    if count >= 3:
        levels.append(Posture(robot, rng.uniform(robot.q_min, robot.q_max), gain=2.0))
    return levels


def _outside(robot, q: np.ndarray) -> np.ndarray:
    return np.maximum(np.maximum(robot.q_min - q, q - robot.q_max), 0.0)


def _run(robot, frame, solver, kind, seed, count, accel=False):
    rng = np.random.default_rng(seed)
    q = _start(robot, rng, kind)
    a_max = np.full(robot.nv, 20.0) if accel else None
    limits = [JointLimits(robot, a_max=a_max)]
    if accel:
        limits.append(AccelerationLimit(a_max=a_max))
    stack = Stack(_levels(robot, frame, rng, q, count), limits=limits, solver=solver)
    out0 = _outside(robot, q)
    prev = np.zeros(robot.nv)
    worst = {"position": 0.0, "velocity": 0.0, "acceleration": 0.0, "regress": 0.0}
    for k in range(STEPS):
        v = stack.solve(State(k * DT, q), DT)
        worst["velocity"] = max(worst["velocity"], float(np.max(np.abs(v) - robot.v_max)))
        if accel:
            jump = float(np.max(np.abs(v - prev) - a_max * DT))
            worst["acceleration"] = max(worst["acceleration"], jump)
        prev = v
        q = q + DT * v
        out = _outside(robot, q)
        inside = out0 == 0.0
        worst["position"] = max(worst["position"], float(np.max(out[inside], initial=0.0)))
        worst["regress"] = max(worst["regress"], float(np.max(out - out0)))  # never further out
        out0 = np.where(out == 0.0, 0.0, np.minimum(out, out0))
    return worst, stack


CASES = [
    (robot, solver, kind, count)
    for robot in ("panda", "chain")
    for solver in ("pinv", "qp")
    for kind in ("inside", "near", "on", "outside")
    for count in (1, 2, 3)
]


@pytest.mark.parametrize(("robot_name", "solver", "kind", "count"), CASES)
def test_hard_limits_hold(robot_name, solver, kind, count, panda, chain):
    robot, frame = (panda, "panda_hand") if robot_name == "panda" else (chain, "tool")
    seed = 100 * count + len(kind) + (robot_name == "chain")
    worst, _ = _run(robot, frame, solver, kind, seed, count)
    assert worst["position"] <= TOL, worst
    assert worst["regress"] <= TOL, worst
    assert worst["velocity"] <= TOL, worst


@pytest.mark.parametrize("solver", ["pinv", "qp"])
@pytest.mark.parametrize("kind", ["inside", "near", "on"])
def test_acceleration_limits_hold(solver, kind, panda):
    for seed in range(2):
        worst, _ = _run(panda, "panda_hand", solver, kind, seed, 1 + 2 * seed, accel=True)
        assert worst["position"] <= TOL, worst
        assert worst["velocity"] <= TOL, worst
        assert worst["acceleration"] <= TOL, worst


def test_outside_start_recovers_monotonically(panda):
    """A joint started beyond its limit walks back at every sample and gets inside."""
    for solver in ("pinv", "qp"):
        q = 0.5 * (panda.q_min + panda.q_max)
        q[3] = panda.q_max[3] + 0.3
        hand = frame_task(panda, "panda_hand", panda.frame_position(q, "panda_hand"))
        stack = Stack([hand], limits=JointLimits(panda), solver=solver)
        dist = [q[3] - panda.q_max[3]]
        for k in range(100):
            q = q + DT * stack.solve(State(k * DT, q), DT)
            dist.append(max(q[3] - panda.q_max[3], 0.0))
        assert np.all(np.diff(dist) <= 0.0) and dist[-1] == 0.0, (solver, dist[:5])


@pytest.mark.parametrize("solver", ["pinv", "qp"])
def test_lower_levels_cost_the_top_level_nothing(panda, solver):
    """With the limits active, the hand's task velocity is the same with or without the
    levels below it: they move only in its free space and inside the box."""
    for seed in range(4):
        rng = np.random.default_rng(seed)
        q = _start(panda, rng, "near")
        levels = _levels(panda, "panda_hand", rng, q, 3)
        state = State(0.0, q)
        alone = Stack(levels[:1], limits=JointLimits(panda), solver=solver).solve(state, DT)
        full = Stack(levels, limits=JointLimits(panda), solver=solver)
        v = full.solve(state, DT)
        J = panda.point_jacobian(q, "panda_hand")
        np.testing.assert_allclose(J @ v, J @ alone, atol=1e-6 if solver == "qp" else 1e-9)


@pytest.mark.parametrize("solver", ["pinv", "qp"])
def test_issue_13_case(panda, solver):
    """Issue 13's report: a hand pose task, joint 4 started 0.05 rad inside its upper
    limit. pinv crossed joints 4 and 6 by up to 1.11 rad; now every command is inside
    JointLimits.bounds() and no joint leaves its range."""
    from sparedof.tasks import FrameTask

    q = 0.5 * (panda.q_min + panda.q_max)
    q[3] = panda.q_max[3] - 0.05
    target = np.array(panda.frame_placement(q, "panda_hand").homogeneous)
    target[:3, 3] += [0.3, -0.4, 0.3]  # out of reach: the limits must bind
    hand = FrameTask(panda, "panda_hand", target, gain=10.0, mode="pose")
    limits = JointLimits(panda)
    stack = Stack([hand], limits=[limits], solver=solver)
    worst_bound = 0.0
    for k in range(300):
        lb, ub = (x.copy() for x in limits.bounds(q, DT))
        v = stack.solve(State(k * DT, q), DT)
        worst_bound = max(worst_bound, float(np.max(lb - v)), float(np.max(v - ub)))
        q = q + DT * v
        assert limits.violation(q) <= TOL, (k, q)
    assert worst_bound <= TOL
