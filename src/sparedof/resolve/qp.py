"""Resolution by a hierarchical (lexicographic) QP, one QP per level.

In the reduced variable w of the free space (v = v_{k-1} + Z_{k-1} w):

    min_w  ‖A w − b‖² + λ²‖w‖²,   A = J_k Z_{k-1},  b = r_k − J_k v_{k-1}
    s.t.   lb − v_{k-1} ≤ Z_{k-1} w ≤ ub − v_{k-1}      (the limits' box, hard)

Level 1 is feasible by construction (the limits' box always has lb ≤ ub). For the
levels below, w = 0 is feasible because v_{k-1} met the limits: slack below
``SNAP`` (1e-6 rad/s) left on a bound is snapped to 0 (the bound is active; the
sliver left otherwise makes a degenerate vertex OSQP does not converge on). A joint
the levels above left on a bound stays on it for the levels below (as in the
saturation-in-the-null-space scheme, SNS): the level's variable becomes y with
w = F y, F = null(rows of Z_{k-1} for those joints), and those rows leave the
constraint set; a lower level therefore cannot pull such a joint off its bound,
and no level meets a degenerate vertex. Each level keeps the task velocity the
levels above reached, because it moves only in Z_k.

A level whose unconstrained optimum (exact, from the level's SVD, the same
truncation of σ as pinv) already meets the limits takes it without calling the
solver (``shortcut``): for a convex QP it is the optimum. With no active limit the
two resolutions therefore give the same velocity. The solvers themselves (whitening,
OSQP workspaces and fallback, proxqp) are in ``qp_backends``; evidence and history
in docs/notes/qp.md.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np

from sparedof.errors import SolverError
from sparedof.limits import Bounds
from sparedof.resolve.damped_kernel import damped_step
from sparedof.resolve.level import Level, LevelReport, Tolerances
from sparedof.resolve.level_maths import free_space_after, level_svd, no_room_report
from sparedof.resolve.qp_backends import LevelSolver, problem
from sparedof.resolve.resolution import Resolution
from sparedof.subspace import null_space
from sparedof.tasks.base import State

SNAP = 1e-6  # bound slack below this counts as an active bound for lower levels, rad/s
_REG = 1e-10  # keeps P positive definite for solvers that need it (quadprog)


class LevelQP(NamedTuple):
    """One level's QP: min ½xᵀPx + qᵀx s.t. lo ≤ C x ≤ hi, with w = F x (F None: x = w).

    C None is a box on x (the top level); lo, hi None: no limits.
    """

    P: np.ndarray
    q: np.ndarray
    C: np.ndarray | None
    lo: np.ndarray | None
    hi: np.ndarray | None
    F: np.ndarray | None


def level_qp(
    k: int,
    A: np.ndarray,
    b: np.ndarray,
    damping: float,
    Z: np.ndarray | None,
    v: np.ndarray,
    bounds: Bounds | None,
    tol: Tolerances,
) -> LevelQP:
    """The QP of level k in its free space Z after the levels above gave v (module doc)."""
    r = A.shape[1]
    P = A.T @ A
    P.flat[:: r + 1] += damping * damping + _REG
    q = -(A.T @ b)
    if bounds is None:
        return LevelQP(P, q, None, None, None, None)
    lb, ub = bounds
    lo = lb - v
    hi = ub - v
    if k == 0 or Z is None:
        return LevelQP(P, q, None, lo, hi, None)
    lo[lo > -SNAP] = 0.0  # keep w = 0 feasible, bounds left (nearly) active: exactly 0
    hi[hi < SNAP] = 0.0
    frozen = (lo == 0.0) | (hi == 0.0)
    if not frozen.any():
        return LevelQP(P, q, Z, lo, hi, None)
    # joints the levels above drove onto a bound stay there (as in SNS): an equality
    # instead of a degenerate vertex of active inequalities
    F = null_space(Z[frozen], tol.rtol, tol.atol)
    keep = ~frozen
    return LevelQP(F.T @ P @ F, F.T @ q, Z[keep] @ F, lo[keep], hi[keep], F)


class QPResolution:
    """The hierarchical QP (see the module doc).

    Args:
        tol: the stack's rank and intersection tolerances.
        qp_solver: a qpsolvers solver name.
        options: the solver's settings.
        workspace: with OSQP, one warm workspace per level.
        shortcut: take a level's unconstrained optimum when it meets the limits.
    """

    name = "qp"

    def __init__(
        self,
        tol: Tolerances,
        qp_solver: str = "osqp",
        options: dict[str, Any] | None = None,
        *,
        workspace: bool = True,
        shortcut: bool = True,
    ) -> None:
        self.tol = tol
        self.solver = LevelSolver(qp_solver, dict(options or {}), workspace)
        self.shortcut = shortcut
        self._damped = damped_step()

    @property
    def fallbacks(self) -> int:
        """OSQP level solves so far that needed the explicit fallback."""
        return self.solver.fallbacks

    def solve(
        self, levels: Sequence[Level], state: State, dt: float, bounds: Bounds | None
    ) -> Resolution:
        """The command of the whole hierarchy, rad/s (``dt`` is in ``bounds`` already)."""
        out = self._run(levels, state, bounds, None)
        if not isinstance(out, Resolution):  # pragma: no cover - stop is None
            raise SolverError("internal: the hierarchy stopped early")
        return out

    def _run(
        self, levels: Sequence[Level], state: State, bounds: Bounds | None, stop: int | None
    ) -> Resolution | Any:
        """Solve the levels in order; with ``stop`` = k, return level k's Problem instead."""
        n = state.q.shape[0]
        v = np.zeros(n)
        Z: np.ndarray | None = None
        report: list[LevelReport] = []
        for k, level in enumerate(levels):
            r_free = n if Z is None else Z.shape[1]
            if r_free == 0:
                if stop == k:
                    raise SolverError(f"level {k} has no free space left: it has no QP", level=k)
                report.append(no_room_report(level, n, v))
                continue
            A, b, U, s, Vt, rank, nulls = level_svd(level, state, Z, v, self.tol)
            if rank < min(A.shape):  # the same truncation as pinv: drop σ below tolerance
                A = (U[:, :rank] * s[:rank]) @ Vt[:rank]
            qp = level_qp(k, A, b, level.damping, Z, v, bounds, self.tol)
            if stop == k:
                return problem(qp.P, qp.q, qp.C, qp.lo, qp.hi)
            w, how = None, self.solver.name
            if qp.F is not None and qp.F.shape[1] == 0:
                w, how = np.zeros(r_free), "frozen"
            elif self.shortcut and qp.F is None:
                # the unconstrained optimum, exact from the SVD; if it satisfies the
                # limits it is the QP's optimum too (convex problem)
                w0 = self._damped(U, s, Vt, rank, b, level.damping)
                if qp.lo is None or qp.hi is None:
                    w, how = w0, "unconstrained"
                else:
                    Zw = w0 if Z is None else Z @ w0
                    if np.all(Zw >= qp.lo) and np.all(Zw <= qp.hi):
                        w, how = w0, "unconstrained"
            if w is None:
                x = self.solver.solve(k, level.name, qp.P, qp.q, qp.C, qp.lo, qp.hi)
                w = x if qp.F is None else qp.F @ x
            v = v + (w if Z is None else Z @ w)
            Z = free_space_after(Z, Vt, rank, nulls, self.tol)
            report.append(LevelReport(level.name, rank, s, Z, v, nulls is not None, how))
        if bounds is not None and any(rep.solved_by == self.solver.name for rep in report):
            v = np.clip(v, bounds[0], bounds[1])  # the solver's residual (~1e-9 rad/s)
        return Resolution(v, report, 1.0)


def build_qp(
    resolution: QPResolution,
    levels: Sequence[Level],
    state: State,
    bounds: Bounds | None,
    level: int,
) -> Any:
    """The ``qpsolvers.Problem`` of ``levels[level]`` at this state, in its reduced
    variable w (v = v_{k-1} + Z_{k-1} w), after solving the levels above with
    ``resolution``.

    Raises:
        SolverError: the levels above leave level ``level`` no free direction.
    """
    return resolution._run(levels, state, bounds, level)
