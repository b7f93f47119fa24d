"""The pseudo-inverse resolution: strict priority, damping, free spaces, limits."""

from __future__ import annotations

import numpy as np
import pytest

import sparedof as sd
from sparedof.errors import ConfigurationError, ShapeError, SolverNotFound
from sparedof.resolve import Level, Stack
from sparedof.tasks import JointLimits, LinearTask, Posture, State
from sparedof.tasks.joint_limits import LimitAvoidance
from stacks import frame_task, random_stack


def test_strict_priority_on_panda(panda, rng):
    for _ in range(20):
        q = rng.uniform(panda.q_min, panda.q_max)
        state = State(0.0, q)
        tasks = random_stack(panda, rng, q)
        v = Stack(tasks).solve(state, 0.01)
        v1 = Stack(tasks[:1]).solve(state, 0.01)
        v12 = Stack(tasks[:2]).solve(state, 0.01)
        J1 = tasks[0].jacobian(state)
        J2 = tasks[1].jacobian(state)
        assert np.linalg.norm(J1 @ (v - v1)) < 1e-9
        assert np.linalg.norm(J1 @ (v12 - v1)) < 1e-9
        # level 2 is not disturbed by level 3 either (in level 1's free space)
        assert np.linalg.norm(J2 @ (v - v12)) < 1e-9


def test_first_level_is_damped_least_squares(rng):
    J = rng.normal(size=(3, 6))
    e = rng.normal(size=3)
    lam = 0.3
    task = LinearTask(J, e, gain=2.0, damping=lam)
    v = Stack([task]).solve(State(0.0, np.zeros(6)), 0.01)
    ref = np.linalg.solve(J.T @ J + lam**2 * np.eye(6), J.T @ (2.0 * e))
    np.testing.assert_allclose(v, ref, atol=1e-12)


def test_report_ranks_and_free_spaces(rng):
    n = 6
    J1 = rng.normal(size=(2, n))
    J1 = np.vstack([J1, J1[0] + J1[1]])  # rank 2 with 3 rows
    stack = Stack([LinearTask(J1, rng.normal(size=3), name="a"), Posture(n, {0: 0.3, 4: -1.0})])
    stack.solve(State(0.0, np.zeros(n)), 0.01)
    r1, r2 = stack.report
    assert r1.rank == 2 and r1.free_space.shape == (n, 4)
    assert r1.singular_values.shape == (3,) and r1.singular_values[2] < 1e-12
    np.testing.assert_allclose(J1 @ r1.free_space, 0.0, atol=1e-12)
    np.testing.assert_allclose(r1.free_space.T @ r1.free_space, np.eye(4), atol=1e-12)
    P = r1.projector
    np.testing.assert_allclose(P @ P, P, atol=1e-12)
    assert r2.rank == 2 and r2.free_space.shape == (n, 2)


def test_fulfilled_task_gives_zero_velocity(panda):
    q = panda.q_neutral.copy()
    p = panda.frame_position(q, "panda_hand")
    stack = Stack([frame_task(panda, "panda_hand", p), Posture(panda, q)])
    v = stack.solve(State(0.0, q), 0.01)
    np.testing.assert_allclose(v, 0.0, atol=1e-12)


def test_error_decreases_monotonically(panda):
    q = panda.q_neutral.copy()
    target = panda.frame_position(q, "panda_hand") + np.array([0.1, -0.05, 0.08])
    task = frame_task(panda, "panda_hand", target, gain=1.0)
    stack = Stack([task])
    dt, norms = 0.01, []
    for k in range(300):
        state = State(k * dt, q)
        norms.append(np.linalg.norm(task.error(state)))
        q = q + dt * stack.solve(state, dt)
    assert np.all(np.diff(norms) < 0)
    assert norms[-1] < 0.06 * norms[0]


def test_adaptive_null_space_is_the_free_space(rng):
    n = 5
    N, _ = np.linalg.qr(rng.normal(size=(n, 2)))
    J1 = rng.normal(size=(3, n))
    J1 = J1 - (J1 @ N) @ N.T  # the task really does not need N
    servo = LinearTask(J1, rng.normal(size=3), null_space=N, name="servo")
    post = Posture(n, {2: -np.pi / 3}, gain=1.0)
    stack = Stack([servo, post])
    v = stack.solve(State(0.0, np.zeros(n)), 0.01)
    Z1 = stack.report[0].free_space
    np.testing.assert_allclose(Z1 @ Z1.T, N @ N.T, atol=1e-12)
    v1 = Stack([servo]).solve(State(0.0, np.zeros(n)), 0.01)
    dv = v - v1
    np.testing.assert_allclose(dv, N @ (N.T @ dv), atol=1e-12)  # lower level acts in N only
    assert dv[2] < 0  # and drives θ₃ toward −π/3
    # with nothing detected, the secondary task gets no room
    blind = LinearTask(J1, servo.error(State(0.0, np.zeros(n))), null_space=np.zeros((n, 0)))
    s2 = Stack([blind, Posture(n, {2: -np.pi / 3})])
    np.testing.assert_allclose(s2.solve(State(0.0, np.zeros(n)), 0.01), v1, atol=1e-12)
    assert s2.report[1].rank == 0


def test_intersection_of_free_spaces(rng):
    n = 6
    J1 = rng.normal(size=(2, n))
    Z1 = np.linalg.svd(J1)[2][2:].T  # null(J1), 4-dim
    # N shares exactly one direction with null(J1)
    shared = Z1 @ rng.normal(size=4)
    shared /= np.linalg.norm(shared)
    other = rng.normal(size=n)
    N, _ = np.linalg.qr(np.column_stack([shared, other]))
    J2 = rng.normal(size=(1, n))
    stack = Stack([LinearTask(J1, name="a"), LinearTask(J2, null_space=N, name="b")])
    stack.solve(State(0.0, np.zeros(n)), 0.01)
    Z2 = stack.report[1].free_space
    assert Z2.shape == (n, 1)
    assert abs(abs(Z2[:, 0] @ shared) - 1.0) < 1e-9


def test_weighted_level_matches_weighted_least_squares(rng):
    n = 4
    Ja, Jb = rng.normal(size=(2, n)), rng.normal(size=(3, n))
    ea, eb = rng.normal(size=2), rng.normal(size=3)
    a = LinearTask(Ja, ea, name="a", damping=0.0)
    b = LinearTask(Jb, eb, name="b", gain=2.0, damping=0.0)
    v = Stack([Level([a, b], weights=[1.0, 0.1])]).solve(State(0.0, np.zeros(n)), 0.01)
    W = np.diag([1, 1, 0.1, 0.1, 0.1])
    J = np.vstack([Ja, Jb])
    r = np.concatenate([ea, 2.0 * eb])
    ref = np.linalg.lstsq(np.sqrt(W) @ J, np.sqrt(W) @ r, rcond=None)[0]
    np.testing.assert_allclose(v, ref, atol=1e-10)


def test_limits_saturate_and_recover_from_outside(panda):
    limits = JointLimits(panda)
    q = 0.5 * (panda.q_min + panda.q_max)
    q[3] = panda.q_max[3] + 0.2  # start beyond a limit
    # hold the hand where it is: the limit task recovers in the free space
    target = panda.frame_position(q, "panda_hand")
    task = frame_task(panda, "panda_hand", target, gain=5.0)
    stack = Stack([task], limits=limits)
    dt = 0.01
    for k in range(400):
        v = stack.solve(State(k * dt, q), dt)
        assert np.all(np.abs(v) <= panda.v_max + 1e-12)
        q = q + dt * v
    assert q[3] < panda.q_max[3]
    assert np.linalg.norm(task.error(State(0.0, q))) < 1e-3
    # a far target saturates the command: it keeps its direction, scaled to v_max
    far = frame_task(panda, "panda_hand", target + 2.0, gain=50.0)
    fast = Stack([far], limits=limits)
    v = fast.solve(State(0.0, q), dt)
    assert fast.saturation < 1.0
    assert np.max(np.abs(v) / panda.v_max) == pytest.approx(1.0)
    assert stack.report[-1].name == "limits"


def test_avoidance_activation_is_smooth():
    lim = JointLimits(q_min=[-1.0], q_max=[1.0], v_max=[1.0], safe=0.1, critical=0.5)
    qs = np.linspace(0.7, 1.2, 501)
    a = np.array([LimitAvoidance(lim).activation(np.array([x]))[0] for x in qs])
    assert np.all(a[qs <= 0.8] == 0.0) and np.all(a[qs >= 0.9] == 1.0)
    assert np.all(np.diff(a) >= 0) and np.max(np.abs(np.diff(a))) < 0.02


def test_bad_input():
    with pytest.raises(SolverNotFound, match="pinv"):
        Stack([Posture(3, {0: 0.0})], solver="nope")
    with pytest.raises(ConfigurationError, match="unique"):
        Stack([Posture(3, {0: 0.0}), Posture(3, {1: 0.0})])
    stack = Stack([Posture(3, {0: 0.0})])
    with pytest.raises(ShapeError):
        stack.solve(State(0.0, np.zeros(4)), 0.01)
    with pytest.raises(ConfigurationError, match="dt"):
        stack.solve(State(0.0, np.zeros(3)), 0.0)
    with pytest.raises(ConfigurationError, match="weights"):
        Level([Posture(3, {0: 0.0})], weights=[1.0, 2.0])
    assert sd.Stack is Stack


def test_avoidance_level_gives_the_limits_room(panda):
    limits = JointLimits(panda)
    q = 0.5 * (panda.q_min + panda.q_max)
    q[3] = panda.q_max[3] - 0.01  # deep in the avoidance band
    hand = frame_task(panda, "panda_hand", panda.frame_position(q, "panda_hand"))
    full_posture = Posture(panda, q + 0.3, gain=1.0)  # takes every joint left
    state = State(0.0, q)
    low = Stack([hand, full_posture], limits=limits)
    low.solve(state, 0.01)
    assert low.report[-1].name == "limits" and low.report[-1].rank == 0  # no room left
    mid = Stack([hand, full_posture], limits=limits, avoidance_level=1)
    v = mid.solve(state, 0.01)
    assert [r.name for r in mid.report] == ["hand", "limits", "posture"]
    assert mid.report[1].rank >= 1
    assert v[3] < 0  # pulled back from q_max although the posture pushes it up
    with pytest.raises(ConfigurationError, match="avoidance_level"):
        Stack([hand], limits=limits, avoidance_level=3)


@pytest.mark.filterwarnings("ignore:invalid value:RuntimeWarning")
def test_non_finite_task_error_is_reported():
    from sparedof.errors import NonFiniteError

    with pytest.raises(NonFiniteError):
        LinearTask(np.eye(2), [np.nan, 0.0])
    stack = Stack([LinearTask(np.eye(2), lambda s: np.array([np.nan, 0.0]), name="bad")])
    with pytest.raises(NonFiniteError, match="bad"):
        stack.solve(State(0.0, np.zeros(2)), 0.01)
    nanJ = Stack([LinearTask(lambda s: np.array([[np.nan, 1.0]]), [1.0], name="badJ")])
    with pytest.raises(NonFiniteError):
        nanJ.solve(State(0.0, np.zeros(2)), 0.01)


def test_a_repeated_state_is_observed_once(rng):
    calls = []

    class Counting(LinearTask):
        def observe(self, state):
            calls.append(state.t)

    stack = Stack([Counting(np.eye(3), [1.0, 0.0, 0.0])])
    s = State(0.5, np.zeros(3))
    stack.solve(s, 0.01)
    stack.solve(State(0.5, np.zeros(3)), 0.01)
    stack.solve(State(0.6, np.zeros(3)), 0.01)
    assert calls == [0.5, 0.6]


def test_bad_state_changes_no_task(rng):
    from sparedof.errors import NonFiniteError

    calls = []

    class Counting(LinearTask):
        def observe(self, state):
            calls.append(state.t)

    stack = Stack([Counting(np.eye(3), [1.0, 0.0, 0.0], name="c"), Posture(3, {0: 1.0})])
    stack.solve(State(0.0, np.zeros(3)), 0.01)
    with pytest.raises(ShapeError):
        stack.solve(State(0.1, np.zeros(4)), 0.01)
    with pytest.raises(NonFiniteError):
        stack.solve(State(0.1, np.array([0.0, np.nan, 0.0])), 0.01)
    with pytest.raises(ShapeError):
        stack.solve(State(0.1, [0.0, 0.0, 0.0]), 0.01)  # type: ignore[arg-type]
    assert calls == [0.0]


def test_intersection_tolerance(rng):
    n = 4
    J1 = np.array([[1.0, 0.0, 0.0, 0.0]])  # free space: e1, e2, e3
    tilt = np.radians(5.0)
    N = np.array([[np.sin(tilt)], [np.cos(tilt)], [0.0], [0.0]])  # 5° off e1
    tasks = [LinearTask(J1, name="a"), LinearTask(np.zeros((1, n)), null_space=N, name="b")]
    strict = Stack(tasks)
    strict.solve(State(0.0, np.zeros(n)), 0.01)
    assert strict.report[1].free_space.shape == (n, 0)
    loose = Stack(tasks, intersect_deg=10.0)
    loose.solve(State(0.0, np.zeros(n)), 0.01)
    Z = loose.report[1].free_space
    assert Z.shape == (n, 1) and abs(Z[1, 0]) == pytest.approx(1.0)  # e2, inside span(Z1)
    with pytest.raises(ConfigurationError, match="intersect_deg"):
        Stack(tasks, intersect_deg=95.0)
