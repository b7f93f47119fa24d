"""The estimator's fast paths against their references: the unrolled UD kernel against
the loop, the list forms against the numpy forms (noise estimate and C included),
copies and pickles that keep computing the same thing, and the lazily built J and E."""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest

from sparedof.errors import ConfigurationError
from sparedof.estimation import JacobianEstimator, ud_factor
from sparedof.estimation.ud import bierman_update as bierman_update_lists
from sparedof.estimation.ud_kernel import (
    UNROLL_MAX_N,
    cols_from_flat,
    flat_from_cols,
    unrolled_bierman,
)


@pytest.mark.parametrize("n", range(1, UNROLL_MAX_N + 1))
def test_unrolled_kernel_is_the_loop_bit_for_bit(n):
    rng = np.random.default_rng(n)
    A = rng.normal(size=(n, n))
    U, d = ud_factor(A @ A.T + np.eye(n))
    cols = [[float(U[i, j]) for i in range(j)] for j in range(n)]
    flat = flat_from_cols(cols)
    assert cols_from_flat(flat, n) == cols
    d_loop, d_unrolled = d.tolist(), d.tolist()
    kernel = unrolled_bierman(n)
    for k in range(30):
        h = (rng.normal(size=n) * 10.0 ** rng.uniform(-6, 0)).tolist()
        d_max = 1e3 if k % 3 else math.inf  # the clamp both active and not
        K_loop = bierman_update_lists(cols, d_loop, h, 0.8, d_max)
        K_unrolled = kernel(flat, d_unrolled, h, 0.8, d_max)
        assert list(K_unrolled) == K_loop
        assert d_unrolled == d_loop
        assert flat == flat_from_cols(cols)


def test_unrolled_kernel_rejects_sizes_it_does_not_generate():
    for n in (0, UNROLL_MAX_N + 1, 2.0):
        with pytest.raises(ConfigurationError, match="n must be"):
            unrolled_bierman(n)


def _noisy_run(est, J, H, noise):
    for k, h in enumerate(H):
        est.update(h, J @ h + noise[k + 1] - noise[k])


@pytest.mark.parametrize("n", [4, 7, 14])
def test_list_and_numpy_forms_agree_with_a_detector_under_noise(n):
    """J, the pivots, C and the online noise estimate (which reads the previous gain)."""
    rng = np.random.default_rng(10 + n)
    m = 8
    J = rng.normal(size=(m, n)) * 500.0
    H = 1e-2 * rng.normal(size=(300, n))
    noise = 0.3 * rng.normal(size=(301, m))
    forms = [
        JacobianEstimator(J, rho=0.8, detector="gap", python_max_n=p) for p in (100, 0)
    ]  # n <= UNROLL_MAX_N: the unrolled kernel; n = 14: the loop; against the numpy form
    for est in forms:
        _noisy_run(est, J, H, noise)
    a, b = forms
    assert a.noise > 0.1
    assert a.noise == pytest.approx(b.noise, rel=1e-9)
    np.testing.assert_allclose(a.J, b.J, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(a.d, b.d, rtol=1e-9)
    np.testing.assert_allclose(a.error_covariance, b.error_covariance, rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(a.gain, b.gain, rtol=1e-9, atol=1e-15)


@pytest.mark.parametrize("python_max_n", [100, 0])
@pytest.mark.parametrize("how", ["copy", "pickle"])
def test_copies_go_on_computing_the_same(python_max_n, how):
    rng = np.random.default_rng(3)
    n, m = 5, 8
    J = rng.normal(size=(m, n)) * 500.0
    H = 1e-2 * rng.normal(size=(120, n))
    noise = 0.2 * rng.normal(size=(121, m))
    est = JacobianEstimator(J, rho=0.8, detector="gap", python_max_n=python_max_n)
    _noisy_run(est, J, H[:60], noise[:61])
    twin = est.copy() if how == "copy" else pickle.loads(pickle.dumps(est))
    for e in (est, twin):
        _noisy_run(e, J, H[60:], noise[60:])
    assert np.array_equal(est.J, twin.J)
    assert np.array_equal(est.d, twin.d)
    assert np.array_equal(est.error_covariance, twin.error_covariance)
    assert np.array_equal(est.excitation, twin.excitation)
    assert est.noise == twin.noise


def test_excitation_is_the_sum_of_normalised_outer_products():
    """E is accumulated lazily (buffered rows); read at any step it is Σ h hᵀ / |h|²."""
    rng = np.random.default_rng(4)
    n = 6
    est = JacobianEstimator(np.ones((3, n)), detector="gap", refresh=1000)
    ref = np.zeros((n, n))
    for k in range(53):
        h = rng.normal(size=n) * 1e-2
        assert est.update(h, rng.normal(size=3))
        ref += np.outer(h, h) / float(h @ h)
        if k in (0, 7, 15, 16, 40, 52):
            np.testing.assert_allclose(est.excitation, ref, rtol=1e-12, atol=1e-13)


def test_J_reads_are_snapshots_and_read_only():
    rng = np.random.default_rng(5)
    est = JacobianEstimator(rng.normal(size=(4, 3)), detector="gap")
    first = est.J
    assert est.J is first  # no change, no rebuild
    kept = first.copy()
    est.update(rng.normal(size=3) * 1e-2, rng.normal(size=4))
    assert est.J is not first
    assert np.array_equal(first, kept)  # an earlier read stays as it was
    for a in (est.J, est.redundant_directions):
        with pytest.raises(ValueError):
            a[...] = 0.0
