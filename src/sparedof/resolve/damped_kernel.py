"""The damped, truncated least-squares step of a level, from its SVD: a hand-tuned
kernel next to its plain reference (both give the same numbers to rounding).

For A = U diag(σ) Vt (m × r), the step is

    w = V diag(σ_i / (σ_i² + λ²)) Uᵀ b    over the σ_i above the rank tolerance;

the others are truncated: they neither count in the rank nor receive a command.
:func:`damped_step` picks the kernel once (``sparedof.kernels.use_reference()``):
``SPAREDOF_KERNELS=reference`` runs everything on :func:`damped_solve_reference`.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from sparedof.kernels import use_reference

DampedSolve = Callable[[np.ndarray, np.ndarray, np.ndarray, int, np.ndarray, float], np.ndarray]

_PY_MAX = 16  # up to this many singular values, the factors are computed on plain floats


def damped_solve_reference(
    U: np.ndarray, s: np.ndarray, Vt: np.ndarray, rank: int, b: np.ndarray, damping: float
) -> np.ndarray:
    """w = A⁺_λ b from A's SVD, truncated to ``rank`` (λ in task units per rad).

    Vᵀ-side and Uᵀ-side products in the same order as the tuned kernel (bᵀU, then
    times Vt), so both give the same bits and a whole closed-loop run is identical
    on either (the estimator learns from the motion: rounding would compound).
    """
    sr = s[:rank]
    coef = b.dot(U[:, :rank])  # (Uᵀ b)ᵀ
    coef = coef * (sr / (sr * sr + damping * damping))
    out: np.ndarray = coef.dot(Vt[:rank])
    return out


def damped_solve(
    U: np.ndarray, s: np.ndarray, Vt: np.ndarray, rank: int, b: np.ndarray, damping: float
) -> np.ndarray:
    """The same as :func:`damped_solve_reference`, tuned for small levels: plain floats
    for a few σ, ``ndarray.dot`` (the same BLAS call as ``@``, less dispatch), no
    slicing when nothing is truncated."""
    if rank == 0:
        return np.zeros(Vt.shape[1])
    if Vt.shape[1] == 1:  # one column: plain floats
        s0 = float(s[0])
        return np.array([float(U[:, 0].dot(b)) * s0 / (s0 * s0 + damping * damping)])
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


def damped_step() -> DampedSolve:
    """The kernel to use: the reference under ``SPAREDOF_KERNELS=reference``, else the
    tuned one. Call once, at construction."""
    return damped_solve_reference if use_reference() else damped_solve
