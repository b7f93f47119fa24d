"""The Limit contract: VelocityLimit, AccelerationLimit and a user-defined limit, in
both resolutions."""

from __future__ import annotations

import numpy as np
import pytest

from sparedof.errors import ConfigurationError, ShapeError
from sparedof.limits import AccelerationLimit, Limit, VelocityLimit, combined_bounds
from sparedof.resolve import Stack
from sparedof.tasks import JointLimits, LinearTask, State

N = 4


class KeepJoint0Forward(Limit):
    """A user-defined limit: joint 0 may only move forward, at most 0.2 rad/s."""

    def __init__(self) -> None:
        self.n, self.name = N, "forward"
        self._lb = np.full(N, -1e10)
        self._ub = np.full(N, 1e10)
        self._lb[0], self._ub[0] = 0.0, 0.2

    def bounds(self, q, dt, v_prev=None):
        return self._lb, self._ub


def _task(rng: np.random.Generator) -> LinearTask:
    return LinearTask(rng.normal(size=(2, N)), rng.normal(size=2) * 5.0, gain=10.0, name="t")


@pytest.mark.parametrize("solver", ["qp", "pinv"])
def test_velocity_limit_holds(rng, solver):
    lim = VelocityLimit(v_max=np.full(N, 0.3))
    stack = Stack([_task(rng)], limits=[lim], solver=solver)
    v = stack.solve(State(0.0, np.zeros(N)), 0.01)
    assert np.max(np.abs(v)) <= 0.3 + 1e-9
    assert np.max(np.abs(v)) > 0.29  # the task wants more: the limit is active
    assert lim.violation(np.zeros(N), v) <= 1e-9


def test_acceleration_limit_in_qp(rng):
    a_max = np.full(N, 2.0)
    stack = Stack([_task(rng)], limits=[AccelerationLimit(a_max=a_max)], solver="qp")
    dt, q, prev = 0.01, np.zeros(N), np.zeros(N)
    for k in range(40):
        v = stack.solve(State(k * dt, q), dt)
        assert np.max(np.abs(v - prev) - a_max * dt) <= 1e-9
        prev, q = v, q + dt * v
    assert np.max(np.abs(v)) > 0.5  # it did speed up, step by step


def test_user_defined_limit_in_qp(rng):
    task = LinearTask(np.eye(N)[:1], [-1.0], gain=10.0, name="back")  # wants joint 0 back
    stack = Stack([task], limits=[KeepJoint0Forward()], solver="qp")
    v = stack.solve(State(0.0, np.zeros(N)), 0.01)
    assert 0.0 <= v[0] <= 0.2


def test_combined_bounds_intersect_and_stay_feasible():
    a = JointLimits(q_min=-np.ones(N), q_max=np.ones(N), v_max=np.full(N, 1.0))
    b = AccelerationLimit(a_max=np.full(N, 10.0))
    q = np.array([0.0, 0.99, 0.0, 0.0])
    lb, ub = combined_bounds([a, b], q, 0.01, v_prev=np.array([0.0, 0.0, 0.9, -0.9]))
    assert np.all(lb <= ub)
    np.testing.assert_allclose(ub[2], 1.0)  # min(v_max, 0.9 + 0.1)
    np.testing.assert_allclose(lb[3], -1.0)
    np.testing.assert_allclose(ub[1], 0.1)  # acceleration box, well inside the position one


def test_bad_limits():
    with pytest.raises(ConfigurationError, match="Limit objects"):
        Stack([LinearTask(np.eye(2), np.zeros(2), name="t")], limits=[object()])
    with pytest.raises(ConfigurationError, match="same joint count"):
        Stack(
            [LinearTask(np.eye(2), np.zeros(2), name="t")],
            limits=[VelocityLimit(v_max=[1.0, 1.0]), VelocityLimit(v_max=[1.0])],
        )
    with pytest.raises(ConfigurationError, match="a_max"):
        AccelerationLimit(a_max=[1.0, -1.0])
    with pytest.raises(ConfigurationError, match="robot or v_max"):
        VelocityLimit()
    with pytest.raises(ShapeError):
        AccelerationLimit(a_max=[1.0, 1.0]).bounds(np.zeros(3), 0.01)


def test_acceleration_limit_restarts_at_rest_when_time_goes_back(rng):
    a_max = np.full(N, 2.0)
    stack = Stack([_task(rng)], limits=[AccelerationLimit(a_max=a_max)], solver="pinv")
    q = np.zeros(N)
    for k in range(20):
        v = stack.solve(State(k * 0.01, q), 0.01)
        q = q + 0.01 * v
    assert np.max(np.abs(v)) > 0.3
    first = stack.solve(State(0.0, np.zeros(N)), 0.01)  # a new run: from rest again
    assert np.max(np.abs(first)) <= 2.0 * 0.01 + 1e-12


def test_conflicting_boxes_keep_the_earlier_limit():
    """A joint near its lower limit, moving down fast: the acceleration box lies below
    the position box. The position limit, first in the list, wins."""
    pos = JointLimits(q_min=[-1.0, -1.0], q_max=[1.0, 1.0], v_max=[5.0, 5.0])
    acc = AccelerationLimit(a_max=[10.0, 10.0])
    q, dt = np.array([-0.99, 0.0]), 0.01
    v_prev = np.array([-3.0, 0.0])
    lb, ub = combined_bounds([pos, acc], q, dt, v_prev)
    p_lb, _ = pos.bounds(q, dt)
    assert lb[0] == ub[0] == p_lb[0]  # the position box's lower end: never past q_min
    np.testing.assert_allclose([lb[1], ub[1]], [-0.1, 0.1])  # no conflict: intersection
    lb2, ub2 = combined_bounds([acc, pos], q, dt, v_prev)
    assert lb2[0] == ub2[0] == pytest.approx(-3.0 + 0.1)  # acceleration first: it wins
