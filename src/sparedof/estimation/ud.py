"""Covariance updates of the recursive least-squares Jacobian estimator.

Eq. (5) of Hosoda & Asada, corrected (ERRATA.md)::

    K = P h / (rho + hᵀ P h)
    P ← (P − K hᵀ P) / rho          (h = Δθ, rad)

is kept either as the plain matrix P (the reference, :func:`plain_update`) or as
Bierman's factorisation P = U diag(d) Uᵀ, U unit upper triangular (the default).
Bierman's measurement update, with the appendix's typos fixed::

    f = Uᵀ h,  v = d ∘ f,  α₀ = rho
    for j = 1..n:
        α_j = α_{j-1} + f_j v_j
        d_j ← d_j α_{j-1} / α_j
        p_j = −f_j / α_{j-1}
        for i < j:  U_ij ← U_ij + b_i p_j;  b_i ← b_i + U_ij(old) v_j
        b_j = v_j
    K = b / α_n;  then forgetting d ← d / rho             (eq. 10)

Units: P is rad⁻² (the inverse of the information Σ ρ^(k-i) Δθ Δθᵀ, rad²).

Wind-up bound: after forgetting, each pivot is clamped to ``d_max``. A direction
that is not excited then stops forgetting once its pivot saturates, so an idle
or subspace-confined run never overflows (``d_max=inf`` reproduces the textbook
update). The plain form has no directional handle; it skips the division by rho
in a step that would push a diagonal element of P past ``d_max``.

Three implementations of the same UD update, performing the same floating-point
operations in the same order (the tests check they agree bit for bit):

- :func:`unrolled_bierman`: for small n (≤ UNROLL_MAX_N), a kernel generated for
  that n, straight-line code on local floats (no loops, no indexing): ~2.5 µs at
  n = 7, against ~4.3 µs for the loop (numpy's per-call overhead, ~0.4 µs a call,
  makes any array form slower there);
- :func:`bierman_update_lists`: the same as a plain-Python loop over lists (the
  readable reference of the kernel, and any n);
- :func:`bierman_update_array`: a loop-free numpy form (exclusive cumulative
  sums; fastest for large n).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from functools import cache

import numpy as np

from sparedof.errors import ConfigurationError


def ud_factor(P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Factor a symmetric positive-definite P as U diag(d) Uᵀ.

    Args:
        P: (n, n) symmetric positive-definite matrix, rad⁻².

    Returns:
        (U, d): U (n, n) unit upper triangular, d (n,) positive pivots.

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
    """Return P = U diag(d) Uᵀ, rad⁻²."""
    return (U * d) @ U.T


def bierman_update_lists(
    Ucols: list[list[float]], d: list[float], h: list[float], rho: float, d_max: float
) -> list[float]:
    """Bierman UD update and forgetting, in place, on Python lists (small n).

    One sweep over the columns: f_j = h_j + Σ_{i<j} U_ij h_i is formed from column j
    just before the sweep rewrites it (so from the old U, as f = Uᵀ h). The
    floating-point operations and their order are those of the module doc's
    algorithm. The reference of :func:`unrolled_bierman`, and the list form for
    n > UNROLL_MAX_N.

    Args:
        Ucols: strictly-upper columns of U: ``Ucols[j][i] = U[i, j]`` for i < j.
        d: the n pivots (modified in place).
        h: Δθ, rad (n,).
        rho: forgetting factor in (0, 1].
        d_max: clamp of each pivot after forgetting, rad⁻².

    Returns:
        The gain K (n,) as a list, rad⁻¹.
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


#: Largest n for which :func:`unrolled_bierman` generates a kernel.
UNROLL_MAX_N = 12

UnrolledKernel = Callable[[list[float], list[float], list[float], float, float], tuple[float, ...]]


@cache
def unrolled_bierman(n: int) -> UnrolledKernel:
    """The Bierman update of :func:`bierman_update_lists`, unrolled for one n.

    The generated ``kernel(U, d, h, rho, d_max) -> K`` takes U as one flat list of
    its strictly-upper entries, column by column (U_01, U_02, U_12, U_03, ...: see
    :func:`flat_from_cols`), and updates U and d in place. Each line of the
    generated source is one step of the loop version, in its order (print
    ``unrolled_bierman(n).source`` to read it).

    Args:
        n: number of joints, 1 ≤ n ≤ UNROLL_MAX_N.

    Returns:
        The kernel; its gain K (n,) as a tuple, rad⁻¹.

    Raises:
        ConfigurationError: n outside [1, UNROLL_MAX_N].
    """
    if not (isinstance(n, int) and 1 <= n <= UNROLL_MAX_N):
        raise ConfigurationError(f"n must be an integer in [1, {UNROLL_MAX_N}], got {n!r}")

    def names(prefix: str, k: int) -> str:
        return ", ".join(f"{prefix}{i}" for i in range(k)) + ","

    us = [f"u{i}_{j}" for j in range(n) for i in range(j)]
    lines = [f"def kernel(U, d, h, rho, d_max):  # Bierman UD update, n = {n}"]
    if us:
        lines.append(f"    {', '.join(us)}, = U")
    lines += [f"    {names('h', n)} = h", f"    {names('d', n)} = d", "    alpha = rho"]
    for j in range(n):
        f = " + ".join([f"h{j}"] + [f"u{i}_{j} * h{i}" for i in range(j)])  # (Uᵀ h)_j, old U
        lines += [
            f"    f = {f}",
            f"    v = d{j} * f",
            "    a = alpha + f * v",
            f"    t = d{j} * alpha / a / rho",
            f"    d{j} = t if t < d_max else d_max",
        ]
        if j:
            lines.append("    p = -f / alpha")
            lines += [
                f"    u{i}_{j}, b{i} = u{i}_{j} + b{i} * p, b{i} + u{i}_{j} * v" for i in range(j)
            ]
        lines += [f"    b{j} = v", "    alpha = a"]
    if us:
        lines.append(f"    U[:] = ({', '.join(us)},)")
    lines += [
        f"    d[:] = ({names('d', n)})",
        "    inv = 1.0 / alpha",
        f"    return ({', '.join(f'b{i} * inv' for i in range(n))},)",
    ]
    source = "\n".join(lines)
    namespace: dict[str, object] = {}
    exec(compile(source, f"<unrolled_bierman({n})>", "exec"), namespace)
    kernel = namespace["kernel"]
    kernel.source = source  # type: ignore[attr-defined]
    return kernel  # type: ignore[return-value]


def flat_from_cols(Ucols: list[list[float]]) -> list[float]:
    """The strictly-upper columns of U (``Ucols[j][i] = U[i, j]``) as one flat list."""
    return [u for col in Ucols for u in col]


def cols_from_flat(U: list[float], n: int) -> list[list[float]]:
    """The inverse of :func:`flat_from_cols`: column j is ``U[j(j−1)/2 : j(j+1)/2]``."""
    return [U[j * (j - 1) // 2 : j * (j + 1) // 2] for j in range(n)]


class BiermanWork:
    """Preallocated buffers for :func:`bierman_update_array` (no per-step allocation)."""

    def __init__(self, n: int) -> None:
        self.f = np.empty(n)
        self.v = np.empty(n)
        self.alpha = np.empty(n)
        self.alpha_prev = np.empty(n)
        self.p = np.empty(n)
        self.K = np.empty(n)
        self.C = np.empty((n, n))
        self.B = np.empty((n, n))


def bierman_update_array(
    U: np.ndarray, d: np.ndarray, h: np.ndarray, rho: float, d_max: float, w: BiermanWork
) -> np.ndarray:
    """Bierman UD update and forgetting, in place, loop-free numpy form (large n).

    The inner accumulator b_i before column j is an exclusive cumulative sum,
    Σ_{l<j} U_il(old) v_l, which is strictly upper triangular because U is unit
    upper triangular; so the whole column sweep is a few whole-matrix operations.

    Args:
        U: (n, n) unit upper triangular, modified in place.
        d: (n,) pivots, modified in place.
        h: Δθ, rad (n,).
        rho: forgetting factor in (0, 1].
        d_max: clamp of each pivot after forgetting, rad⁻².
        w: work buffers of size n.

    Returns:
        The gain K (n,), rad⁻¹ (a view of ``w.K``, valid until the next call).
    """
    h.dot(U, out=w.f)  # f = Uᵀ h
    np.multiply(d, w.f, out=w.v)
    np.multiply(w.f, w.v, out=w.alpha)
    np.cumsum(w.alpha, out=w.alpha)
    w.alpha += rho
    w.alpha_prev[0] = rho
    w.alpha_prev[1:] = w.alpha[:-1]
    U.dot(w.v, out=w.K)  # b after the sweep = U v = P h
    w.K /= w.alpha[-1]
    d *= w.alpha_prev
    d /= w.alpha
    d /= rho
    np.minimum(d, d_max, out=d)
    np.divide(w.f, w.alpha_prev, out=w.p)
    np.negative(w.p, out=w.p)
    np.multiply(U, w.v, out=w.C)
    np.cumsum(w.C, axis=1, out=w.B)
    w.B -= w.C
    w.B *= w.p
    U += w.B
    return w.K


class PlainWork:
    """Preallocated buffers for :func:`plain_update`."""

    def __init__(self, n: int) -> None:
        self.Ph = np.empty(n)
        self.K = np.empty(n)
        self.outer = np.empty((n, n))


def plain_update(
    P: np.ndarray, h: np.ndarray, rho: float, d_max: float, w: PlainWork
) -> np.ndarray:
    """Eq. (5), corrected, in place on the plain covariance P (the reference).

    Deliberately literal (no symmetrisation), so its loss of symmetry and
    definiteness on degenerate sequences can be shown next to the UD form.

    Returns:
        The gain K (n,), rad⁻¹ (a view of ``w.K``).
    """
    P.dot(h, out=w.Ph)
    s = rho + float(h.dot(w.Ph))
    np.divide(w.Ph, s, out=w.K)
    np.multiply.outer(w.Ph, w.K, out=w.outer)
    P -= w.outer
    if math.isinf(d_max) or float(P.diagonal().max()) / rho <= d_max:
        P /= rho
    return w.K
