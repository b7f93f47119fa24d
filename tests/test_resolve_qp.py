"""The hierarchical QP: strict priority, agreement with pinv, limits, build/solve.

Every test runs on OSQP and on another installed solver."""

from __future__ import annotations

import numpy as np
import pytest
import qpsolvers

from sparedof.errors import SolverError, SolverNotFound
from sparedof.resolve import Stack
from sparedof.tasks import JointLimits, LinearTask, Posture, State
from stacks import frame_task, random_stack

SOLVERS = ["osqp", "daqp", "proxqp"]


@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize("shortcut", [False, True])
def test_strict_priority_on_panda(panda, rng, solver, shortcut):
    limits = JointLimits(panda)
    active = 0
    for _ in range(8):
        q = rng.uniform(panda.q_min, panda.q_max)
        state = State(0.0, q)
        tasks = random_stack(panda, rng, q, reach=0.2, gain=5.0)
        kw = dict(limits=limits, solver="qp", qp_solver=solver, qp_shortcut=shortcut)
        stack = Stack(tasks, **kw)
        v = stack.solve(state, 0.01)
        active += sum(r.solved_by == solver for r in stack.report)
        v1 = Stack(tasks[:1], **kw).solve(state, 0.01)
        J1 = tasks[0].jacobian(state)
        assert np.linalg.norm(J1 @ (v - v1)) < 1e-6
        lb, ub = limits.bounds(q, 0.01)
        assert np.all(v >= lb - 1e-6) and np.all(v <= ub + 1e-6)
    assert active > 0  # the solver did run


@pytest.mark.parametrize("solver", SOLVERS)
def test_agrees_with_pinv_when_no_limit_is_active(panda, rng, solver):
    limits = JointLimits(panda)
    mid = 0.5 * (panda.q_min + panda.q_max)
    for _ in range(5):
        q = mid + rng.uniform(-0.2, 0.2, size=7)
        p = panda.frame_position(q, "panda_hand")
        hand = frame_task(panda, "panda_hand", p + rng.normal(scale=0.01, size=3), gain=1.0)
        post = Posture(panda, mid, gain=0.5)
        state = State(0.0, q)
        vp = Stack([hand, post], limits=limits).solve(state, 0.01)
        stack = Stack([hand, post], limits=limits, solver="qp", qp_solver=solver,
                      qp_shortcut=False)  # fmt: skip
        vq = stack.solve(state, 0.01)
        lb, ub = limits.bounds(q, 0.01)
        assert np.all(vp > lb) and np.all(vp < ub)  # no inequality active
        assert [r.solved_by for r in stack.report] == [solver, solver]
        np.testing.assert_allclose(vq, vp, atol=1e-5)  # solver tolerance (eps 1e-7)
        shortcut = Stack([hand, post], limits=limits, solver="qp", qp_solver=solver)
        np.testing.assert_allclose(shortcut.solve(state, 0.01), vp, atol=1e-12)


@pytest.mark.parametrize("solver", ["osqp", "daqp"])
def test_limits_hold_over_a_long_randomized_run(panda, solver):
    rng = np.random.default_rng(7)
    limits = JointLimits(panda, gain=0.5)
    q = 0.5 * (panda.q_min + panda.q_max)
    dt = 0.01
    target = panda.frame_position(q, "panda_hand")
    hand = LinearTask(
        lambda s: panda.point_jacobian(s.q, "panda_hand"),
        lambda s: target - panda.frame_position(s.q, "panda_hand"),
        gain=20.0,
        name="hand",
    )
    post = Posture(panda, panda.q_max + 0.5, gain=5.0)  # pulls every joint past its limit
    stack = Stack([hand, post], limits=limits, solver="qp", qp_solver=solver)
    worst, calls = 0.0, 0
    for k in range(600):
        if k % 40 == 0:  # jump the target around, often out of reach
            target = target + rng.normal(scale=0.3, size=3)
        v = stack.solve(State(k * dt, q), dt)
        calls += sum(r.solved_by == solver for r in stack.report)
        worst = max(worst, float(np.max(np.abs(v) - panda.v_max)))
        q = q + dt * v
        worst = max(worst, limits.violation(q))
    assert worst < 1e-6
    assert calls > 100  # the limits were active for a good part of the run


@pytest.mark.parametrize("solver", ["osqp", "quadprog"])
def test_recovers_from_outside_the_limits(panda, solver):
    limits = JointLimits(panda)
    q = 0.5 * (panda.q_min + panda.q_max)
    q[1] = panda.q_max[1] + 0.3
    q[5] = panda.q_min[5] - 0.2
    target = panda.frame_position(q, "panda_hand")
    stack = Stack([frame_task(panda, "panda_hand", target)], limits=limits, solver="qp",
                  qp_solver=solver)  # fmt: skip
    dt = 0.01
    for k in range(300):
        v = stack.solve(State(k * dt, q), dt)
        assert np.all(np.abs(v) <= panda.v_max + 1e-6)
        q = q + dt * v
    assert limits.violation(q) < 1e-6


@pytest.mark.parametrize("solver", ["osqp", "daqp"])
def test_fulfilled_task_and_monotone_error(panda, solver):
    q = 0.5 * (panda.q_min + panda.q_max)
    p = panda.frame_position(q, "panda_hand")
    kw = dict(limits=JointLimits(panda), solver="qp", qp_solver=solver, qp_shortcut=False)
    still = Stack([frame_task(panda, "panda_hand", p), Posture(panda, q)], **kw)
    np.testing.assert_allclose(still.solve(State(0.0, q), 0.01), 0.0, atol=1e-6)
    task = frame_task(panda, "panda_hand", p + np.array([0.05, 0.05, -0.05]), gain=1.0)
    stack = Stack([task], **kw)
    norms = []
    for k in range(100):
        state = State(k * 0.01, q)
        norms.append(np.linalg.norm(task.error(state)))
        q = q + 0.01 * stack.solve(state, 0.01)
    assert np.all(np.diff(norms) < 0)


@pytest.mark.parametrize("solver", ["osqp", "daqp"])
def test_build_qp_is_the_problem_that_is_solved(panda, rng, solver):
    limits = JointLimits(panda)
    q = rng.uniform(panda.q_min, panda.q_max)
    tasks = random_stack(panda, rng, q, reach=0.2, gain=5.0)
    state = State(0.0, q)
    stack = Stack(tasks, limits=limits, solver="qp", qp_solver=solver, qp_shortcut=False)
    v = stack.solve(state, 0.01)
    problem = stack.build_qp(state, 0.01, 0)
    assert isinstance(problem, qpsolvers.Problem)
    w = qpsolvers.solve_problem(problem, solver="daqp").x
    np.testing.assert_allclose(w, stack.report[0].velocity, atol=1e-6)
    p2 = stack.build_qp(state, 0.01, 1)  # level 2 in its reduced variable
    r = stack.report[0].free_space.shape[1]  # less any joint level 1 left on a bound
    assert p2.P.shape[0] == p2.P.shape[1] <= r
    np.testing.assert_allclose(stack.solve(state, 0.01), v, atol=1e-9)  # nothing changed


@pytest.mark.parametrize(
    ("solver", "workspace", "options"),
    [
        ("osqp", True, {"max_iter": 1}),
        ("osqp", False, {"max_iter": 1}),
        ("daqp", False, {"iter_limit": 1}),
    ],
)
def test_failed_solve_raises_with_the_problem(solver, workspace, options):
    """An iteration limit too small to converge: the error carries the failed problem."""
    lim = JointLimits(q_min=-np.ones(3), q_max=np.ones(3), v_max=np.full(3, 0.1))
    task = LinearTask(np.eye(3), [5.0, -5.0, 5.0], name="far")
    stack = Stack([task], limits=lim, solver="qp", qp_solver=solver, qp_shortcut=False,
                  osqp_workspace=workspace, qp_options=options)  # fmt: skip
    with pytest.raises(SolverError) as info:
        stack.solve(State(0.0, np.zeros(3)), 0.01)
    assert isinstance(info.value.problem, qpsolvers.Problem) and info.value.level == 0


def test_unknown_solver_lists_the_installed_ones():
    with pytest.raises(SolverNotFound) as info:
        Stack([Posture(3, {0: 0.0})], solver="qp", qp_solver="gurobbi")
    assert "osqp" in info.value.valid and "osqp" in str(info.value)
