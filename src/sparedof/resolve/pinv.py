"""Damped and truncated least squares from one SVD per level.

For A = J_k Z_{k-1} (m × r) with A = U S Vᵀ, the level's step is
w = V diag(σ/(σ² + λ²)) Uᵀ b on the σ above the rank tolerance (the others are
truncated: they neither count in the rank nor receive a command). The same SVD
gives the level's rank, singular values and null space Vt[rank:].
"""

from __future__ import annotations

import numpy as np

from sparedof.errors import ShapeError

_PY_MAX = 16  # up to this many singular values, the factors are computed on plain floats


def damped_solve(
    U: np.ndarray, s: np.ndarray, Vt: np.ndarray, rank: int, b: np.ndarray, damping: float
) -> np.ndarray:
    """w = A⁺_λ b from A's SVD, truncated to ``rank`` (λ in task units per rad)."""
    if rank == 0:
        return np.zeros(Vt.shape[1])
    if Vt.shape[1] == 1:  # one column: plain floats
        s0 = float(s[0])
        return np.array([float(U[:, 0].dot(b)) * s0 / (s0 * s0 + damping * damping)])
    # f = σ/(σ² + λ²) on plain floats for a few values, multiplied into Uᵀb there (the
    # same IEEE operations as two numpy calls, without them); ndarray.dot rather than @
    # (the same BLAS call, less dispatch)
    lam2 = damping * damping
    full = rank == U.shape[1]
    coef = b.dot(U if full else U[:, :rank])
    if rank <= _PY_MAX:
        coef = np.array(
            [
                c * (x / (x * x + lam2))
                for c, x in zip(coef.tolist(), s[:rank].tolist(), strict=True)
            ]
        )
    else:
        sr = s[:rank]
        f = sr * sr
        f += lam2
        np.divide(sr, f, out=f)
        coef *= f
    out: np.ndarray = coef.dot(Vt if full and rank == Vt.shape[0] else Vt[:rank])
    return out


def saturate(v: np.ndarray, v_max: np.ndarray | list[float]) -> tuple[np.ndarray, float]:
    """(s·v, s) with the largest s ≤ 1 such that |s·v_i| ≤ v_max_i for all i.

    ``v`` itself is returned when no scaling is needed (s = 1), a new array otherwise.

    Scaling the whole command keeps its direction, hence the priorities between
    the tasks; only its speed is reduced.
    """
    scale = 1.0
    limits = v_max if isinstance(v_max, list) else v_max.tolist()
    values = v.tolist()
    if len(values) != len(limits):
        raise ShapeError("saturate: v_max", f"({len(values)},)", (len(limits),))
    if max(map(abs, values)) <= min(limits):  # the usual case: no joint near its limit
        return v, scale
    for vi, mi in zip(values, limits, strict=True):
        a = abs(vi)
        if a * scale > mi:
            scale = mi / a
    return (v * scale if scale < 1.0 else v), scale
