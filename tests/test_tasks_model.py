"""Model-based tasks: FrameTask (position, pose) and ModelVisualServo, against
finite differences of the forward kinematics."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from sparedof.errors import ConfigurationError, FrameNotFound, ShapeError
from sparedof.resolve import Stack
from sparedof.tasks import FrameTask, ModelVisualServo, Posture, State


def fd_jacobian(f, q, h=1e-6):
    cols = []
    for i in range(q.size):
        dq = np.zeros(q.size)
        dq[i] = h
        cols.append((f(q + dq) - f(q - dq)) / (2 * h))
    return np.column_stack(cols)


def test_position_task_jacobian_is_minus_error_derivative(panda, rng):
    q = rng.uniform(panda.q_min, panda.q_max)
    task = FrameTask(panda, "panda_hand", np.array([0.4, 0.1, 0.5]))
    assert task.mode == "position" and task.size == 3
    J = task.jacobian(State(0.0, q))
    J_fd = -fd_jacobian(lambda x: task.error(State(0.0, x)).copy(), q)
    np.testing.assert_allclose(J, J_fd, atol=1e-7)


def test_pose_task_near_its_target(panda, rng):
    q = rng.uniform(panda.q_min, panda.q_max)
    M = panda.frame_placement(q, "panda_hand")
    task = FrameTask(panda, "panda_hand", M, mask=[1, 1, 1, 1, 1, 1])
    assert task.mode == "pose" and task.size == 6
    np.testing.assert_allclose(task.error(State(0.0, q)), 0.0, atol=1e-12)
    # at zero error, de/dq = −J (the log map's Jacobian is the identity there)
    J_fd = -fd_jacobian(lambda x: task.error(State(0.0, x)).copy(), q)
    np.testing.assert_allclose(task.jacobian(State(0.0, q)), J_fd, atol=1e-6)


def test_pose_task_converges_and_mask(panda):
    q = 0.5 * (panda.q_min + panda.q_max)
    T = panda.frame_placement(q, "panda_hand")
    T.translation += np.array([0.05, -0.02, 0.03])
    T.rotation = T.rotation @ pin.exp3(np.array([0.2, -0.1, 0.3]))
    task = FrameTask(panda, "panda_hand", T.homogeneous, gain=1.0)
    stack = Stack([task])
    norms = []
    for k in range(300):
        state = State(k * 0.01, q)
        norms.append(np.linalg.norm(task.error(state)))
        q = q + 0.01 * stack.solve(state, 0.01)
    assert np.all(np.diff(norms) < 0) and norms[-1] < 0.06 * norms[0]
    yawless = FrameTask(panda, "panda_hand", T, mask=[1, 1, 1, 1, 1, 0])
    assert yawless.size == 5 and yawless.jacobian(State(0.0, q)).shape == (5, 7)


def test_moving_target(panda):
    q = 0.5 * (panda.q_min + panda.q_max)
    p0 = panda.frame_position(q, "panda_hand")
    task = FrameTask(panda, "panda_hand", lambda t: p0 + np.array([0.0, 0.1 * t, 0.0]))
    np.testing.assert_allclose(task.error(State(1.0, q)), [0.0, 0.1, 0.0], atol=1e-12)


def test_frame_task_bad_input(panda):
    with pytest.raises(FrameNotFound, match="panda_hand"):
        FrameTask(panda, "panda_hnd", np.zeros(3))
    with pytest.raises(ShapeError):
        FrameTask(panda, "panda_hand", np.zeros(5))
    with pytest.raises(ConfigurationError, match="pose"):
        FrameTask(panda, "panda_hand", np.zeros(3), mode="pose")
    with pytest.raises(ShapeError, match="mask"):
        FrameTask(panda, "panda_hand", np.zeros(3), mask=[1, 0])


@pytest.fixture(scope="module")
def rig():
    from sparedof.features import paper_rig

    return paper_rig()


def test_model_servo_jacobian_and_priority(rig):
    servo = ModelVisualServo(rig.features, rig.target, gain=10.0)
    q = rig.q0.copy()
    J = servo.jacobian(State(0.0, q))
    J_fd = fd_jacobian(rig.features.value, q)
    np.testing.assert_allclose(J, J_fd, rtol=1e-5, atol=1e-4)
    # the model servo (rank 3) leaves one direction, and the posture takes it
    stack = Stack([servo, Posture(4, {2: -np.pi / 3}, gain=1.0)])
    dt, rms = 0.033, []
    for k in range(int(8.0 / dt)):
        state = State(k * dt, q)
        v = stack.solve(state, dt)
        rms.append(np.sqrt(np.mean(servo.error(state) ** 2)))
        q = q + dt * v
    assert stack.report[0].rank == 3 and stack.report[0].free_space.shape == (4, 1)
    assert abs(q[2] + np.pi / 3) < 0.05
    assert max(rms[30:]) < 10.0
    m = servo.metrics()
    np.testing.assert_allclose(m["error"], m["x_d"] - m["x"])
