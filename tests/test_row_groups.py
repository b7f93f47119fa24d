"""Rows without data: the row-masked estimator against exact per-row weighted least
squares with forgetting, the covariance forms' forget/clone/same_information, the noise
window that moves on without samples, and the servo's bridging of short gaps."""

from __future__ import annotations

import numpy as np
import pytest

from sparedof.errors import ConfigurationError
from sparedof.estimation import CertifiedEstimator, JacobianEstimator
from sparedof.estimation.covariance import make_covariance, same_information
from sparedof.estimation.noise import NoiseEstimate
from sparedof.measurement import Measurement
from sparedof.tasks import AdaptiveVisualServo
from sparedof.tasks.base import State


def exact_rows(J0, P0, rho, hs, xs, W):
    """Ĵ and each row's P in closed form: row i is its own least-squares problem over
    the steps it had data at, P_i⁻¹ = ρᴺ P0⁻¹ + Σ_k ρ^(N−k) w_ik h_k h_kᵀ (every step
    forgets, with or without data)."""
    m, n = J0.shape
    N = len(hs)
    P0i = np.linalg.inv(P0)
    J, Ps = np.zeros((m, n)), []
    for i in range(m):
        info, cross = rho**N * P0i, rho**N * J0[i] @ P0i
        for k, (h, x) in enumerate(zip(hs, xs, strict=True), start=1):
            if W[k - 1, i]:
                info = info + rho ** (N - k) * np.outer(h, h)
                cross = cross + rho ** (N - k) * x[i] * h
        P = np.linalg.inv(info)
        J[i] = cross @ P
        Ps.append(P)
    return J, Ps


def _rel(a, b):
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


def _data(seed, m=8, n=4, steps=120, keep=0.8):
    rng = np.random.default_rng(seed)
    J0, J = rng.normal(size=(m, n)) * 100, rng.normal(size=(m, n)) * 1000
    hs = rng.normal(size=(steps, n)) * 1e-2
    xs = hs @ J.T + rng.normal(size=(steps, m))
    W = np.repeat(rng.random((steps, m // 2)) < keep, 2, axis=1)  # per point (u, v)
    return J0, hs, xs, W


@pytest.mark.parametrize(
    "covariance, python_max_n",
    [("ud", 10), ("ud", 0), ("plain", 10)],  # unrolled kernel, numpy UD, the matrix P
)
def test_masked_rows_are_exact_per_row_least_squares(covariance, python_max_n):
    J0, hs, xs, W = _data(1)
    rho, n = 0.8, hs.shape[1]
    est = JacobianEstimator(
        J0, rho=rho, P0=np.eye(n), covariance=covariance, dead_zone=0.0, d_max=np.inf,
        python_max_n=python_max_n,
    )  # fmt: skip
    most = 1
    for h, x, w in zip(hs, xs, W, strict=True):
        assert est.update(h, np.where(w, x, np.nan), rows=w) == bool(w.any())
        most = max(most, est.covariance_groups)
    J_ref, P_ref = exact_rows(J0, np.eye(n), rho, hs, xs, W)
    assert most > 1  # the rows did part
    assert _rel(est.estimate, J_ref) < 1e-9
    for i in range(J0.shape[0]):
        assert _rel(est.row_covariance(i), P_ref[i]) < 1e-9
    with pytest.raises(ConfigurationError, match="row"):
        est.row_covariance(J0.shape[0])


def test_rows_rejoin_the_shared_covariance_once_forgotten():
    J0, hs, xs, W = _data(2, steps=300, keep=0.7)
    W[20:] = True  # data on every row from step 20 on
    est = JacobianEstimator(J0, rho=0.8, P0=np.eye(4), dead_zone=0.0, d_max=np.inf)
    groups = []
    for h, x, w in zip(hs, xs, W, strict=True):
        est.update(h, np.where(w, x, np.nan), rows=w)
        groups.append(est.covariance_groups)
    assert groups[19] > 1 and groups[-1] == 1
    J_ref, P_ref = exact_rows(J0, np.eye(4), 0.8, hs, xs, W)
    assert _rel(est.estimate, J_ref) < 1e-8  # the merge tolerance leaves nothing visible
    assert _rel(est.P, P_ref[0]) < 1e-8


def test_clean_rows_take_the_shared_path_bit_for_bit():
    J0, hs, xs, _ = _data(3, steps=40)
    a = JacobianEstimator(J0, detector="gap")
    b = JacobianEstimator(J0, detector="gap")
    for h, x in zip(hs, xs, strict=True):
        a.update(h, x)
        b.update(h, x, rows=np.ones(8, bool))
    np.testing.assert_array_equal(a.estimate, b.estimate)
    np.testing.assert_array_equal(a.P, b.P)
    assert b.covariance_groups == 1


def test_a_row_without_data_only_forgets():
    for kind in ("ud", "plain", "literal"):
        P0 = np.array([[2.0, 0.3], [0.3, 1.0]])
        cov = make_covariance(kind, P0, 0.8)
        twin = cov.clone()
        cov.forget(np.inf)
        np.testing.assert_allclose(cov.P, P0 / 0.8, rtol=1e-14)
        np.testing.assert_allclose(twin.P, P0, rtol=1e-14)  # the clone is independent
        assert not same_information(cov, twin, 1e-9)
        assert same_information(twin.clone(), twin, 1e-12)
        cov.forget(1.0)  # past the clamp: held there
        assert np.all(np.diag(cov.P) <= P0.max() / 0.8 + 1e-12)


def test_same_information_sees_a_tight_direction_behind_a_wound_up_one():
    U = np.eye(3)
    a = make_covariance("ud", U @ np.diag([1e10, 1.0, 1e-6]) @ U.T, 0.9)
    b = make_covariance("ud", U @ np.diag([1e10, 1.0, 2e-6]) @ U.T, 0.9)
    assert not same_information(a, b, 1e-3)  # 2× in the tight direction


def test_noise_window_moves_on_without_samples():
    rng = np.random.default_rng(4)
    ne = NoiseEstimate(4, None, True, window=16, floor_px=0.0)
    none = np.zeros(4, bool)
    for _ in range(20):  # large samples
        ne.record(rng.normal(size=4) * 10.0, 1.0)
    big = ne.variance()
    for _ in range(16):  # steps without a sample: the large ones age out ...
        ne.record(np.zeros(4), 1.0, rows=none)
    for _ in range(8):  # ... and 8 small ones are all the estimate is made of
        ne.record(rng.normal(size=4) * 0.1, 1.0)
    assert ne.variance() < 1e-3 * big


def _servo(estimator, sensor, **kw):
    return AdaptiveVisualServo(sensor, np.zeros(4), estimator, excite=False, **kw)


class _Est(JacobianEstimator):
    """Records what the servo feeds it."""

    def __init__(self, *a, **k):
        super().__init__(*a, **k)
        self.fed = []

    def update(self, dtheta, dx, rows=None, *, frames=1):
        self.fed.append((np.array(dtheta), np.array(dx), rows, frames))
        return super().update(dtheta, dx, rows=rows, frames=frames)


def test_servo_bridges_a_short_gap_with_one_pair_on_every_row():
    J = np.array([[100.0, 0.0], [0.0, 100.0], [50.0, 50.0], [0.0, 80.0]])
    hidden = {2}

    def sensor(state):
        x = J @ state.q
        valid = np.ones(4, bool)
        if round(state.t) in hidden:
            valid[2:] = False  # the second point missing at t = 2
        return Measurement(np.where(valid, x, np.nan), valid)

    est = _Est(J * 0.9, detector="gap")
    servo = _servo(est, sensor, outlier_gate=False)
    assert servo.bridge == 3
    qs = [np.array([0.01 * k, -0.02 * k + 0.001 * k * k]) for k in range(5)]
    for t, q in enumerate(qs):
        servo.observe(State(float(t), q))
    # t = 1: a step; t = 2: held; t = 3: one pair from t = 1 over two frames; t = 4: a step
    assert len(est.fed) == 3
    h, dx, rows, frames = est.fed[1]
    np.testing.assert_allclose(h, qs[3] - qs[1])
    np.testing.assert_allclose(dx, J @ (qs[3] - qs[1]))
    assert rows is None and frames == 2
    # without bridging: row-masked steps, the missing point no evidence
    est0 = _Est(J * 0.9, detector="gap")
    servo0 = _servo(est0, sensor, outlier_gate=False, bridge=0)
    for t, q in enumerate(qs):
        servo0.observe(State(float(t), q))
    masks = [f[2] for f in est0.fed]
    assert masks[0] is None and masks[1] is not None and not masks[1][2:].any()
    with pytest.raises(ConfigurationError, match="bridge"):
        _servo(est0, sensor, bridge=-1)


def test_certified_window_keeps_complete_pairs_only():
    rng = np.random.default_rng(5)
    J = rng.normal(size=(4, 3)) * 100
    est = CertifiedEstimator(np.zeros((4, 3)), window=64)
    rows = np.array([True, True, False, False])
    for k in range(40):
        h = rng.normal(size=3) * 1e-2
        partial = k % 4 == 3
        dx = np.where(rows, J @ h, np.nan) if partial else J @ h
        est.update(h, dx, rows=rows if partial else None)
    assert est._filled == 30  # the 10 partial pairs are no evidence
    assert np.all(np.isfinite(est._Y[: est._filled]))
    assert est.control.covariance_groups > 1  # ... but their rows with data were learnt


def test_a_longer_gap_feeds_the_held_steps_row_masked():
    J = np.array([[100.0, 0.0], [0.0, 100.0], [50.0, 50.0], [0.0, 80.0]])

    def sensor(state):
        valid = np.ones(4, bool)
        valid[2:] = round(state.t) not in (2, 3)  # the second point missing twice
        return Measurement(np.where(valid, J @ state.q, np.nan), valid)

    est = _Est(J * 0.9, detector="gap")
    servo = _servo(est, sensor, outlier_gate=False, bridge=1)
    qs = [np.array([0.01 * k, -0.02 * k + 0.001 * k * k]) for k in range(6)]
    for t, q in enumerate(qs):
        servo.observe(State(float(t), q))
    # t = 2 held; t = 3: the gap is longer than 1, so the held step and this one go
    # row-masked (the first point only); t = 4: masked (the second point back, not both
    # ends); t = 5: a step on every row. Nothing is lost, nothing is made up.
    steps = [(f[0], f[2]) for f in est.fed]
    assert len(steps) == 5
    for (h, rows), k in zip(steps[1:4], (2, 3, 4), strict=True):
        np.testing.assert_allclose(h, qs[k] - qs[k - 1])
        assert rows is not None and rows[:2].all() and not rows[2:].any()
    assert steps[4][1] is None


def test_the_detector_waits_while_rows_have_their_own_covariance():
    from sparedof.estimation.detectors import GapDetector

    class Counting(GapDetector):
        checks = 0

        def observe(self, snap):
            type(self).checks += 1
            return super().observe(snap)

    J0, hs, xs, W = _data(6, steps=60)
    W[:] = True
    W[10, 2:4] = False  # one point misses one step
    est = JacobianEstimator(J0, detector=Counting(refresh=1))
    seen = []
    for h, x, w in zip(hs, xs, W, strict=True):
        before = Counting.checks
        est.update(h, np.where(w, x, np.nan), rows=w)
        seen.append((est.covariance_groups, Counting.checks - before))
    assert all(n == 0 for groups, n in seen if groups > 1)
    assert seen[9] == (1, 1) and seen[10][0] == 2
