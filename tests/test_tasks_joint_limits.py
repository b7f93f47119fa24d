"""JointLimits: gain-scaled bounds, behaviour outside the limits, the avoidance task."""

from __future__ import annotations

import numpy as np
import pytest

from sparedof.errors import ConfigurationError, ShapeError
from sparedof.tasks import JointLimits, State
from sparedof.tasks.joint_limits import LimitAvoidance


def test_bounds_inside_the_limits():
    lim = JointLimits(q_min=[-1.0, -2.0], q_max=[1.0, 2.0], v_max=[1.0, 100.0], gain=0.5)
    lb, ub = lim.bounds(np.array([0.5, 0.0]), 0.1)
    np.testing.assert_allclose(lb, [-1.0, -10.0])  # v_max, then k (q_min − q)/dt
    np.testing.assert_allclose(ub, [1.0, 10.0])
    # one step at a bound covers a fraction k of the distance: never past the limit
    q = np.array([0.9, 1.9])
    lb, ub = lim.bounds(q, 0.1)
    assert np.all(q + 0.1 * ub <= lim.q_max) and np.all(q + 0.1 * lb >= lim.q_min)


def test_bounds_outside_the_limits_force_the_way_back():
    lim = JointLimits(q_min=[-1.0, -1.0], q_max=[1.0, 1.0], v_max=[2.0, 2.0], recovery=0.5)
    lb, ub = lim.bounds(np.array([1.5, -3.0]), 0.01)
    assert np.all(lb < ub)
    np.testing.assert_allclose([lb[0], ub[0]], [-2.0, -1.0])  # must go down, 1..2 rad/s
    np.testing.assert_allclose([lb[1], ub[1]], [1.0, 2.0])  # must go up
    assert lim.violation(np.array([1.5, -3.0])) == pytest.approx(2.0)


def test_robot_limits_and_continuous_joints(panda):
    lim = JointLimits(panda)
    np.testing.assert_array_equal(lim.q_max, panda.q_max)
    free = JointLimits(q_min=[-np.inf], q_max=[np.inf], v_max=[3.0])
    lb, ub = free.bounds(np.array([100.0]), 0.01)
    np.testing.assert_allclose([lb[0], ub[0]], [-3.0, 3.0])
    assert LimitAvoidance(free).activation(np.array([1e6]))[0] == 0.0


def test_avoidance_task_pulls_back_to_the_safe_zone():
    lim = JointLimits(q_min=[-1.0, -1.0], q_max=[1.0, 1.0], v_max=[1.0, 1.0])
    task = LimitAvoidance(lim)
    state = State(0.0, np.array([0.95, 0.0]))  # joint 0 past the critical boundary
    e, J = task.error(state), task.jacobian(state)
    assert e[0] == pytest.approx(0.8 - 0.95) and e[1] == 0.0
    np.testing.assert_allclose(J, np.diag([1.0, 0.0]))


def test_bad_limits():
    with pytest.raises(ConfigurationError, match="q_min must be < q_max"):
        JointLimits(q_min=[1.0], q_max=[0.0], v_max=[1.0])
    with pytest.raises(ShapeError):
        JointLimits(q_min=[0.0, 0.0], q_max=[1.0], v_max=[1.0])
    with pytest.raises(ConfigurationError, match="gain"):
        JointLimits(q_min=[0.0], q_max=[1.0], v_max=[1.0], gain=2.0)
    with pytest.raises(ConfigurationError, match="robot"):
        JointLimits()
    lim = JointLimits(q_min=[0.0], q_max=[1.0], v_max=[1.0])
    with pytest.raises(ShapeError):
        lim.bounds(np.zeros(2), 0.01)


def test_braking_bounds_stay_compatible_with_the_acceleration_limit():
    """With a_max, from any command inside the box, slowing down by a_max·dt is inside
    the next box: the position and acceleration boxes never conflict."""
    from sparedof.limits import AccelerationLimit, combined_bounds

    a_max, dt = np.array([5.0, 50.0]), 0.01
    lim = JointLimits(q_min=[-1.0, -1.0], q_max=[1.0, 1.0], v_max=[2.0, 2.0], a_max=a_max)
    acc = AccelerationLimit(a_max=a_max)
    rng = np.random.default_rng(0)
    for _ in range(200):
        q, v = rng.uniform(-1.0, 1.0, 2), np.zeros(2)
        for _ in range(100):  # drive each joint at the top of its box, towards its limit
            lb, ub = combined_bounds([lim, acc], q, dt, v)
            assert np.all(lb <= ub)
            lb0, ub0 = lim.bounds(q, dt)
            lba, uba = acc.bounds(q, dt, v)
            assert np.all(np.maximum(lb0, lba) <= np.minimum(ub0, uba) + 1e-12)  # no conflict
            v = ub.copy()
            q = q + dt * v
            assert lim.violation(q) <= 1e-12
    # for small distances the braking bound is the gain-scaled one
    near = JointLimits(q_min=[-1.0], q_max=[1.0], v_max=[10.0], a_max=[1e6])
    plain = JointLimits(q_min=[-1.0], q_max=[1.0], v_max=[10.0])
    q = np.array([1.0 - 1e-4])
    np.testing.assert_allclose(near.bounds(q, dt)[1], plain.bounds(q, dt)[1], rtol=1e-3)


def test_braking_bounds_outside_force_the_way_back_from_rest():
    lim = JointLimits(q_min=[-1.0], q_max=[1.0], v_max=[2.0], a_max=[10.0], recovery=0.5)
    lb, ub = lim.bounds(np.array([1.3]), 0.01)
    assert lb[0] == -2.0 and -0.1 <= ub[0] < 0.0  # back, at a speed reachable from rest
    with pytest.raises(ConfigurationError, match="a_max"):
        JointLimits(q_min=[-1.0], q_max=[1.0], v_max=[2.0], a_max=[0.0])
