"""Saturation in the null space (SNS) for one pinv level, after Flacco, De Luca &
Khatib, "Control of redundant robots under hard joint constraints: saturation in the
null space", IEEE T-RO 31(3), 2015.

Level k may change the command only in its free space: v = v_{k-1} + Z w (Z None is
the identity). The levels above left v_{k-1} inside the box lb ≤ v ≤ ub. When the
level's unconstrained step leaves the box:

1. the joint that limits the step most (the *most critical* joint) is saturated: it
   is held exactly on the bound it would cross, Z_S w = u_S − v_{k-1,S}, and the
   level is solved again with the other joints: w = w_p + F y, F = null(Z_S), w_p
   the minimum-norm solution, y = (A F)⁺_λ (s b − A w_p);
2. the command is affine in the task scale s: v(s) = c + s a. The largest s ≤ 1
   that keeps every joint in its box is the level's scale; with s = 1 feasible the
   level is met in full;
3. joints are saturated one at a time until the level is met, or no joint is left,
   or the remaining joints cannot realise the level's task (rank(A F) < rank(A));
   then the best scaled solution found is taken.

With no joint saturated, c = v_{k-1} is inside the box, so the first scale is ≥ 0 and
the level always has a feasible answer (at worst s = 0: it changes nothing). The
level only moves in Z, so no level costs the levels above anything, whatever the
limits. (Flacco et al. scale the task velocity ẋ_k; here it is the level's residual
b = r_k − J_k v_{k-1}, which equals ẋ_k at the top level and keeps s = 0 feasible
below it.) All velocities are rad/s | m/s. Evidence and the other differences from
the paper: docs/notes/limits.md.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from sparedof.limits import Bounds
from sparedof.resolve.damped_kernel import DampedSolve
from sparedof.resolve.free_space import svd_full, svd_thin
from sparedof.resolve.level import Tolerances
from sparedof.subspace import rank

FEASIBLE = 1e-12  # a joint this close to its bound is on it, rad/s


class Scale(NamedTuple):
    """The feasible task scales [lo, hi] ⊂ [0, 1] of v(s) = c + s a (lo > hi: none),
    the most critical joint and the bound it meets (−1: none)."""

    lo: float
    hi: float
    joint: int
    bound: float


def scale_interval(c: np.ndarray, a: np.ndarray, bounds: Bounds, free: list[bool]) -> Scale:
    """Task scales s ∈ [0, 1] with lb ≤ c + s a ≤ ub on the ``free`` joints.

    The most critical joint is the one that meets its bound at the smallest s (held on
    that bound next); when no s works, a joint already past the bound it moves to, or
    else the one that comes back inside its box last (held on the bound it is past).
    Plain floats: n is small.
    """
    lb, ub = bounds[0].tolist(), bounds[1].tolist()
    hi, lo = 1.0, 0.0
    j_hi, j_lo = -1, -1
    up_min = np.inf
    for i, (ci, ai, li, ui, fi) in enumerate(
        zip(c.tolist(), a.tolist(), lb, ub, free, strict=True)
    ):
        if not fi:
            continue
        if abs(ai) <= 1e-15:
            if ci < li - FEASIBLE or ci > ui + FEASIBLE:  # off its box for every s
                return Scale(1.0, 0.0, i, ui if ci > ui else li)
            continue
        up, down = ((ui - ci) / ai, (li - ci) / ai) if ai > 0 else ((li - ci) / ai, (ui - ci) / ai)
        if up < up_min:
            up_min, j_hi = up, i
        if down > lo:
            lo, j_lo = down, i
    hi = min(hi, up_min)
    if lo > hi and up_min >= 0.0 and j_lo >= 0:
        ci = float(c[j_lo])
        return Scale(lo, hi, j_lo, ub[j_lo] if ci > ub[j_lo] else lb[j_lo])
    if hi >= 1.0 or j_hi < 0:
        return Scale(lo, hi, -1, 0.0)
    return Scale(lo, hi, j_hi, ub[j_hi] if a[j_hi] > 0 else lb[j_hi])


def _affine(
    A: np.ndarray,
    b: np.ndarray,
    Z: np.ndarray | None,
    v: np.ndarray,
    held: list[int],
    values: list[float],
    damping: float,
    tol: Tolerances,
    damped: DampedSolve,
) -> tuple[np.ndarray, np.ndarray, int, int] | None:
    """(c, a, rank(A F), columns of F) of v(s) = c + s a with the ``held`` joints on
    ``values``; None if the held rows of Z are dependent (they cannot all be held).
    Z None is the identity (the top level: Z_S selects the held joints)."""
    d = np.asarray(values) - v[held]
    if Z is None:
        n = v.shape[0]
        w_p = np.zeros(n)
        w_p[held] = d
        F = np.delete(np.eye(n), held, axis=1)
        Z = np.eye(n)
    else:
        U, sv, Vt = svd_full(Z[held])
        k = rank(sv, tol.rtol, tol.atol)
        if k < len(held):
            return None
        w_p = Vt[:k].T.dot((U[:, :k].T.dot(d)) / sv[:k])
        F = Vt[k:].T
    if F.shape[1] == 0:
        return v + Z.dot(w_p), np.zeros_like(v), 0, 0
    AF = A.dot(F)
    Uf, sf, Vft = svd_thin(AF) if AF.shape[0] >= AF.shape[1] else svd_full(AF)
    kf = rank(sf, tol.rtol, tol.atol)
    y_b = damped(Uf, sf, Vft, kf, b, damping)
    y_p = damped(Uf, sf, Vft, kf, A.dot(w_p), damping)
    c = v + Z.dot(w_p - F.dot(y_p))
    return c, Z.dot(F.dot(y_b)), kf, F.shape[1]


def saturate_level(
    A: np.ndarray,
    b: np.ndarray,
    Z: np.ndarray | None,
    v: np.ndarray,
    step: np.ndarray,
    level_rank: int,
    bounds: Bounds,
    damping: float,
    tol: Tolerances,
    damped: DampedSolve,
) -> tuple[np.ndarray, float]:
    """(v_k, s): the level's command inside ``bounds`` and its task scale (module doc).

    Args:
        A: J_k Z, (m, r). b: r_k − J_k v, (m,). Z: (n, r) free space, None: identity.
        v: v_{k-1}, inside the box. step: v_{k-1} + Z w* with the level's unconstrained
            w*, (n,). level_rank: rank of A at ``tol``.
    """
    n = v.shape[0]
    r = n if Z is None else Z.shape[1]
    free = [True] * n
    held: list[int] = []
    values: list[float] = []
    c, a = v, step - v
    best_s, best_c, best_a = -1.0, v, np.zeros(n)
    while True:
        sc = scale_interval(c, a, bounds, free)
        if sc.lo <= sc.hi:
            if sc.joint < 0:
                return c + a, 1.0  # the level is met in full
            if sc.hi > best_s:
                best_s, best_c, best_a = sc.hi, c, a
        if sc.joint < 0 or len(held) == r:
            break
        held.append(sc.joint)
        values.append(sc.bound)
        free[sc.joint] = False
        nxt = _affine(A, b, Z, v, held, values, damping, tol, damped)
        if nxt is None:  # the held joints' rows of Z are dependent
            break
        c, a, kf, cols = nxt
        if cols == 0 or kf < level_rank:  # the joints left cannot realise the task
            break
    if best_s < 0.0:  # v itself, inside the box but for rounding (the final clip)
        return v, 0.0
    return best_c + best_s * best_a, best_s
