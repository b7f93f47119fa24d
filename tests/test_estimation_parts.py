"""The estimator's parts, each alone: the covariance forms against exact least squares,
the UD kernels against their reference, the step filter, the noise estimate, the
excitation meter, the error covariance, and the detectors' snapshot."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sparedof.estimation import EstimateSnapshot, GapDetector, JacobianEstimator, ud_factor
from sparedof.estimation.covariance import make_covariance
from sparedof.estimation.error_covariance import ErrorCovariance
from sparedof.estimation.excitation import ExcitationMeter
from sparedof.estimation.noise import NoiseEstimate
from sparedof.estimation.paper import PAPER_JACOBIAN, PAPER_PRIOR
from sparedof.estimation.steps import StepFilter
from sparedof.estimation.ud import bierman_update
from sparedof.estimation.ud_kernel import BiermanWork, bierman_update_array
from sparedof.estimation.windup import rank_deficient_plant


def _rich_run(n: int, steps: int, seed: int = 0):
    J = rank_deficient_plant(8, n, min(8, n), seed=n)
    rng = np.random.default_rng(seed)
    H = rng.normal(size=(steps, n)) * 1e-3
    return J, H, H @ J.T + 0.01 * rng.normal(size=(steps, 8))


@pytest.mark.parametrize("n", [4, 7])
@pytest.mark.parametrize("rho", [0.8, 0.98])
def test_plain_is_exact_exponentially_weighted_least_squares(n, rho):
    """1500 rich updates: plain P and Ĵ equal the information-form solution throughout."""
    _, H, X = _rich_run(n, 1500)
    J0 = 100.0 * np.eye(8, n)
    est = JacobianEstimator(J0, rho=rho, covariance="plain", dead_zone=0.0, d_max=np.inf)
    info, cross = np.eye(n), J0.copy()  # P0 = I: Ĵ P⁻¹ = J0 at the start
    worst_J = worst_P = 0.0
    for k, (h, x) in enumerate(zip(H, X, strict=True)):
        est.update(h, x)
        info = rho * info + np.outer(h, h)
        cross = rho * cross + np.outer(x, h)
        if k % 100 == 99:
            J_ref = np.linalg.solve(info, cross.T).T
            P_ref = np.linalg.inv(info)
            worst_J = max(worst_J, float(np.linalg.norm(est.J - J_ref) / np.linalg.norm(J_ref)))
            worst_P = max(worst_P, float(np.linalg.norm(est.P - P_ref) / np.linalg.norm(P_ref)))
            assert np.array_equal(est.P, est.P.T)  # kept exactly symmetric
    assert worst_J < 1e-9 and worst_P < 1e-8, (worst_J, worst_P)


def test_literal_eq5_loses_positiveness_where_plain_and_ud_do_not():
    """The issue's case: random Δθ at ρ = 0.8; eq. (5) as printed drifts asymmetric."""
    J, H, X = _rich_run(4, 400)
    ests = {
        c: JacobianEstimator(100.0 * np.eye(8, 4), rho=0.8, covariance=c)
        for c in ("literal", "plain", "ud")
    }
    with np.errstate(all="ignore"):
        for h, x in zip(H, X, strict=True):
            for est in ests.values():
                est.update(h, x)
    lit = ests["literal"].P
    assert np.abs(lit - lit.T).max() > 1e6  # the antisymmetric part grew by 1/ρ a step
    assert np.linalg.eigvals(lit).real.min() < 0.0
    np.testing.assert_allclose(ests["plain"].P, ests["ud"].P, rtol=1e-8, atol=1e-6)
    assert np.linalg.eigvalsh(ests["plain"].P).min() > 0.0
    for c in ("plain", "ud"):
        assert np.linalg.norm(ests[c].J - J) / np.linalg.norm(J) < 0.03


@pytest.mark.parametrize("n", [3, 9, 16])
def test_numpy_ud_form_matches_the_reference_loop(n):
    rng = np.random.default_rng(n)
    A = rng.normal(size=(n, n))
    U, d = ud_factor(A @ A.T + np.eye(n))
    cols = [[float(U[i, j]) for i in range(j)] for j in range(n)]
    d_ref = d.tolist()
    Ua, da, work = U.copy(), d.copy(), BiermanWork(n)
    for k in range(40):
        h = rng.normal(size=n) * 10.0 ** rng.uniform(-4, 0)
        d_max = 1e3 if k % 3 else math.inf
        K_ref = bierman_update(cols, d_ref, h.tolist(), 0.9, d_max)
        K = bierman_update_array(Ua, da, h, 0.9, d_max, work)
        np.testing.assert_allclose(K, K_ref, rtol=1e-12, atol=1e-300)
        np.testing.assert_allclose(da, d_ref, rtol=1e-12)
    U_ref = np.eye(n)
    for j, col in enumerate(cols):
        U_ref[:j, j] = col
    np.testing.assert_allclose(Ua, U_ref, rtol=1e-10, atol=1e-12)


def test_reference_switch_selects_the_loop(monkeypatch):
    P0 = np.eye(5)
    monkeypatch.setenv("SPAREDOF_KERNELS", "fast")
    assert make_covariance("ud", P0, 0.8).storage == "unrolled"
    assert make_covariance("ud", P0, 0.8, python_max_n=0).storage == "array"
    monkeypatch.setenv("SPAREDOF_KERNELS", "reference")
    for p in (0, 10):
        assert make_covariance("ud", P0, 0.8, python_max_n=p).storage == "loop"


def test_covariance_forms_alone_give_the_rls_gain():
    rng = np.random.default_rng(1)
    A = rng.normal(size=(5, 5))
    P0 = A @ A.T + np.eye(5)
    forms = [make_covariance(c, P0, 0.9) for c in ("ud", "plain", "literal")]
    forms.append(make_covariance("ud", P0, 0.9, python_max_n=0))
    P = P0.copy()
    for _ in range(20):
        h = rng.normal(size=5) * 0.1
        K = P @ h / (0.9 + h @ P @ h)
        P = (P - np.outer(K, h @ P)) / 0.9
        for f in forms:
            np.testing.assert_allclose(f.update(h, math.inf), K, rtol=1e-10)
            np.testing.assert_allclose(f.P, P, rtol=1e-9)
            U, d = f.factor()
            np.testing.assert_allclose((U * d) @ U.T, P, rtol=1e-8)


def test_step_filter_dead_zone_and_summing():
    f = StepFilter(2, 1, dead_zone=1e-3, min_motion2=0.0, max_steps=10)
    assert f.accept(np.array([1e-4, 0.0]), np.array([1.0]), 1e-8) is None
    h = np.array([1e-2, 0.0])
    got = f.accept(h, np.array([1.0]), 1e-4)
    assert got is not None and got[0] is h
    f = StepFilter(2, 1, dead_zone=1e-3, min_motion2=(3e-2) ** 2, max_steps=10)
    assert f.accept(h, np.array([1.0]), 1e-4) is None
    assert f.accept(np.zeros(2), np.array([0.5]), 0.0) is None  # dead zone, but summed
    assert f.pending == 1
    assert f.accept(h, np.array([1.0]), 1e-4) is None
    hs, ys, hh = f.accept(h, np.array([1.0]), 1e-4)  # |Σh| = 3e-2 reached
    np.testing.assert_allclose(hs, [3e-2, 0.0])
    np.testing.assert_allclose(ys, [3.5])
    assert hh == pytest.approx(9e-4) and f.pending == 0


def test_noise_estimate_reads_white_noise_and_ignores_a_steady_model_error():
    rng = np.random.default_rng(3)
    m, sigma = 8, 0.4
    est = NoiseEstimate(m, None, online=True, window=64, floor_px=0.01)
    n = sigma * rng.normal(size=(200, m))
    bias = np.linspace(1.0, 5.0, m)  # a model error that persists: cancels (c = 1)
    for k in range(1, 200):
        est.record(bias + n[k] - n[k - 1], 1.0)
    assert math.sqrt(est.variance()) == pytest.approx(sigma, rel=0.25)
    assert NoiseEstimate(m, 0.3, online=True, window=8, floor_px=0.0).variance() == 0.09
    quiet = NoiseEstimate(m, None, online=True, window=8, floor_px=0.05)
    for k in range(20):
        quiet.record(np.full(m, 1e-4 * k), 1.0)
    assert quiet.variance() == 0.0  # below the floor


def test_excitation_meter_and_error_covariance_alone():
    rng = np.random.default_rng(4)
    n = 4
    meter, C = ExcitationMeter(n), ErrorCovariance(n)
    E_ref, C_ref = np.zeros((n, n)), np.zeros((n, n))
    for _ in range(37):
        h, K = rng.normal(size=n), rng.normal(size=n) * 0.1
        meter.add(h, 1.0 / np.linalg.norm(h))
        E_ref += np.outer(h, h) / (h @ h)
        C.update(h, K)
        A = np.eye(n) - np.outer(K, h)
        C_ref = A @ C_ref @ A.T + np.outer(K, K)
    np.testing.assert_allclose(meter.matrix, E_ref, rtol=1e-12)
    np.testing.assert_allclose(C.matrix, C_ref, rtol=1e-10, atol=1e-14)


def test_detectors_see_a_read_only_snapshot_and_can_be_extended():
    """A detector subclass reads only the snapshot; propose is its extension point."""
    seen: list[EstimateSnapshot] = []

    class Recording(GapDetector):
        def propose(self, snap, spectrum):
            seen.append(snap)
            return super().propose(snap, spectrum)

    est = JacobianEstimator(PAPER_PRIOR, rho=0.8, detector=Recording())
    rng = np.random.default_rng(0)
    for _ in range(200):
        h = rng.normal(size=4) * 1e-2
        est.update(h, PAPER_JACOBIAN @ h)
    assert seen and est.rank == 3
    snap = seen[-1]
    assert snap.step % est.detector.refresh == 0 and snap.shape == (8, 4)
    for a in (snap.J, snap.pivots, snap.U, snap.excitation, snap.error_covariance):
        with pytest.raises(ValueError):
            a[...] = 0.0
    with pytest.raises(AttributeError):
        snap.step = 0  # type: ignore[misc]
    assert snap.uncertainty(np.eye(4)[:, :1]) == 0.0  # noise-free
    now = est.snapshot()
    np.testing.assert_array_equal(now.J, est.estimate)
    np.testing.assert_array_equal(now.excitation, est.excitation)


def test_confirm_is_an_extension_point_that_can_refuse_a_latch():
    """A detector that certifies before latching: refusing keeps the task's full rank."""
    asked: list[int] = []

    class Refusing(GapDetector):
        def confirm(self, snap, proposal):
            if proposal is not None:
                asked.append(proposal.directions.shape[1])
            return None

    rng = np.random.default_rng(0)
    H = rng.normal(size=(200, 4)) * 1e-2
    ests = [JacobianEstimator(PAPER_PRIOR, rho=0.8, detector=d) for d in (Refusing(), "gap")]
    for h in H:
        for est in ests:
            est.update(h, PAPER_JACOBIAN @ h)
    refusing, plain = ests
    assert asked and set(asked) == {1}
    assert refusing.rank == 4 and not refusing.detections
    assert plain.rank == 3


def test_update_takes_lists_and_integer_arrays_like_float_vectors():
    rng = np.random.default_rng(6)
    H = rng.integers(-3, 4, size=(30, 3))
    X = H @ rng.normal(size=(2, 3)).T
    a = JacobianEstimator(np.ones((2, 3)), detector="gap")
    b = JacobianEstimator(np.ones((2, 3)), detector="gap")
    for h, x in zip(H, X, strict=True):
        assert a.update(h, list(x)) == b.update(h.astype(float), x)
    np.testing.assert_array_equal(a.J, b.J)
    np.testing.assert_array_equal(a.P, b.P)
