"""Rank, null space and principal angles: the one copy every module uses (ground floor).

Tolerances are always explicit in the call chain: a singular value counts as zero when
it is at or below ``max(rtol · σ_max, atol)``. Bases are orthonormal columns.
"""

from __future__ import annotations

import math

import numpy as np

from sparedof.errors import NonFiniteError

__all__ = ["largest_angle_deg", "null_space", "rank"]


def rank(singular_values: np.ndarray, rtol: float, atol: float) -> int:
    """Number of singular values (sorted descending) above ``max(rtol·σ_max, atol)``.

    Raises:
        NonFiniteError: σ_max is NaN or inf (the matrix was not finite).
    """
    values = np.asarray(singular_values, dtype=float).tolist()  # short: plain floats
    if not values:
        return 0
    if not values[0] < math.inf:
        raise NonFiniteError(f"singular values {values}: the matrix is not finite")
    tol = max(rtol * values[0], atol)
    r = 0
    for x in values:
        if x <= tol:
            break
        r += 1
    return r


def null_space(matrix: np.ndarray, rtol: float = 1e-8, atol: float = 0.0) -> np.ndarray:
    """(n, k) orthonormal basis of null(A) for an (m, n) ``matrix``, from one SVD.

    An all-zero (or empty) matrix has the whole space as null space (k = n).
    """
    a = np.asarray(matrix, dtype=float)
    n = a.shape[1]
    if a.size == 0:
        return np.eye(n)
    _, s, vt = np.linalg.svd(a, full_matrices=True)
    r = rank(s, rtol, atol) if s.size and s[0] > 0 else 0
    return vt[r:].T.copy()


def largest_angle_deg(a: np.ndarray, b: np.ndarray) -> float | None:
    """Largest principal angle between span(a) and span(b), degrees in [0, 90].

    Args:
        a: (n, k) basis, any (it is orthonormalised here).
        b: (n, l) basis.

    Returns:
        With k = l, the largest principal angle. With k ≠ l, the largest of the
        min(k, l) angles: how far the smaller span is from lying inside the larger
        (0: contained). None if either basis is empty.
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    if a.ndim != 2 or b.ndim != 2 or a.shape[1] == 0 or b.shape[1] == 0:
        return None
    if a.shape[1] > b.shape[1]:
        a, b = b, a
    qa, _ = np.linalg.qr(a)
    qb, _ = np.linalg.qr(b)
    cos_min = float(np.linalg.svd(qb.T @ qa, compute_uv=False).min())
    # the sine (the part of span(a) outside span(b)) is accurate for small angles,
    # where arccos of a cosine near 1 loses half the digits
    sin_max = float(np.linalg.norm(qa - qb @ (qb.T @ qa), 2))
    if sin_max < math.sqrt(0.5):
        return math.degrees(math.asin(sin_max))
    return math.degrees(math.acos(min(max(cos_min, -1.0), 1.0)))
