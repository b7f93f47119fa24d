"""Resolution by recursive damped least squares in the free spaces (one SVD per level).

    v_k = v_{k-1} + Z_{k-1} (J_k Z_{k-1})⁺_λ (K_k e_k − J_k v_{k-1})

damped and truncated (σ below the tolerance get no command). With limits the
command stays inside the limits' box lb ≤ v ≤ ub at every level, by saturation in
the null space (``sns``): a level whose step would leave the box holds its most
critical joints on their bounds, is solved again with the others and, if it still
cannot be met, is scaled. The search starts from the point of the box nearest to
v = 0 (0 itself unless a limit forbids standing still, e.g. a joint outside its
position limit must move back). With JointLimits, the stack also adds the soft
limit-avoidance level (``AvoidanceLevel``, skipped while every joint is in its safe
zone). Without limits, no box and no saturation.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from sparedof.errors import NonFiniteError
from sparedof.limits import Bounds
from sparedof.resolve.damped_kernel import damped_solve, damped_step
from sparedof.resolve.free_space import empty_basis
from sparedof.resolve.level import Level, LevelReport, Tolerances
from sparedof.resolve.level_maths import (
    NO_SV,
    ONE,
    free_space_after,
    level_svd,
)
from sparedof.resolve.resolution import Resolution
from sparedof.resolve.sns import saturate_level
from sparedof.tasks.base import State

__all__ = ["PinvResolution", "damped_solve"]


class PinvResolution:
    """Null-space projection, level by level, inside the limits' box (module doc).

    Args:
        tol: the stack's rank and intersection tolerances.
    """

    name = "pinv"

    def __init__(self, tol: Tolerances) -> None:
        self.tol = tol
        self._damped = damped_step()

    def solve(
        self, levels: Sequence[Level], state: State, dt: float, bounds: Bounds | None
    ) -> Resolution:
        """The command of the whole hierarchy, inside ``bounds`` (None: no limits);
        ``dt`` is in ``bounds`` already. ``saturation`` is the smallest task scale.

        When the unconstrained hierarchy already lies in the box it is the answer (as
        the QP's shortcut); otherwise the levels are solved again with saturation.
        """
        out = self._pass(levels, state, None)
        if bounds is None or _within(out.v, bounds):
            return out
        return self._pass(levels, state, _Box(bounds))

    def _pass(self, levels: Sequence[Level], state: State, box: _Box | None) -> Resolution:
        """One pass over the levels; with ``box``, each level's command stays inside it."""
        n = state.q.shape[0]
        v = np.zeros(n) if box is None else box.start
        moved = box is not None and box.moved  # standing still is not allowed
        Z: np.ndarray | None = None  # None stands for the identity
        report: list[LevelReport] = []
        E = empty_basis(n)
        tol = self.tol
        scale = 1.0
        for level in levels:
            r_free = n if Z is None else Z.shape[1]
            if r_free == 0:  # no room left: the level's report, inline (no call)
                report.append(LevelReport(level.name, 0, NO_SV, E, v, False, "none"))
                continue
            if level.idle(state):  # an empty task: leaves Z as it is
                F = np.eye(n) if Z is None else Z
                report.append(LevelReport(level.name, 0, NO_SV, F, v, False, "none"))
                continue
            if r_free == 1 and Z is not None:
                v, Z, s_k = self._column_step(level, state, Z, v, box, report)
                scale = min(scale, s_k)
                continue
            A, b, U, s, Vt, rank, nulls = level_svd(level, state, Z, v, tol)
            if Z is None and moved:
                b = b - A.dot(v)  # the top level starts from the box's point, not 0
            w = self._damped(U, s, Vt, rank, b, level.damping)
            step = (w if not moved else v + w) if Z is None else v + Z.dot(w)
            if box is not None and not box.holds(step):
                step, s_k = saturate_level(
                    A, b, Z, v, step, rank, box.bounds, level.damping, tol, self._damped
                )
                scale = min(scale, s_k)
            v = step
            Z = free_space_after(Z, Vt, rank, nulls, tol)
            report.append(LevelReport(level.name, rank, s, Z, v, nulls is not None))
        if box is not None:
            v = np.clip(v, box.bounds[0], box.bounds[1])  # rounding: the box holds exactly
        return Resolution(v, report, scale)

    def _column_step(
        self,
        level: Level,
        state: State,
        Z: np.ndarray,
        v: np.ndarray,
        box: _Box | None,
        report: list[LevelReport],
    ) -> tuple[np.ndarray, np.ndarray, float]:
        """A level with one free direction z left: its SVD is ‖J z‖ (no LAPACK call),
        its step t z with t = (J z)ᵀ b / (‖J z‖² + λ²), clipped to the box (exact SNS
        in one dimension). Returns (v, free space, task scale)."""
        tol = self.tol
        J, r, nulls = level.assemble(state, tol)
        z = Z[:, 0]
        sel = level.selection
        n = Z.shape[0]
        if sel is None:
            a = J.dot(z)
        elif level.selection_is_range and len(sel) == n:  # J = I
            a = z
        else:
            a = z[level.selection_index]
        norm2 = float(a.dot(a))
        norm = math.sqrt(norm2)
        if not math.isfinite(norm):
            raise NonFiniteError(f"level {level.name!r}: non-finite Jacobian {J.tolist()}")
        rank = 1 if norm > max(tol.rtol * norm, tol.atol) else 0  # the rank of one σ
        scale = 1.0
        if rank:
            lam = level.damping
            if sel is None:
                Jv = J.dot(v)
            elif a is z:
                Jv = v
            else:
                Jv = v[level.selection_index]
            b = r - Jv
            t = float(a.dot(b)) / (norm2 + lam * lam)
            step = v + t * z
            if box is not None and not box.holds(step):
                t, scale = _clip_along(v, z, t, box.bounds)
                step = v + t * z
            v = step
        if nulls is None:  # the model level's null space inside span(z)
            F = empty_basis(n) if rank else Z
        else:
            F = free_space_after(Z, ONE, rank, nulls, tol)
        report.append(LevelReport(level.name, rank, np.array([norm]), F, v, nulls is not None))
        return v, F, scale


def _within(v: np.ndarray, bounds: Bounds) -> bool:
    """lb ≤ v ≤ ub for every joint (a plain loop: n is small)."""
    lb, ub = bounds
    for lo, x, hi in zip(lb.tolist(), v.tolist(), ub.tolist(), strict=True):
        if not lo <= x <= hi:
            return False
    return True


class _Box:
    """The limits' box of one solve, with a cheap membership test (n is small).

    Attributes:
        start: the point of the box nearest v = 0 (0 itself when the box holds it).
        moved: True when that point is not 0 (standing still is not allowed).
    """

    def __init__(self, bounds: Bounds) -> None:
        self.bounds = bounds
        self._lb, self._ub = bounds[0].tolist(), bounds[1].tolist()
        self.moved = not self.holds_zero()
        zero = np.zeros(len(self._lb))
        self.start = np.clip(zero, bounds[0], bounds[1]) if self.moved else zero

    def holds_zero(self) -> bool:
        """lb ≤ 0 ≤ ub for every joint."""
        for lo, hi in zip(self._lb, self._ub, strict=True):  # noqa: SIM110 - all() is slower
            if not lo <= 0.0 <= hi:
                return False
        return True

    def holds(self, v: np.ndarray) -> bool:
        """lb ≤ v ≤ ub for every joint (a plain loop: n is small)."""
        for lo, x, hi in zip(self._lb, v.tolist(), self._ub, strict=True):  # noqa: SIM110
            if not lo <= x <= hi:
                return False
        return True


def _clip_along(v: np.ndarray, z: np.ndarray, t: float, bounds: Bounds) -> tuple[float, float]:
    """(t', t'/t): the t' nearest t with lb ≤ v + t' z ≤ ub (v inside, so 0 is allowed)."""
    lb, ub = bounds
    with np.errstate(divide="ignore", invalid="ignore"):
        lo_t = np.where(z > 0, (lb - v) / z, np.where(z < 0, (ub - v) / z, -np.inf))
        hi_t = np.where(z > 0, (ub - v) / z, np.where(z < 0, (lb - v) / z, np.inf))
    lo, hi = min(0.0, float(lo_t.max())), max(0.0, float(hi_t.min()))
    clipped = min(max(t, lo), hi)
    return clipped, clipped / t
