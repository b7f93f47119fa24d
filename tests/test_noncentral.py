"""Noncentral-χ² bounds on the norm of a Gaussian mean (estimation.noncentral),
against scipy.stats.ncx2 and by Monte Carlo coverage."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.stats import chi2, ncx2, norm

from sparedof.estimation.evidence import null_bound_constant
from sparedof.estimation.noncentral import ncx2_quantile, norm_lower_bound, norm_upper_bound


@pytest.mark.parametrize("dof", [2, 3, 4, 8, 12, 24, 48])
def test_quantile_matches_scipy(dof: int) -> None:
    tol = 0.05 if dof == 2 else 0.02
    for lam in (0.0, 0.3, 1.0, 3.0, 10.0, 40.0, 200.0):
        for z in (-3.0, -2.0, 2.0, 3.0):
            p = float(norm.cdf(z))
            exact = chi2.ppf(p, dof) if lam == 0.0 else ncx2.ppf(p, dof, lam)
            got = ncx2_quantile(z, dof, lam)
            # on the dangerous side (a lower quantile too high, an upper one too low)
            # never by more than the module's MARGIN
            err = (got - exact) / exact if z < 0 else (exact - got) / exact
            assert err < tol, (dof, lam, z, got, exact)


@pytest.mark.parametrize(("dof", "mu"), [(2, 0.0), (4, 1.0), (8, 3.0), (8, 10.0), (12, 2.0)])
def test_bounds_cover_at_the_stated_confidence(dof: int, mu: float) -> None:
    rng = np.random.default_rng(dof * 100 + int(mu))
    z, draws = 2.0, 3000
    mean = np.zeros(dof)
    mean[0] = mu
    y = np.linalg.norm(mean + rng.standard_normal((draws, dof)), axis=1)
    over = sum(norm_upper_bound(float(o), 1.0, dof, z) < mu for o in y)
    under = sum(norm_lower_bound(float(o), 1.0, dof, z) > mu for o in y)
    alpha = float(norm.cdf(-z))  # 0.0228; 3 binomial sd of slack
    slack = 3.0 * math.sqrt(alpha * (1 - alpha) / draws)
    assert over / draws < alpha + slack
    assert under / draws < alpha + slack


def test_upper_bound_of_pure_noise_and_of_no_data() -> None:
    # the exact bound for pure noise of typical size: solve ncx2.ppf(Φ(−3), 8, λ) = 8
    lam = 1.0
    while ncx2.ppf(norm.cdf(-3.0), 8, lam) < 8.0:
        lam *= 1.01
    exact = math.sqrt(lam)
    got = null_bound_constant(8, 1, 3.0)
    assert exact <= got < 1.1 * exact
    # well below the triangle inequality ‖y‖ + (√m + √k + z) se
    assert got < 0.6 * (math.sqrt(8) + (math.sqrt(8) + 1 + 3))
    # an estimate of 0 (no data) is no evidence of a small mean
    assert norm_upper_bound(0.0, 5.0, 8, 3.0) == pytest.approx(5.0 * got)
    assert norm_lower_bound(0.0, 5.0, 8, 3.0) == 0.0
    # no noise: the observation itself
    assert norm_upper_bound(2.5, 0.0, 8, 3.0) == 2.5


def test_bounds_grow_with_the_observation() -> None:
    obs = np.linspace(0.0, 40.0, 41)
    up = [norm_upper_bound(float(o), 1.0, 6, 3.0) for o in obs]
    lo = [norm_lower_bound(float(o), 1.0, 6, 3.0) for o in obs]
    assert np.all(np.diff(up) >= -1e-9) and np.all(np.diff(lo) >= -1e-9)
    assert all(a <= o <= b for a, o, b in zip(lo, obs, up, strict=True) if o > 4.0)
