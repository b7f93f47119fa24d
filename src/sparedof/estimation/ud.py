"""Bierman's UD covariance update, the reference: it reads like the paper's appendix.

Eq. (5) of Hosoda & Asada, with the corrections of docs/notes/paper-corrections.md::

    K = P h / (rho + hᵀ P h)
    P ← (P − K hᵀ P) / rho          (h = Δθ, rad)

kept as P = U diag(d) Uᵀ, U unit upper triangular, d > 0. The measurement update,
with the appendix's typos fixed::

    f = Uᵀ h,  v = d ∘ f,  α₀ = rho
    for j = 1..n:
        α_j = α_{j-1} + f_j v_j
        d_j ← d_j α_{j-1} / α_j
        p_j = −f_j / α_{j-1}
        for i < j:  U_ij ← U_ij + b_i p_j;  b_i ← b_i + U_ij(old) v_j
        b_j = v_j
    K = b / α_n;  then forgetting d ← d / rho             (eq. 10)

Units: P is rad⁻² (the inverse of the information Σ ρ^(k-i) Δθ Δθᵀ, rad²).

Wind-up bound: after forgetting, each pivot is clamped to ``d_max`` (rad⁻²), so a
direction that is not excited stops forgetting once its pivot saturates
(``d_max=inf`` is the textbook update).

:func:`bierman_update` is the reference of the fast forms in
:mod:`sparedof.estimation.ud_kernel`; the tests check they agree bit for bit (the
unrolled kernel) or to 1e-12 (the numpy form).
"""

from __future__ import annotations

import numpy as np

from sparedof.errors import ConfigurationError

__all__ = ["bierman_update", "ud_compose", "ud_factor"]


def ud_factor(P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Factor a symmetric positive-definite P as U diag(d) Uᵀ.

    Args:
        P: (n, n) symmetric positive-definite matrix, rad⁻².

    Returns:
        (U, d): U (n, n) unit upper triangular, d (n,) positive pivots, rad⁻².

    Raises:
        ConfigurationError: if P is not symmetric positive definite.
    """
    P = np.array(P, dtype=float)
    n = P.shape[0]
    if not np.allclose(P, P.T, rtol=1e-10, atol=1e-300):
        raise ConfigurationError(f"P0 must be symmetric; max |P − Pᵀ| = {np.abs(P - P.T).max()}")
    U = np.eye(n)
    d = np.zeros(n)
    for j in range(n - 1, -1, -1):
        tail = U[j, j + 1 :] * d[j + 1 :]
        d[j] = P[j, j] - tail @ U[j, j + 1 :]
        if not d[j] > 0.0:
            raise ConfigurationError(
                f"P0 must be positive definite; UD pivot {j} is {d[j]} (expected > 0)"
            )
        U[:j, j] = (P[:j, j] - U[:j, j + 1 :] @ tail) / d[j]
    return U, d


def ud_compose(U: np.ndarray, d: np.ndarray) -> np.ndarray:
    """P = U diag(d) Uᵀ, rad⁻² (U (n, n), d (n,))."""
    return (U * d) @ U.T


def bierman_update(
    Ucols: list[list[float]], d: list[float], h: list[float], rho: float, d_max: float
) -> list[float]:
    """Bierman's UD measurement update and forgetting, in place (the reference).

    One sweep over the columns: f_j = h_j + Σ_{i<j} U_ij h_i is formed from column j
    just before the sweep rewrites it (so from the old U, as f = Uᵀ h). The
    floating-point operations and their order are those of the module doc.

    Args:
        Ucols: strictly-upper columns of U, ``Ucols[j][i] = U[i, j]`` for i < j
            (modified in place).
        d: the n pivots, rad⁻² (modified in place).
        h: Δθ, rad (n,).
        rho: forgetting factor in (0, 1].
        d_max: clamp of each pivot after forgetting, rad⁻².

    Returns:
        The gain K = P(k−1) h / (rho + hᵀ P(k−1) h), (n,), rad⁻¹.
    """
    b = [0.0] * len(d)
    alpha = rho
    for j in range(len(d)):
        col = Ucols[j]
        fj = h[j]
        for i, u in enumerate(col):  # f_j = (Uᵀ h)_j from the old column j
            fj += u * h[i]
        dj = d[j]
        vj = dj * fj
        a_new = alpha + fj * vj
        dj = dj * alpha / a_new / rho
        d[j] = dj if dj < d_max else d_max
        if j:
            pj = -fj / alpha
            for i, u in enumerate(col):
                bi = b[i]
                col[i] = u + bi * pj
                b[i] = bi + u * vj
        b[j] = vj
        alpha = a_new
    inv = 1.0 / alpha
    return [bi * inv for bi in b]
