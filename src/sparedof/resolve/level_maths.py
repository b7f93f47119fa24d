"""The maths every resolution shares for one level k, in the free space Z_{k-1}.

    A = J_k Z_{k-1},   b = r_k − J_k v_{k-1},   A = U diag(s) Vt (one SVD)

The SVD gives the level's rank (σ > max(rtol·σ_max, atol), ``Tolerances``), its
singular values, its damped step (pinv, and qp's unconstrained optimum) and, for a
model level, the free space it leaves: Z_k = Z_{k-1}·Vt[rank:]ᵀ. After a level whose
tasks report null spaces N (adaptive), Z_k = span(Z_{k-1}) ∩ span(N) instead.
Z None stands for the identity (the top level).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from sparedof.errors import NonFiniteError
from sparedof.resolve.free_space import empty_basis, intersect, null_from_svd, svd_full, svd_thin
from sparedof.resolve.level import Level, LevelReport, Tolerances
from sparedof.subspace import rank
from sparedof.tasks.base import State

ONE = np.ones((1, 1))
ONE.flags.writeable = False
NO_SV = np.zeros(0)  # the singular values of a level with no room
NO_SV.flags.writeable = False
_UNIT: dict[int, tuple[np.ndarray, np.ndarray]] = {}


class LevelSVD(NamedTuple):
    """One level in its free space: A = J Z = U diag(s) Vt, b = r − J v, its rank and
    the tasks' null spaces (None for a model level)."""

    A: np.ndarray
    b: np.ndarray
    U: np.ndarray
    s: np.ndarray
    Vt: np.ndarray
    rank: int
    nulls: list[np.ndarray] | None


def unit_svd(k: int) -> tuple[np.ndarray, np.ndarray]:
    """(σ = ones(k), Vt = I_k), read-only, shared: the SVD factors of an orthonormal basis."""
    out = _UNIT.get(k)
    if out is None:
        s1, I = np.ones(k), np.eye(k)
        s1.flags.writeable = False
        I.flags.writeable = False
        out = _UNIT[k] = (s1, I)
    return out


def level_svd(
    level: Level, state: State, Z: np.ndarray | None, v: np.ndarray, tol: Tolerances
) -> LevelSVD:
    """The level's A, b and SVD in the free space Z (None: the identity), after v.

    Raises:
        NonFiniteError: the level's Jacobian holds NaN or inf.
    """
    J, r, nulls = level.assemble(state, tol)
    sel = level.selection
    if Z is not None and sel is not None:  # a selection task (a posture) below the top
        if level.selection_is_range and len(sel) == Z.shape[0]:
            # J = I: A = Z, whose columns are orthonormal (every free space is), so
            # its SVD is U = Z, σ = 1, V = I without LAPACK (a 56×53 SVD is ~150 µs)
            k = Z.shape[1]
            G = Z.T.dot(Z)
            G.flat[:: k + 1] -= 1.0
            if k and float(np.abs(G).max()) < 1e-9:
                s1, I = unit_svd(k)
                return LevelSVD(Z, r - v, Z, s1, I, rank(s1, tol.rtol, tol.atol), nulls)
            A, b = Z, r - v
        else:
            A, b = Z[level.selection_index], r - v[level.selection_index]
    else:
        # ndarray.dot, not @: the same BLAS call, without matmul's ~0.7 µs of dispatch
        A = J if Z is None else J.dot(Z)
        b = r if Z is None else r - J.dot(v)  # Z is None only at the top, where v = 0
    if A.shape[1] == 1:
        # one free direction left: the SVD of a column is its norm (no LAPACK call)
        a = A[:, 0]
        norm = math.sqrt(float(a.dot(a)))
        if not math.isfinite(norm):
            raise NonFiniteError(f"level {level.name!r}: non-finite Jacobian {J.tolist()}")
        U = A / norm if norm > 0.0 else np.zeros_like(A)
        s, Vt = np.array([norm]), ONE
    elif nulls is not None or A.shape[0] >= A.shape[1]:
        # the step needs U[:, :rank] only, and the free space either comes from the
        # tasks or is Vt[rank:] with the thin Vt already n×n: no m×m U to compute
        U, s, Vt = svd_thin(A)
    else:
        U, s, Vt = svd_full(A)  # m < n: the null space needs the full Vt
    return LevelSVD(A, b, U, s, Vt, rank(s, tol.rtol, tol.atol), nulls)


def free_space_after(
    Z: np.ndarray | None,
    Vt: np.ndarray,
    rank_: int,
    nulls: list[np.ndarray] | None,
    tol: Tolerances,
) -> np.ndarray:
    """Z_k: Z·null(A) from the SVD (model level), or span(Z) ∩ span(N) for every N."""
    if nulls is None:
        return null_from_svd(Z, Vt, rank_)
    F = Z
    for N in nulls:
        F = intersect(F, N, cos_tol=tol.cos_tol)
    return F if F is not None else np.eye(Vt.shape[1])


def no_room_report(level: Level, n: int, v: np.ndarray) -> LevelReport:
    """The report of a level the levels above left no free direction."""
    return LevelReport(level.name, 0, NO_SV, empty_basis(n), v, False, "none")


def free_dimension(Z: np.ndarray | None, n: int) -> int:
    """Number of free directions: n at the top (Z None), else Z's columns."""
    return n if Z is None else Z.shape[1]


__all__ = [
    "LevelSVD",
    "free_dimension",
    "free_space_after",
    "level_svd",
    "no_room_report",
    "unit_svd",
]
