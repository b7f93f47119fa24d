"""The covariance updates: UD (both forms) against plain P and an exact weighted LS."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sparedof.errors import ConfigurationError, NonFiniteError, ShapeError, SparedofError
from sparedof.estimation import JacobianEstimator, ud_compose, ud_factor


def exact_wls(J0, P0, rho, hs, xs):
    """Ĵ(k) and P(k) in closed form.

    P⁻¹ = ρᵏ P0⁻¹ + Σ ρ^(k-i) h hᵀ and Ĵ P⁻¹ = ρᵏ J0 P0⁻¹ + Σ ρ^(k-i) x hᵀ.
    """
    k = len(hs)
    info = rho**k * np.linalg.inv(P0)
    cross = rho**k * J0 @ np.linalg.inv(P0)
    for i, (h, x) in enumerate(zip(hs, xs, strict=True), start=1):
        w = rho ** (k - i)
        info += w * np.outer(h, h)
        cross += w * np.outer(x, h)
    P = np.linalg.inv(info)
    return cross @ P, P


def rel(a, b):
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


@settings(max_examples=40, deadline=None)
@given(
    n=st.integers(1, 16),
    m=st.integers(1, 9),
    seed=st.integers(0, 2**31 - 1),
    rho=st.floats(0.6, 1.0),
    steps=st.integers(1, 40),
)
def test_ud_equals_plain_and_exact_least_squares(n, m, seed, rho, steps):
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(n, n))
    P0 = A @ A.T + n * np.eye(n)
    J0 = rng.normal(size=(m, n)) * 100
    J = rng.normal(size=(m, n)) * 1000
    hs = rng.normal(size=(steps, n)) * 1e-2  # rich excitation: P stays well conditioned
    xs = hs @ J.T + rng.normal(size=(steps, m))
    kw = dict(rho=rho, P0=P0, dead_zone=0.0, d_max=np.inf)
    plain = JacobianEstimator(J0, covariance="plain", **kw)
    ud_list = JacobianEstimator(J0, covariance="ud", python_max_n=100, **kw)
    ud_np = JacobianEstimator(J0, covariance="ud", python_max_n=0, **kw)
    for h, x in zip(hs, xs, strict=True):
        Pp = plain.P
        gain = Pp @ h / (rho + h @ Pp @ h)
        for est in (plain, ud_list, ud_np):
            before = est.J.copy()
            assert est.update(h, x)
            assert rel(est.gain, gain) < 1e-9
            # and eq. (4) used it: ΔJ = (Δx − Ĵ Δθ) Kᵀ
            np.testing.assert_allclose(
                est.J, before + np.outer(x - before @ h, est.gain), rtol=1e-12, atol=1e-9
            )
    J_ref, P_ref = exact_wls(J0, P0, rho, hs, xs)
    for est in (plain, ud_list, ud_np):
        assert rel(est.P, plain.P) < 1e-9
        assert rel(est.P, P_ref) < 1e-7
        assert rel(est.J, J_ref) < 1e-7
    for est in (ud_list, ud_np):
        assert np.all(est.d > 0)
        assert np.allclose(np.tril(est.U, -1), 0.0) and np.allclose(np.diag(est.U), 1.0)
    # both UD forms do the same operations in the same order
    np.testing.assert_allclose(ud_list.U, ud_np.U, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(ud_list.d, ud_np.d, rtol=1e-12)


def test_ud_factor_roundtrip_and_rejects_indefinite():
    rng = np.random.default_rng(3)
    A = rng.normal(size=(6, 6))
    P = A @ A.T + np.eye(6)
    U, d = ud_factor(P)
    np.testing.assert_allclose(ud_compose(U, d), P, rtol=1e-12, atol=1e-12)
    with pytest.raises(ConfigurationError, match="positive definite"):
        ud_factor(np.diag([1.0, -1.0]))
    with pytest.raises(ConfigurationError, match="symmetric"):
        ud_factor(np.array([[1.0, 0.5], [0.0, 1.0]]))


def test_literal_update_loses_definiteness_where_ud_does_not():
    """Excitation confined to a plane at ρ = 0.8 with no clamp: the reason for UD."""
    rng = np.random.default_rng(1)
    n = 4
    kw = dict(dead_zone=0.0, d_max=np.inf)
    plain = JacobianEstimator(np.ones((2, n)), covariance="literal", **kw)
    ud = JacobianEstimator(np.ones((2, n)), covariance="ud", **kw)
    B = rng.normal(size=(n, 2))
    plain_lost = False
    for _ in range(400):
        h = B @ rng.normal(size=2) * 1e-3
        plain.update(h, np.zeros(2))
        ud.update(h, np.zeros(2))
        P = plain.P
        if np.linalg.eigvalsh(0.5 * (P + P.T)).min() < 0 or np.any(np.diag(P) <= 0):
            plain_lost = True
        assert np.all(ud.d > 0) and np.all(np.isfinite(ud.d))
    assert plain_lost, "plain P stayed positive definite: the degenerate case did not bite"
    # UD's P is positive definite by construction: U finite unit triangular, d > 0
    assert np.all(np.isfinite(ud.U)) and np.all(np.diag(ud.U) == 1.0)
    assert np.all(np.tril(ud.U, -1) == 0.0)


@pytest.mark.parametrize("python_max_n", [0, 100])
def test_wind_up_grows_like_rho_to_the_minus_k(python_max_n):
    """Excitation confined to span(e2..en): d_1 = ρ⁻ᵏ exactly, until the clamp."""
    rng = np.random.default_rng(0)
    rho, n = 0.8, 4
    est = JacobianEstimator(np.ones((3, n)), rho=rho, d_max=1e12, python_max_n=python_max_n)
    for k in range(1, 200):
        h = np.r_[0.0, rng.normal(size=n - 1) * 1e-2]
        est.update(h, rng.normal(size=3))
        expected = min(rho**-k, 1e12)
        assert est.d[0] == pytest.approx(expected, rel=1e-9)
        assert est.information_pivots[0] == pytest.approx(1 / expected, rel=1e-9)
    assert est.d[0] == 1e12  # clamped: forgetting stopped in that direction
    # a generic (rotated) subspace: the covariance along the unexcited direction q,
    # qᵀ P q = ρ⁻ᵏ, and the largest pivot ends up growing by 1/ρ per step too
    Q, _ = np.linalg.qr(rng.normal(size=(n, n)))
    q = Q[:, 0]
    est = JacobianEstimator(np.ones((3, n)), rho=rho, d_max=np.inf, python_max_n=python_max_n)
    dmax = []
    for k in range(1, 120):
        est.update(Q[:, 1:] @ rng.normal(size=n - 1) * 1e-2, rng.normal(size=3))
        assert q @ est.P @ q == pytest.approx(rho**-k, rel=1e-6)
        dmax.append(est.d.max())
    assert dmax[-1] / dmax[-2] == pytest.approx(1 / rho, rel=1e-3)


@pytest.mark.filterwarnings("ignore:overflow encountered")
@pytest.mark.parametrize(
    "covariance,python_max_n", [("ud", 100), ("ud", 0), ("plain", 0), ("literal", 0)]
)
def test_bad_input_raises_and_leaves_state_unchanged(covariance, python_max_n):
    rng = np.random.default_rng(2)
    est = JacobianEstimator(
        rng.normal(size=(3, 4)), covariance=covariance, python_max_n=python_max_n, detector="gap"
    )
    for _ in range(10):
        est.update(rng.normal(size=4) * 1e-2, rng.normal(size=3))
    snap = est.copy()
    good_h, good_x = rng.normal(size=4) * 1e-2, rng.normal(size=3)
    bad = [
        (np.ones(3), good_x, ShapeError, r"dtheta: expected shape \(4,\), got \(3,\)"),
        (np.ones((4, 1)), good_x, ShapeError, "dtheta"),
        (good_h, np.ones(4), ShapeError, r"dx: expected shape \(3,\), got \(4,\)"),
        (np.r_[np.nan, 0, 0, 0], good_x, NonFiniteError, "dtheta"),
        (good_h, np.r_[0, np.inf, 0], NonFiniteError, "dx"),
        (good_h * 1e200, good_x, NonFiniteError, "too large"),
        ("abc", good_x, ShapeError, "dtheta"),
        (good_h, [[1, 2, 3]], ShapeError, "dx"),
    ]
    for h, x, err, msg in bad:
        with pytest.raises(err, match=msg):
            est.update(h, x)
        assert est.steps == snap.steps
        np.testing.assert_array_equal(est.J, snap.J)
        np.testing.assert_array_equal(est.P, snap.P)
        np.testing.assert_array_equal(est.excitation, snap.excitation)
    # and the estimator still works, identically to its untouched copy
    est.update(good_h, good_x)
    snap.update(good_h, good_x)
    np.testing.assert_array_equal(est.J, snap.J)


def test_dead_zone_skips_and_changes_nothing():
    est = JacobianEstimator(np.ones((2, 3)), dead_zone=1e-4)
    J, P = est.J.copy(), est.P.copy()
    assert est.update(np.zeros(3), np.ones(2)) is False
    assert est.update(np.full(3, 5e-5), np.ones(2)) is False  # |Δθ| = 8.7e-5 rad
    assert est.steps == 0
    np.testing.assert_array_equal(est.J, J)
    np.testing.assert_array_equal(est.P, P)
    assert est.update(np.full(3, 1e-3), np.ones(2)) is True
    assert est.steps == 1


def test_constructor_validation_names_the_bad_value():
    J0 = np.ones((2, 3))
    with pytest.raises(ShapeError, match="J0"):
        JacobianEstimator(np.ones(3))
    with pytest.raises(NonFiniteError, match="J0"):
        JacobianEstimator(np.array([[np.nan, 1.0]]))
    with pytest.raises(ConfigurationError, match="rho"):
        JacobianEstimator(J0, rho=1.5)
    with pytest.raises(ConfigurationError, match=r"'ud', 'plain'"):
        JacobianEstimator(J0, covariance="chol")
    with pytest.raises(ShapeError, match=r"P0: expected shape \(3, 3\)"):
        JacobianEstimator(J0, P0=np.eye(2))
    with pytest.raises(ConfigurationError, match="positive definite"):
        JacobianEstimator(J0, P0=-np.eye(3))
    with pytest.raises(ConfigurationError, match=r"'gap', 'pivot'"):
        JacobianEstimator(J0, detector="svd")
    with pytest.raises(ConfigurationError, match="gap"):
        JacobianEstimator(J0, detector="gap", gap=2.0)
    with pytest.raises(ConfigurationError, match="bad option"):
        JacobianEstimator(J0, detector="gap", bogus=1)
    with pytest.raises(ConfigurationError, match="need a detector"):
        JacobianEstimator(J0, gap=0.1)
    with pytest.raises(ConfigurationError, match="covariance='ud'"):
        _ = JacobianEstimator(J0, covariance="plain").d
    assert issubclass(ConfigurationError, SparedofError)


def test_arrays_are_read_only_and_copy_is_independent():
    rng = np.random.default_rng(5)
    est = JacobianEstimator(rng.normal(size=(2, 4)), detector="gap")
    for arr in (est.J, est.P, est.U, est.d, est.information_pivots, est.singular_values):
        with pytest.raises(ValueError):
            arr[0] = 1.0
    twin = est.copy()
    J_before = est.J.copy()
    twin.update(rng.normal(size=4) * 1e-2, rng.normal(size=2))
    np.testing.assert_array_equal(est.J, J_before)
    assert twin.steps == 1 and est.steps == 0
    assert est.detector is not twin.detector
    s = est.singular_values
    np.testing.assert_allclose(s, np.linalg.svd(est.J, compute_uv=False))
    assert est.singular_values is s  # cached until the next update


def test_wide_prior_m_less_than_n():
    """m < n priors (the Panda cascade's 4×7): updates work in both forms."""
    rng = np.random.default_rng(6)
    J = rng.normal(size=(4, 7)) * 500
    for cov in ("ud", "plain"):
        est = JacobianEstimator(100 * np.eye(4, 7), covariance=cov)
        for _ in range(200):  # the prior's weight decays as ρᵏ
            h = rng.normal(size=7) * 1e-2
            est.update(h, J @ h)
        assert rel(est.J, J) < 1e-6
        assert est.J.shape == (4, 7) and est.P.shape == (7, 7)
