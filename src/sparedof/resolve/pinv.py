"""Damped and truncated least squares from one SVD per level.

For A = J_k Z_{k-1} (m × r) with A = U S Vᵀ, the level's step is
w = V diag(σ/(σ² + λ²)) Uᵀ b on the σ above the rank tolerance (the others are
truncated: they neither count in the rank nor receive a command). The same SVD
gives the level's rank, singular values and null space Vt[rank:].
"""

from __future__ import annotations

import numpy as np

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
    # f = σ/(σ² + λ²), on plain floats for a few values (cheaper than three numpy
    # calls, and the same IEEE operations); ndarray.dot rather than @ (the same BLAS
    # call, less dispatch)
    lam2 = damping * damping
    if rank <= _PY_MAX:
        f = np.array([x / (x * x + lam2) for x in s[:rank].tolist()])
    else:
        sr = s[:rank]
        f = sr * sr
        f += lam2
        np.divide(sr, f, out=f)
    if rank == U.shape[1]:  # full rank: no slicing
        coef = b.dot(U)
        coef *= f
        out: np.ndarray = coef.dot(Vt if rank == Vt.shape[0] else Vt[:rank])
        return out
    coef = b.dot(U[:, :rank])
    coef *= f
    out = coef.dot(Vt[:rank])
    return out


def saturate(v: np.ndarray, v_max: np.ndarray | list[float]) -> tuple[np.ndarray, float]:
    """(s·v, s) with the largest s ≤ 1 such that |s·v_i| ≤ v_max_i for all i.

    ``v`` itself is returned when no scaling is needed (s = 1), a new array otherwise.

    Scaling the whole command keeps its direction, hence the priorities between
    the tasks; only its speed is reduced.
    """
    scale = 1.0
    limits = v_max if isinstance(v_max, list) else v_max.tolist()
    for vi, mi in zip(v.tolist(), limits, strict=True):
        a = abs(vi)
        if a * scale > mi:
            scale = mi / a
    return (v * scale if scale < 1.0 else v), scale
