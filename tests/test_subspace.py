"""sparedof.subspace against independent references (scipy.linalg)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

from sparedof.errors import NonFiniteError
from sparedof.subspace import largest_angle_deg, null_space, rank


def test_rank_counts_values_above_the_tolerance() -> None:
    s = np.array([10.0, 1.0, 1e-7, 0.0])
    assert rank(s, 1e-6, 0.0) == 2
    assert rank(s, 1e-9, 0.0) == 3
    assert rank(s, 0.0, 2.0) == 1
    assert rank(np.zeros(0), 1e-6, 0.0) == 0
    with pytest.raises(NonFiniteError):
        rank(np.array([np.nan, 1.0]), 1e-6, 0.0)


@pytest.mark.parametrize("seed", range(5))
def test_null_space_matches_scipy(seed: int) -> None:
    rng = np.random.default_rng(seed)
    m, n, r = 4, 7, 3
    A = rng.normal(size=(m, r)) @ rng.normal(size=(r, n))
    N = null_space(A, rtol=1e-10)
    ref = scipy.linalg.null_space(A, rcond=1e-10)
    assert N.shape == ref.shape == (n, n - r)
    np.testing.assert_allclose(N.T @ N, np.eye(n - r), atol=1e-12)
    assert largest_angle_deg(N, ref) < 1e-9
    assert null_space(np.zeros((2, 3))).shape == (3, 3)


@pytest.mark.parametrize("seed", range(5))
def test_largest_angle_matches_scipy(seed: int) -> None:
    rng = np.random.default_rng(seed)
    a, b = rng.normal(size=(6, 2)), rng.normal(size=(6, 2))
    ref = np.degrees(scipy.linalg.subspace_angles(a, b).max())
    assert largest_angle_deg(a, b) == pytest.approx(ref, abs=1e-8)
    assert largest_angle_deg(a, np.hstack([a, b])) == pytest.approx(0.0, abs=1e-6)
    assert largest_angle_deg(a, np.zeros((6, 0))) is None
