"""AdaptiveVisualServo: model-free (it sees a measurement function and encoders only),
converges from the paper's wrong Ĵ(0), spares its detected redundancy."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import numpy as np
import pytest

from sparedof.errors import ConfigurationError, ShapeError
from sparedof.estimation import JacobianEstimator
from sparedof.resolve import Stack
from sparedof.tasks import AdaptiveVisualServo, Posture, State

J0_PAPER = 100.0 * np.vstack([np.eye(4)] * 2)  # the paper's deliberately wrong prior

# A camera rig written in plain numpy (no robot model anywhere): a yaw joint and
# three parallel pitch joints carry a crossbar of two points, seen by two pinholes.
NUMPY_RIG = textwrap.dedent(
    """
    import numpy as np

    def look_at(eye, target):
        z = np.asarray(target, float) - eye
        z /= np.linalg.norm(z)
        x = np.cross(z, [0.0, 0.0, 1.0])
        x /= np.linalg.norm(x)
        return np.column_stack([x, np.cross(z, x), z])   # world_R_camera, z forward

    EYES = [np.array([1.6, 0.10, 0.65]), np.array([1.6, -0.20, 0.65])]
    CAMS = [(e, look_at(e, [0.6, -0.05, 0.55])) for e in EYES]

    def points(q):
        c0, s0 = np.cos(q[0]), np.sin(q[0])
        a1, a2, a3 = q[1], q[1] + q[2], q[1] + q[2] + q[3]
        r = 0.4 * np.sin(a1) + 0.3 * np.sin(a2) + 0.2 * np.sin(a3)
        z = 0.3 + 0.4 * np.cos(a1) + 0.3 * np.cos(a2) + 0.2 * np.cos(a3)
        tip = np.array([c0 * r, s0 * r, z])
        side = np.array([-s0, c0, 0.0]) * 0.05          # along the pitch axes
        return [tip + side, tip - side]

    def sensor(state):
        out = []
        for eye, R in CAMS:
            for p in points(state.q):
                pc = R.T @ (p - eye)
                out += [1000.0 * pc[0] / pc[2] + 320.0, 1000.0 * pc[1] / pc[2] + 240.0]
        return np.array(out)
    """
)


def test_converges_with_a_plain_measurement_function() -> None:
    """No robot, no features, no Pinocchio: a numpy function and the encoders only."""
    code = NUMPY_RIG + textwrap.dedent(
        """
        import sys
        from sparedof.resolve import Stack
        from sparedof.tasks import AdaptiveVisualServo, State

        q0 = np.array([0.0, -0.918, np.pi / 6, 1.553])
        goal = sensor(State(0.0, q0 + np.array([0.15, 0.1, -0.1, 0.05])))
        servo = AdaptiveVisualServo(sensor, goal, J0=100 * np.vstack([np.eye(4)] * 2),
                                    rho=0.8, detector=None, gain=5.0, damping=20.0)
        stack = Stack([servo])
        q, dt, rms = q0.copy(), 0.01, []
        for k in range(800):
            state = State(k * dt, q)
            q = q + dt * stack.solve(state, dt)
            rms.append(float(np.sqrt(np.mean(servo.error(state) ** 2))))
        heavy = [m for m in ("pinocchio", "sparedof.robot", "sparedof.features",
                             "sparedof.camera") if m in sys.modules]
        print(rms[0], max(rms[-100:]), heavy)
        """
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    first, last, heavy = result.stdout.strip().split(" ", 2)
    assert heavy == "[]"
    assert float(first) > 10.0  # a real error to begin with, px
    assert float(last) < 0.05  # converged, px RMS


def _paper_run(rig, detector, seconds=10.0, dt=0.033, **stack_kw):
    servo = AdaptiveVisualServo(
        lambda s: rig.features.value(s.q),  # the simulated camera: pixels only
        rig.target,
        J0=J0_PAPER,
        rho=0.8,
        detector=detector,
        gain=10.0,
        damping=20.0,
    )
    stack = Stack([servo, Posture(4, {2: -np.pi / 3}, gain=1.0)], **stack_kw)
    q = rig.q0.copy()
    rms, theta3, room, qs = [], [], [], []
    for k in range(int(seconds / dt)):
        state = State(k * dt, q)
        qs.append(q)
        v = stack.solve(state, dt)
        rms.append(float(np.sqrt(np.mean(servo.error(state) ** 2))))
        theta3.append(q[2])
        room.append(stack.report[0].free_space.shape[1])
        q = q + dt * v
    return servo, np.array(rms), np.array(theta3), np.array(room), qs


@pytest.fixture(scope="module")
def rig():
    from sparedof.features import paper_rig

    return paper_rig()


RESOLUTIONS = [
    {},
    {"solver": "qp", "qp_solver": "osqp", "qp_shortcut": False},
    {"solver": "qp", "qp_solver": "daqp", "qp_shortcut": False},
]


@pytest.mark.parametrize("stack_kw", RESOLUTIONS, ids=["pinv", "qp-osqp", "qp-daqp"])
def test_paper_secondary_task_with_detection(rig, stack_kw):
    servo, rms, theta3, room, qs = _paper_run(rig, "gap", **stack_kw)
    assert servo.detections and servo.detections[0].kind == "detect"
    first = servo.detections[0]
    assert 0.5 < first.t < 10.0 and first.directions.shape == (4, 1)
    # the detected direction is close to the true null direction there (a test-only
    # reference: the servo itself never sees a Jacobian)
    n_true = rig.true_null_space(qs[first.step])[:, 0]
    assert abs(first.directions[:, 0] @ n_true) > np.cos(np.radians(10))
    assert room.max() >= 1 and room[first.step] == 1  # the servo spared it
    assert np.min(np.abs(theta3 + np.pi / 3)) < 0.1  # θ₃ went to −π/3 ...
    assert theta3[-1] < -0.7  # ... from +π/6, and stayed near it
    assert rms[int(3.0 / 0.033) :].max() < 10.0  # while the image error stays bounded, px


def test_paper_secondary_task_gets_no_room_without_detection(rig):
    servo, rms, theta3, room, _ = _paper_run(rig, None)
    assert servo.detections == []
    assert room.max() == 0  # the servo spares nothing
    assert theta3.min() > -0.5  # θ₃ never gets near −π/3
    assert rms[int(3.0 / 0.033) :].max() < 10.0


def test_metrics_and_double_observe(rig):
    est = JacobianEstimator(J0_PAPER, rho=0.8, detector="gap")
    servo = AdaptiveVisualServo(lambda s: rig.features.value(s.q), rig.target, est)
    q = rig.q0.copy()
    servo.observe(State(0.0, q))
    q2 = q + 1e-3
    servo.observe(State(0.033, q2))
    steps = est.steps
    servo.observe(State(0.033, q2))  # same time stamp: no second update
    assert est.steps == steps == 1
    m = servo.metrics()
    assert set(m) >= {"x", "x_d", "error", "sigma", "d", "rank"}
    np.testing.assert_allclose(m["error"], m["x_d"] - m["x"])
    assert m["sigma"].shape == (4,) and m["rank"] == 4
    assert servo.null_space(State(0.033, q2)).shape == (4, 0)


def test_bad_input_leaves_state_unchanged(rig):
    est = JacobianEstimator(J0_PAPER, rho=0.8)
    calls = {"n": 0}

    def sensor(state):
        calls["n"] += 1
        return rig.features.value(state.q) if calls["n"] < 3 else np.zeros(5)

    servo = AdaptiveVisualServo(sensor, rig.target, est)
    servo.observe(State(0.0, rig.q0))
    servo.observe(State(0.033, rig.q0 + 1e-3))
    J_before, steps, e_before = est.J.copy(), est.steps, servo.metrics()["error"]
    with pytest.raises(ShapeError, match="sensor"):
        servo.observe(State(0.066, rig.q0 + 2e-3))
    np.testing.assert_array_equal(est.J, J_before)
    assert est.steps == steps
    np.testing.assert_array_equal(servo.metrics()["error"], e_before)
    with pytest.raises(ShapeError):
        servo.observe(State(0.1, np.zeros(3)))
    with pytest.raises(ConfigurationError, match="not both"):
        AdaptiveVisualServo(sensor, rig.target, est, J0=J0_PAPER)
    with pytest.raises(ConfigurationError, match="callable"):
        AdaptiveVisualServo(np.zeros(8), rig.target, J0=J0_PAPER)
