"""The adaptive servo on a real tracker's output: missing points, outliers, re-acquisition,
too few features, and feed-forward of a moving target (paper rig, short runs)."""

from __future__ import annotations

import numpy as np
import pytest

from sparedof.estimation import JacobianEstimator
from sparedof.faults import FaultySensor
from sparedof.features import paper_rig
from sparedof.measurement import Measurement
from sparedof.resolve import Stack
from sparedof.sim import FeatureSensor
from sparedof.tasks import AdaptiveVisualServo, Posture, State
from sparedof.tasks.adaptive_servo import HOLD_WEIGHT

J0 = 100.0 * np.vstack([np.eye(4)] * 2)
DT = 0.033


@pytest.fixture(scope="module")
def rig():
    return paper_rig()


def _run(rig, sensor, seconds, *, feedforward="off", gate=True, detector="gap"):
    est = JacobianEstimator(J0, rho=0.8, detector=detector)
    servo = AdaptiveVisualServo(
        sensor, rig.target, est, gain=10.0, damping=20.0, feedforward=feedforward,
        outlier_gate=gate,
    )  # fmt: skip
    stack = Stack([servo, Posture(4, {2: -np.pi / 3}, gain=1.0)])
    q = rig.q0.copy()
    true_err, used, idle = [], [], []
    for k in range(round(seconds / DT)):
        state = State(k * DT, q)
        v = stack.solve(state, DT)
        true_err.append(rig.target(state.t) - rig.features.value(q))  # truth, for the test
        used.append(servo.metrics()["used"])
        idle.append(servo.idle)
        q = q + DT * v
    return servo, np.array(true_err), np.array(used), np.array(idle)


def _rms(err, after_s=1.0):
    return float(np.sqrt(np.mean(err[round(after_s / DT) :] ** 2)))


def test_feedforward_removes_the_lag(rig) -> None:
    sensor = FeatureSensor(rig.features)
    _, lag, _, _ = _run(rig, sensor, 6.0, detector=None)
    _, ff, _, _ = _run(rig, FeatureSensor(rig.features), 6.0, feedforward="auto", detector=None)
    _, fd, _, _ = _run(
        rig, FeatureSensor(rig.features), 6.0, feedforward="difference", detector=None
    )
    # the proportional loop's lag behind the circle, px, after the transient
    assert _rms(lag, 3.0) > 3.0
    assert _rms(ff, 3.0) < 1.0 and _rms(fd, 3.0) < 1.0


def test_one_bad_frame_moves_neither_the_estimate_nor_the_command(rig) -> None:
    spike = 120  # the frame, once the estimate has converged (t = 3.96 s)

    def spiked(state):
        x = rig.features.value(state.q)
        if abs(state.t - spike * DT) < 1e-9:
            x = x.copy()
            x[2] += 300.0  # point 2 in camera 1, one frame
        return x

    seconds = (spike + 3) * DT
    clean, e_clean, _, _ = _run(rig, FeatureSensor(rig.features), seconds, detector=None)
    robust, e_robust, used, _ = _run(rig, spiked, seconds, detector=None)
    naive, _, _, _ = _run(rig, spiked, seconds, gate=False, detector=None)
    assert robust.outlier_gate.rejected.tolist() == [0, 1, 0, 0]
    assert used[spike].tolist() == [1, 0, 1, 1] and used[spike + 1].all()
    scale = np.linalg.norm(clean.estimator.estimate)
    assert np.linalg.norm(robust.estimator.estimate - clean.estimator.estimate) < 0.02 * scale
    assert np.linalg.norm(naive.estimator.estimate - clean.estimator.estimate) > 0.1 * scale
    assert np.abs(e_robust - e_clean).max() < 0.5  # px: one frame on 3 points of 4


def test_missing_points_keep_the_run_going_and_come_back(rig) -> None:
    sensor = FaultySensor(FeatureSensor(rig.features), missing=0.3, occlude="point1@1.0:1.5")
    servo, err, used, idle = _run(rig, sensor, 3.0)
    hidden = slice(round(1.0 / DT) + 1, round(1.5 / DT))
    assert not used[hidden, 0].any() and not used[hidden, 2].any()  # point1, both cameras
    assert used[round(1.6 / DT) :, [0, 2]].mean() > 0.8  # re-acquired after the occlusion
    assert not idle.any()
    assert _rms(err) < 10.0
    assert servo.metrics()["missing"].sum() >= sensor.hidden_count.sum() - 1


def test_too_few_features_idle_and_say_so(rig) -> None:
    def blind(state):
        return Measurement(np.full(8, np.nan), np.zeros(8, bool))

    est = JacobianEstimator(J0, rho=0.8)
    servo = AdaptiveVisualServo(blind, rig.target, est, gain=10.0)
    stack = Stack([servo, Posture(4, {2: -np.pi / 3}, gain=1.0)])
    state = State(0.1, rig.q0.copy())
    v = stack.solve(state, DT)
    assert servo.idle and servo.metrics()["idle"] == 1.0
    assert not servo.error(state).any() and not servo.jacobian(state).any()
    assert np.isnan(servo.metrics()["error"]).all()
    # it commands nothing: the only motion is the posture's own joint (what room an idle
    # level leaves below is the resolution's rule)
    np.testing.assert_array_equal(v[[0, 1, 3]], np.zeros(3))
    assert est.steps == 0


def test_an_unseen_point_is_held_at_low_weight_not_swept_away() -> None:
    """An untrusted point keeps its Jacobian rows at HOLD_WEIGHT with a zero error: the
    trusted point is servoed as before, and where the trusted rows leave joint freedom
    (2 points, 7 joints) the command moves the unseen point little, instead of the
    minimum-norm command that zero rows give (chain7 at 0.3 px: 1000 px off)."""
    rng = np.random.default_rng(3)
    J = rng.normal(size=(4, 7)) * 300.0  # px/rad, two points of 2 coordinates
    x_d = np.array([10.0, -5.0, 20.0, 8.0])
    gone = {"on": False}

    def sensor(state):
        x = J @ state.q
        return np.where([gone["on"]] * 2 + [False] * 2, np.nan, x)

    est = JacobianEstimator(J, rho=0.99, P0=1e-6 * np.eye(7))  # a known Jacobian
    servo = AdaptiveVisualServo(
        sensor, lambda t: x_d, est, gain=10.0, damping=20.0, feedforward="off",
        outlier_gate=False,
    )  # fmt: skip
    stack = Stack([servo])
    q = np.zeros(7)
    stack.solve(State(0.0, q), DT)
    gone["on"] = True
    state = State(DT, q)
    v = stack.solve(state, DT)
    assert servo.metrics()["used"].tolist() == [0, 1]
    Jt = servo.jacobian(state)
    assert np.allclose(Jt[:2], HOLD_WEIGHT * J[:2]) and np.allclose(Jt[2:], J[2:])
    assert np.allclose(servo.error(state)[:2], 0.0)
    # the trusted point is servoed as with zero rows (to 1 %)...
    e2 = x_d[2:] - J[2:] @ q
    J2 = J[2:]
    free = J2.T @ np.linalg.solve(J2 @ J2.T + 400.0 * np.eye(2), 10.0 * e2)  # zero rows
    assert np.linalg.norm(J2 @ v - J2 @ free) < 0.01 * np.linalg.norm(J2 @ free)
    # ... and the unseen one moves much less than under the minimum-norm command
    assert np.linalg.norm(J[:2] @ v) < 0.2 * np.linalg.norm(J[:2] @ free)
