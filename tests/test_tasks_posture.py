"""Posture: joint targets by name, by index or by masked vector."""

from __future__ import annotations

import numpy as np
import pytest

from sparedof.errors import ConfigurationError, JointNotFound, ShapeError
from sparedof.tasks import LinearTask, Posture, State


def test_paper_task_by_name(arm4dof):
    task = Posture(arm4dof, {"joint3": -np.pi / 3})
    assert task.indices == (2,)
    q = np.array([0.0, -0.918, np.pi / 6, 1.553])
    state = State(0.0, q)
    np.testing.assert_allclose(task.error(state), [-np.pi / 3 - np.pi / 6])
    np.testing.assert_array_equal(task.jacobian(state), [[0, 0, 1, 0]])
    assert task.cost(q) == pytest.approx((np.pi / 6 + np.pi / 3) ** 2)


def test_error_is_minus_half_gradient_of_cost(rng):
    task = Posture(5, rng.normal(size=5), mask=[True, False, True, True, False])
    q = rng.normal(size=5)
    grad = np.zeros(5)
    h = 1e-6
    for i in range(5):
        dq = np.zeros(5)
        dq[i] = h
        grad[i] = (task.cost(q + dq) - task.cost(q - dq)) / (2 * h)
    state = State(0.0, q)
    J, e = task.jacobian(state), task.error(state)
    np.testing.assert_allclose(-2.0 * J.T @ e, grad, atol=1e-6)


def test_by_index_and_by_joints(arm4dof):
    a = Posture(4, {2: -1.0, 0: 0.5})
    assert a.indices == (2, 0)
    b = Posture(arm4dof, np.arange(4.0), joints=["joint2", 3])
    assert b.indices == (1, 3)
    np.testing.assert_array_equal(b.target, [1.0, 3.0])
    assert b.size == 2


def test_bad_input(arm4dof):
    with pytest.raises(JointNotFound, match="joint3"):
        Posture(arm4dof, {"jont3": 0.0})
    with pytest.raises(ConfigurationError, match="out of range"):
        Posture(4, {7: 0.0})
    with pytest.raises(ShapeError):
        Posture(4, [0.0, 1.0])
    with pytest.raises(ConfigurationError, match="gain"):
        Posture(4, {0: 0.0}, gain=-1.0)
    with pytest.raises(ConfigurationError, match="twice"):
        Posture(4, np.zeros(4), joints=[1, 1])
    task = Posture(4, {0: 0.0})
    with pytest.raises(ShapeError):
        task.error(State(0.0, np.zeros(3)))


def test_linear_task_constant_and_callable(rng):
    J = rng.normal(size=(2, 3))
    t = LinearTask(J, [1.0, 2.0])
    s = State(0.0, np.zeros(3))
    np.testing.assert_array_equal(t.jacobian(s), J)
    assert t.size == 2 and t.null_space(s) is None
    t2 = LinearTask(lambda st: J * st.t, lambda st: np.ones(2) * st.t)
    np.testing.assert_array_equal(t2.error(State(2.0, np.zeros(3))), [2.0, 2.0])
    with pytest.raises(ShapeError):
        LinearTask(J, [1.0, 2.0, 3.0])
