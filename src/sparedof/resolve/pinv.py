"""Resolution by recursive damped least squares in the free spaces (one SVD per level).

    v_k = v_{k-1} + Z_{k-1} (J_k Z_{k-1})⁺_λ (K_k e_k − J_k v_{k-1})

damped and truncated (σ below the tolerance get no command). With limits, the
stack adds the soft limit-avoidance level (``AvoidanceLevel``, skipped while every
joint is in its safe zone), and the final command is scaled so that
|v_i| ≤ v_cap,i (the limits' speed caps): scaling keeps the command's direction,
hence the priorities between the tasks.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from sparedof.errors import NonFiniteError, ShapeError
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
from sparedof.tasks.base import State

__all__ = ["PinvResolution", "damped_solve", "saturate"]


class PinvResolution:
    """Null-space projection, level by level (see the module doc).

    Args:
        tol: the stack's rank and intersection tolerances.
        speed_cap: (n,) the |v_i| the final command is scaled to, rad/s, or None.
    """

    name = "pinv"

    def __init__(self, tol: Tolerances, speed_cap: np.ndarray | None = None) -> None:
        self.tol = tol
        self._cap = None if speed_cap is None else [float(x) for x in speed_cap]
        self._damped = damped_step()

    def solve(
        self, levels: Sequence[Level], state: State, dt: float, bounds: Bounds | None
    ) -> Resolution:
        """The command of the whole hierarchy; ``dt`` and ``bounds`` are not used (the
        speed cap is)."""
        n = state.q.shape[0]
        v = np.zeros(n)
        Z: np.ndarray | None = None  # None stands for the identity
        report: list[LevelReport] = []
        E = empty_basis(n)
        tol = self.tol
        for level in levels:
            r_free = n if Z is None else Z.shape[1]
            if r_free == 0:  # no room left: the level's report, inline (no call)
                report.append(LevelReport(level.name, 0, NO_SV, E, v, False, "none"))
                continue
            if level.idle(state):  # an empty task: leaves Z as it is
                F = np.eye(n) if Z is None else Z
                report.append(LevelReport(level.name, 0, np.zeros(0), F, v, False))
                continue
            if r_free == 1 and Z is not None:
                v, Z = self._column_step(level, state, Z, v, report)
                continue
            _, b, U, s, Vt, rank, nulls = level_svd(level, state, Z, v, tol)
            w = self._damped(U, s, Vt, rank, b, level.damping)
            v = w if Z is None else v + Z.dot(w)
            Z = free_space_after(Z, Vt, rank, nulls, tol)
            report.append(LevelReport(level.name, rank, s, Z, v, nulls is not None))
        scale = 1.0
        if self._cap is not None:
            v, scale = saturate(v, self._cap)
        return Resolution(v, report, scale)

    def _column_step(
        self, level: Level, state: State, Z: np.ndarray, v: np.ndarray, report: list[LevelReport]
    ) -> tuple[np.ndarray, np.ndarray]:
        """A level with one free direction z left: its SVD is ‖J z‖ (no LAPACK call),
        its step w = (J z)ᵀ b / (‖J z‖² + λ²) along z."""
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
        if rank:
            lam = level.damping
            if sel is None:
                Jv = J.dot(v)
            elif a is z:
                Jv = v
            else:
                Jv = v[level.selection_index]
            b = r - Jv
            v = v + (float(a.dot(b)) / (norm2 + lam * lam)) * z
        if nulls is None:  # the model level's null space inside span(z)
            F = empty_basis(n) if rank else Z
        else:
            F = free_space_after(Z, ONE, rank, nulls, tol)
        report.append(LevelReport(level.name, rank, np.array([norm]), F, v, nulls is not None))
        return v, F


def saturate(v: np.ndarray, v_max: np.ndarray | list[float]) -> tuple[np.ndarray, float]:
    """(s·v, s) with the largest s ≤ 1 such that |s·v_i| ≤ v_max_i for all i.

    ``v`` itself is returned when no scaling is needed (s = 1), a new array otherwise.

    Raises:
        ShapeError: v_max and v differ in length.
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
