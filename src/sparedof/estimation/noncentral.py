"""Confidence bounds on the norm of a Gaussian mean (numpy only).

An estimate y = μ + e of an unknown vector μ (ν entries, e with independent entries
of standard deviation at most se) tells ‖μ‖ better than the triangle inequality
‖μ‖ ≤ ‖y‖ + r does: ‖y‖²/se² is noncentral χ² with ν degrees of freedom and
noncentrality λ = ‖μ‖²/se², and depends on μ only through ‖μ‖. Inverting that test
gives the bounds used to certify a redundancy (``evidence.certify``): for a null
μ (y pure noise, ‖y‖ ≈ √ν se) the upper bound is about 6.3 se at ν = 8, z = 3,
where ‖y‖ + (√ν + 1 + z) se is about 9.7 se: the same statement from about twice
less excitation.

Quantiles use Sankaran's approximation (1963): (X / (ν + λ))^h is nearly normal,
h = 1 − ⅔ (ν + λ)(ν + 3λ)/(ν + 2λ)². It is within 2 % of the exact quantile for
ν ≥ 3 and within 5 % for ν = 2 (tests/test_noncentral.py checks it against
scipy.stats.ncx2); lower-tail quantiles are taken 5 % lower and upper-tail ones 5 %
higher, so every bound here is on the safe side of the exact one for ν ≥ 2.
"""

from __future__ import annotations

import functools
import math

#: Relative safety margin on every quantile (the approximation's error for ν ≥ 2).
MARGIN = 0.05


def ncx2_quantile(z: float, dof: float, lam: float) -> float:
    """The quantile of χ²_dof(λ) at the standard normal score z (z < 0: lower tail),
    Sankaran's approximation without margin."""
    nu = dof + lam
    two = dof + 2.0 * lam
    h = 1.0 - (2.0 / 3.0) * nu * (dof + 3.0 * lam) / (two * two)
    p = two / (nu * nu)
    m = (h - 1.0) * (1.0 - 3.0 * h)
    mean = 1.0 + h * p * (h - 1.0 - (1.0 - 0.5 * h) * m * p)
    sd = h * math.sqrt(2.0 * p * (1.0 + 0.5 * m * p))
    return nu * max(mean + z * sd, 0.0) ** (1.0 / h)


def _safe_quantile(z: float, dof: float, lam: float) -> float:
    """ncx2_quantile moved by MARGIN away from the centre (lower tail lower)."""
    return ncx2_quantile(z, dof, lam) * (1.0 - MARGIN if z < 0.0 else 1.0 + MARGIN)


def _invert(t: float, dof: float, z: float, hi: float) -> tuple[float, float]:
    """(lo, hi) bracketing the λ at which the z-quantile of χ²_dof(λ) (with MARGIN)
    crosses t, to 1e-6 relative: the quantile grows with λ, so bisect."""
    lo = 0.0
    while _safe_quantile(z, dof, hi) < t:
        lo, hi = hi, 2.0 * hi
    while hi - lo > 1e-6 * hi:
        mid = 0.5 * (lo + hi)
        if _safe_quantile(z, dof, mid) < t:
            lo = mid
        else:
            hi = mid
    return lo, hi


@functools.lru_cache(maxsize=256)
def _noise_upper(dof: int, z: float) -> float:
    """The upper bound, per unit se, of an observation of the typical size of noise."""
    return math.sqrt(_invert(float(dof), dof, -z, 4.0 * (dof + z * z))[1])


def norm_upper_bound(observed: float, se: float, dof: int, z: float) -> float:
    """The upper confidence bound of ‖μ‖ from ‖y‖ = ``observed`` (module doc).

    The largest ‖μ‖ for which max(``observed``, √ν se) is not in the lower z-tail of
    its distribution: with probability about Φ(−z) or less, ‖μ‖ exceeds it.
    ``se`` ≤ 0 gives ``observed`` (no noise).
    """
    if se <= 0.0:
        return observed
    # never below the bound of pure noise of its typical size (ν se²): an observation
    # smaller than noise is no evidence of a smaller mean (an estimate set to 0 for
    # want of data, a noise scale taken too large), and the exact inversion would
    # then give an empty set, i.e. a bound of 0
    t = (observed / se) ** 2
    if t <= dof:
        return se * _noise_upper(dof, z)
    hi = (observed / se + z + 1.0) ** 2
    return se * math.sqrt(_invert(t, dof, -z, hi)[1])


def norm_lower_bound(observed: float, se: float, dof: int, z: float) -> float:
    """The lower confidence bound of ‖μ‖: the smallest ‖μ‖ for which ``observed`` is
    not in the upper z-tail of its distribution (0 when pure noise explains it)."""
    if se <= 0.0:
        return observed
    t = (observed / se) ** 2
    if _safe_quantile(z, dof, 0.0) >= t:
        return 0.0
    return se * math.sqrt(_invert(t, dof, z, t)[0])


__all__ = ["ncx2_quantile", "norm_lower_bound", "norm_upper_bound"]
