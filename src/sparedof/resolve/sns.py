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
below it.) All velocities are rad/s | m/s.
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


def scale_interval(c: np.ndarray, a: np.ndarray, bounds: Bounds, free: np.ndarray) -> Scale:
    """Task scales s ∈ [0, 1] with lb ≤ c + s a ≤ ub on the ``free`` joints (a mask)."""
    lb, ub = bounds
    with np.errstate(divide="ignore", invalid="ignore"):
        to_ub = (ub - c) / a
        to_lb = (lb - c) / a
    up = np.where(a > 0, to_ub, to_lb)  # s at which the joint meets the bound it moves to
    down = np.where(a > 0, to_lb, to_ub)
    flat = np.abs(a) <= 1e-15
    out = flat & ((c < lb - FEASIBLE) | (c > ub + FEASIBLE))  # off its box for every s
    up = np.where(flat, np.inf, up)
    down = np.where(flat, -np.inf, down)
    up[~free] = np.inf
    down[~free] = -np.inf
    if np.any(out & free):
        j = int(np.flatnonzero(out & free)[0])
        return Scale(1.0, 0.0, j, float(ub[j] if c[j] > ub[j] else lb[j]))
    j = int(np.argmin(up))
    hi = min(1.0, float(up[j]))
    lo = max(0.0, float(np.max(down)))
    if lo > hi and up[j] >= 0.0:
        # no scale works, but the joint limiting hi is not past its bound: the joint
        # that enters its box too late is the critical one, held on the bound it is past
        j = int(np.argmax(down))
        return Scale(lo, hi, j, float(ub[j] if c[j] > ub[j] else lb[j]))
    bound = float(ub[j] if a[j] > 0 else lb[j])
    return Scale(lo, hi, j if hi < 1.0 else -1, bound)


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
    free = np.ones(n, dtype=bool)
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
    if best_s < 0.0:  # pragma: no cover - the first interval always holds s = 0
        return v, 0.0
    return best_c + best_s * best_a, best_s
