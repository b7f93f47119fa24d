"""The hierarchical QP on nearly flat levels: a reach with a posture pushing past a limit.

Every level's QP is feasible by construction, so each of these must solve. A posture
row in the 4-dim free space of a position task has a Hessian AᵀA + λ²I of condition
~1e5 (a near-LP whose optimum sits on the limits): before the whitening of qp.py,
OSQP hit its iteration limit on it and proxqp reported it infeasible. The reference
is daqp (active set), at the same states.
"""

from __future__ import annotations

import numpy as np
import pytest
import qpsolvers

import sparedof as sd
from sparedof.errors import ConfigurationError, SolverError
from sparedof.resolve import Stack
from sparedof.tasks import FrameTask, JointLimits, Posture, State

FRAME = "panda_hand_tcp"
TOL = 1e-6  # limits hold to the solvers' tolerance, rad/s


def reach_and_push(robot, goal, push, gain=2.0):
    reach = FrameTask(robot, FRAME, goal, gain=gain, name="reach")
    return [reach, Posture(robot, push, gain=gain, name="push")]


def repro(robot):
    """The issue's case: joint 4 pushed 0.5 rad past its upper limit while reaching."""
    q0 = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])
    goal = robot.frame_position(q0, FRAME) + np.array([0.1, 0.1, -0.1])
    j4 = robot.joint_index("panda_joint4")
    return q0, goal, {"panda_joint4": robot.q_max[j4] + 0.5}


def test_reach_with_posture_past_a_limit_on_three_solvers(panda):
    """1.5 s of the issue's 4 s run (OSQP and proxqp failed at t = 0.53 s)."""
    q0, goal, push = repro(panda)
    limits = JointLimits(panda)
    j4 = panda.joint_index("panda_joint4")
    reach_error, q4 = {}, {}
    for solver in ("osqp", "proxqp", "daqp"):
        stack = Stack(reach_and_push(panda, goal, push), limits=[limits], solver="qp",
                      qp_solver=solver)  # fmt: skip
        log = sd.Simulation(panda, stack, dt=0.01, q0=q0).run(1.5, progress=False)
        assert log.q.shape == (150, 7)
        assert np.all(log.q >= panda.q_min - 1e-8) and np.all(log.q <= panda.q_max + 1e-8)
        assert np.all(np.abs(log.command) <= panda.v_max + TOL)
        assert any(r.solved_by == solver for r in stack.report)  # the solver did run
        reach_error[solver] = np.linalg.norm(goal - panda.frame_position(log.q[-1], FRAME))
        q4[solver] = log.q[-1, j4]
    start = np.linalg.norm(goal - panda.frame_position(q0, FRAME))
    assert reach_error["daqp"] < 0.1 * start  # the reach goes on while the posture presses
    assert q4["daqp"] > q0[j4] + 0.5  # and joint 4 went up as far as the room allowed
    for solver in ("osqp", "proxqp"):
        assert abs(reach_error[solver] - reach_error["daqp"]) < 1e-7
        assert abs(q4[solver] - q4["daqp"]) < 1e-6


def random_case(robot, rng):
    """A configuration near some limits, a reach goal, a posture pushing past limits."""
    lo, hi = robot.q_min, robot.q_max
    span = hi - lo
    q0 = rng.uniform(lo + 0.1 * span, hi - 0.1 * span)
    for j in rng.choice(7, size=int(rng.integers(1, 4)), replace=False):
        gap = rng.uniform(0.005, 0.05) * span[j]
        q0[j] = lo[j] + gap if rng.integers(2) else hi[j] - gap
    goal = robot.frame_position(q0, FRAME) + rng.uniform(-0.15, 0.15, 3)
    names = list(robot.joint_names)
    push = {}
    for j in rng.choice(7, size=int(rng.integers(1, 4)), replace=False):
        beyond = rng.uniform(0.2, 0.6)
        push[names[j]] = hi[j] + beyond if rng.integers(2) else lo[j] - beyond
    return q0, goal, push


@pytest.mark.parametrize("solver", ["osqp", "proxqp"])
def test_random_reach_and_push_family_agrees_with_daqp(panda, solver):
    """Random cases, 0.4 s each: every step solves, holds the limits, matches daqp."""
    rng = np.random.default_rng(7)
    limits = JointLimits(panda)
    dt = 0.01
    solved = 0
    worst = 0.0
    for _ in range(8):
        q0, goal, push = random_case(panda, rng)
        stack = Stack(reach_and_push(panda, goal, push), limits=[limits], solver="qp",
                      qp_solver=solver)  # fmt: skip
        ref = Stack(reach_and_push(panda, goal, push), limits=[limits], solver="qp",
                    qp_solver="daqp")  # fmt: skip
        q = q0.copy()
        for i in range(40):
            state = State(i * dt, q)
            v = stack.solve(state, dt)
            solved += sum(r.solved_by == solver for r in stack.report)
            lb, ub = (b.copy() for b in limits.bounds(q, dt))
            assert np.all(v >= lb - TOL) and np.all(v <= ub + TOL)
            worst = max(worst, float(np.max(np.abs(v - ref.solve(state, dt)))))
            q = q + v * dt
            assert np.all(q >= panda.q_min - 1e-8) and np.all(q <= panda.q_max + 1e-8)
    assert solved > 100  # the limits were active: the solver ran, not the shortcut
    assert worst < 1e-4, worst  # rad/s, the same optimum as the active-set solver


def flat_level(panda):
    """The state of the issue's case where OSQP first failed, and its stack's tasks."""
    q0, goal, push = repro(panda)
    return State(0.0, q0), goal, push


def test_osqp_fallback_is_explicit_and_counted(panda):
    """A first attempt that cannot converge (rho fixed at 1e-6) is solved once more with
    the fallback settings (rho = 1 fixed, cold start), and counted in ``fallbacks``."""
    state, goal, push = flat_level(panda)
    limits = JointLimits(panda)
    opts = {"rho": 1e-6, "adaptive_rho": False, "max_iter": 1000}
    stack = Stack(reach_and_push(panda, goal, push), limits=[limits], solver="qp",
                  qp_options=opts)  # fmt: skip
    v = stack.solve(state, 0.01)
    assert stack.qp_fallbacks == 1 and stack.report[1].solved_by == "osqp"
    ref = Stack(reach_and_push(panda, goal, push), limits=[limits], solver="qp",
                qp_solver="daqp").solve(state, 0.01)  # fmt: skip
    np.testing.assert_allclose(v, ref, atol=1e-6)


@pytest.mark.parametrize(
    ("solver", "options"),
    [("osqp", {"max_iter": 1}), ("proxqp", {"max_iter": 1}), ("daqp", {"iter_limit": 1})],
)
def test_genuine_failure_still_raises_with_the_problem(panda, solver, options):
    """No silent w = 0: a solve that cannot finish (the fallback included) raises, and
    the problem it carries is the level's, in w, which daqp solves."""
    state, goal, push = flat_level(panda)
    stack = Stack(reach_and_push(panda, goal, push), limits=JointLimits(panda), solver="qp",
                  qp_solver=solver, qp_shortcut=False, qp_options=options)  # fmt: skip
    with pytest.raises(SolverError) as info:
        stack.solve(state, 0.01)
    problem, level = info.value.problem, info.value.level
    assert isinstance(problem, qpsolvers.Problem) and level in (0, 1)
    assert problem.P.shape[0] == (7 if level == 0 else 4)  # w, in the free space
    assert qpsolvers.solve_problem(problem, solver="daqp").found
    if solver == "osqp":
        assert stack.qp_fallbacks == 1  # tried once more, then gave up


def test_unknown_proxqp_option_names_the_valid_ones(panda):
    state, goal, push = flat_level(panda)
    stack = Stack(reach_and_push(panda, goal, push), limits=JointLimits(panda), solver="qp",
                  qp_solver="proxqp", qp_shortcut=False,
                  qp_options={"eps_absolute": 1e-9})  # fmt: skip
    with pytest.raises(ConfigurationError, match="eps_abs"):
        stack.solve(state, 0.01)
