"""Fast forms of the UD update of :mod:`sparedof.estimation.ud` (the reference).

- :func:`unrolled_bierman`: for n ≤ UNROLL_MAX_N, a kernel generated for that n,
  straight-line code on local floats (no loops, no indexing). It performs the
  reference's floating-point operations in the same order: the results are equal
  bit for bit (tested).
- :func:`bierman_update_array`: a loop-free numpy form for large n (exclusive
  cumulative sums); equal to the reference to rounding (tested to 1e-12).

Which form runs is chosen by :class:`sparedof.estimation.covariance.UDCovariance`;
``SPAREDOF_KERNELS=reference`` makes it the reference everywhere. Timings and the
reasons for these forms: docs/notes/estimation.md.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import cache

import numpy as np

from sparedof.errors import ConfigurationError

__all__ = [
    "UNROLL_MAX_N",
    "BiermanWork",
    "bierman_update_array",
    "cols_from_flat",
    "flat_from_cols",
    "unrolled_bierman",
]

#: Largest n for which :func:`unrolled_bierman` generates a kernel.
UNROLL_MAX_N = 12

UnrolledKernel = Callable[[list[float], list[float], list[float], float, float], tuple[float, ...]]


@cache
def unrolled_bierman(n: int) -> UnrolledKernel:
    """The update of :func:`sparedof.estimation.ud.bierman_update`, unrolled for one n.

    The generated ``kernel(U, d, h, rho, d_max) -> K`` takes U as one flat list of
    its strictly-upper entries, column by column (U_01, U_02, U_12, U_03, ...: see
    :func:`flat_from_cols`), and updates U and d in place. Each line of the
    generated source is one step of the reference loop, in its order (print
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
    """Preallocated buffers of :func:`bierman_update_array` for n joints."""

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
    """Bierman's UD update and forgetting, in place, loop-free numpy form (large n).

    The inner accumulator b_i before column j is an exclusive cumulative sum,
    Σ_{l<j} U_il(old) v_l, which is strictly upper triangular because U is unit
    upper triangular; so the whole column sweep is a few whole-matrix operations.

    Args:
        U: (n, n) unit upper triangular, modified in place.
        d: (n,) pivots, rad⁻², modified in place.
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
