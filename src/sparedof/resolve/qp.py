"""Hierarchical (lexicographic) QP resolution through qpsolvers.

One QP per level, in the reduced variable w of the free space (v = v_{k-1} + Z_{k-1} w):

    min_w  ‖A w − b‖² + λ²‖w‖²,   A = J_k Z_{k-1},  b = r_k − J_k v_{k-1}
    s.t.   lb − v_{k-1} ≤ Z_{k-1} w ≤ ub − v_{k-1}      (the joint limits, hard)

Level 1 is feasible by construction (the limit bounds always satisfy lb ≤ ub).
For the levels below, w = 0 is feasible because v_{k-1} satisfied the limits; the
bounds are widened by the solver's residual violation of v_{k-1} (at most its
tolerance), so rounding never makes a lower level infeasible, and a slack below
1e-6 rad/s left on a bound by the levels above is snapped to 0 (the bound is
active; lower levels give up that sliver of room, which otherwise makes a degenerate
vertex that OSQP's ADMM does not converge on). A joint that the levels above left
on a bound stays on it for the levels below (as in the saturation-in-the-null-space
scheme, SNS): the level's variable becomes y with w = F y, F = null(Z_{k-1} rows of
those joints), and those rows leave the constraint set. This is an equality where
the strict lexicographic problem has an inequality, so a lower level cannot pull
such a joint off its bound; in exchange no level ever meets a degenerate vertex. Each level keeps
the task velocity J_k v the levels above reached exactly, because it moves only
in Z_k = Z_{k-1} null(J_k Z_{k-1}) (or the detected null space of an adaptive task).

With ``qp_shortcut=True`` (the default) a level whose unconstrained optimum (exact,
from the level's SVD) already satisfies the limits takes it without calling the
solver: for a convex QP that point is the optimum. The solver is called only when
a limit would be violated, and then has active constraints, so OSQP's polishing
returns the exact active-set solution. (Without polishing, OSQP's ADMM leaves
errors of ~1e-1 in the directions where the objective is flat, i.e. only λ² curved,
even at eps 1e-7; the task velocities J_k v are right to ~1e-8 either way.)
The truncation of σ below the rank tolerance is the same as in pinv, so with no
active limit the two resolutions give the same velocity.

**Whitening.** OSQP and proxqp see each level in the variable y, w = T y, where the
Hessian Tᵀ P T is I (T = V diag(d)^{-1/2} from the eigenpairs of P, d floored at 1e-8
of the largest): the same optimum. P = AᵀA + λ²I of a low-rank level (a posture row
in the 4-dim free space of a position task, λ = 1e-3) has condition σ²/λ² ~ 1e5:
its QP is nearly an LP whose optimum sits on the limits. Given P as is, OSQP's ADMM
hit max_iter on such levels, or stopped "solved" up to 0.4 rad/s away from the
optimum along the flat directions, and proxqp's error there is ~eps/λ².
Active-set solvers (daqp, quadprog) factor P themselves and get the level in w.
``build_qp`` and ``SolverError.problem`` give the level in w, as documented.

``qp_solver="osqp"`` with ``osqp_workspace=True`` (the default) keeps one
``osqp.OSQP`` workspace per level (dense matrices, fixed sparsity) and updates it
between steps (warm start); ``osqp_workspace=False`` goes through
``qpsolvers.solve_problem``. OSQP runs with eps_abs = eps_rel = 1e-7 and
solution polishing, so its active-set answer is accurate to ~1e-9.
**OSQP fallback** (explicit, counted in ``HierarchicalQP.fallbacks``): whitening
moves the flat curvature into nearly parallel constraint rows, and on 0.1-0.6 % of
the solves of these levels OSQP's adaptive rho stalls (max_iter). Then the level is
solved once more from a cold start with rho = 1 fixed (``OSQP_FALLBACK``), and if
that fails too, in w as given, where the result counts only if OSQP's polishing
succeeded (an exact active-set solution). If both fail, ``SolverError`` is raised
with the problem; the user's settings (max_iter, eps) hold in every attempt.
proxqp is called directly (dense, two-sided rows l ≤ C y ≤ u; qpsolvers writes each
row twice, as C and −C) with eps_abs = 1e-10 and its primal-infeasibility test off
(``eps_primal_inf=0``): every level is feasible by construction, and the test fired
falsely on these levels even at 1e-12. Other solvers go through qpsolvers.
"""

from __future__ import annotations

import contextlib
import io
import warnings
from typing import TYPE_CHECKING, Any

import numpy as np

from sparedof.errors import ConfigurationError, InfeasibleError, SolverError, SolverNotFound
from sparedof.resolve.free_space import rank_of
from sparedof.resolve.pinv import damped_solve

if TYPE_CHECKING:
    from sparedof.resolve.stack import Stack
    from sparedof.tasks.base import State

_BIG = 1e10  # an inactive bound, rad/s
_SNAP = 1e-6  # bound slack below this counts as an active bound for lower levels, rad/s
_REG = 1e-10  # keeps P positive definite for solvers that need it (quadprog)
_FLOOR = 1e-8  # whitening stretches no direction by more than 1/√(1e-8) of the stiffest

OSQP_SETTINGS: dict[str, Any] = {
    "eps_abs": 1e-7,
    "eps_rel": 1e-7,
    "polishing": True,  # OSQP >= 1.0's name of "polish"
    "verbose": False,
    "max_iter": 20000,
}
# the explicit OSQP fallback: a cold start with a fixed step (module doc)
OSQP_FALLBACK: dict[str, Any] = {"rho": 1.0, "adaptive_rho": False}
DEFAULT_OPTIONS: dict[str, dict[str, Any]] = {
    "osqp": OSQP_SETTINGS,
    # every level's QP is feasible by construction, so an infeasibility certificate is
    # a false alarm: proxqp's test fires (even at eps_primal_inf 1e-12) on problems
    # with limits active along nearly flat directions. 0 turns it off: a solve that
    # cannot finish still fails, at max_iter
    "proxqp": {"eps_abs": 1e-10, "eps_rel": 0.0, "eps_primal_inf": 0.0},
}


def check_solver(name: str) -> None:
    """Raise SolverNotFound (listing ``qpsolvers.available_solvers``) for an unknown name."""
    import qpsolvers

    if name not in qpsolvers.available_solvers:
        raise SolverNotFound(str(name), qpsolvers.available_solvers, context="qpsolvers")


def _whiten(P: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(T, Tᵀ P T, Tᵀ q) with w = T y and Tᵀ P T ≈ I: the level's QP in a variable y
    where every direction is equally curved.

    P = AᵀA + λ²I of a low-rank task (a posture row in a 4-dim free space) has
    condition σ²/λ² ~ 1e5: the QP is nearly an LP whose optimum sits on the limits.
    ADMM (OSQP) then hits its iteration limit or stops, "solved", up to 0.4 rad/s off
    in the flat directions, and proxqp's accuracy there is eps/λ². In y the Hessian is
    I (eigenvalues floored at 1e-8 of the largest, for λ = 0): the same optimum,
    found in ~100 OSQP iterations, polished to ~1e-10.
    """
    d, V = _eigh(P)
    df = np.maximum(d, _FLOOR * d[-1])
    T = V / np.sqrt(df)
    return T, np.diag(d / df), T.T.dot(q)  # Tᵀ P T, exactly I unless floored


_WHITENED = ("osqp", "proxqp")  # first-order / proximal: their convergence needs it;
# active-set solvers (daqp, quadprog) factor P themselves and get it as is


def _eigh(P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eigenvalues (ascending) and eigenvectors of the symmetric P."""
    if _eigh_lo is not None:
        d, V = _eigh_lo(P, signature="d->dd")  # numpy's kernel, without its checks
        return d, V
    d, V = np.linalg.eigh(P)
    return d, V


_eigh_lo: Any = None
with contextlib.suppress(ImportError, AttributeError):
    from numpy.linalg import _umath_linalg

    _eigh_lo = _umath_linalg.eigh_lo


def _proxqp(
    P: np.ndarray,
    q: np.ndarray,
    C: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    settings: dict[str, Any],
) -> tuple[np.ndarray | None, str]:
    """proxqp (dense) on lo ≤ C y ≤ hi as two-sided rows.

    Called directly rather than through qpsolvers, which writes each row twice (C and
    −C, two opposite one-sided rows) and cannot set ``eps_primal_inf``.
    """
    from proxsuite import proxqp

    m, r = C.shape
    qp = proxqp.dense.QP(r, 0, m)
    for key, value in settings.items():
        if not hasattr(qp.settings, key):
            valid = sorted(a for a in dir(qp.settings) if not a.startswith("_"))
            raise ConfigurationError(f"qp_options: proxqp has no setting {key!r}; valid: {valid}")
        setattr(qp.settings, key, value)
    qp.init(P, q, None, None, C, lo, hi)
    qp.solve()
    status = qp.results.info.status
    if status == proxqp.QPSolverOutput.PROXQP_SOLVED:
        return np.array(qp.results.x), "solved"
    return None, str(status).rsplit(".", 1)[-1]


def _osqp_once(
    P: np.ndarray,
    q: np.ndarray,
    C: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    settings: dict[str, Any],
    polished: bool = False,
) -> tuple[np.ndarray | None, str]:
    """One cold OSQP solve of lo ≤ C x ≤ hi (the fallback); with ``polished``, a
    solution counts only if OSQP's polishing succeeded."""
    import osqp
    import scipy.sparse as sp

    opts = dict(settings)
    if "polish" in opts:  # OSQP >= 1.0 calls it polishing
        opts["polishing"] = opts.pop("polish")
    solver = osqp.OSQP()
    solver.setup(sp.csc_matrix(np.triu(P)), q, sp.csc_matrix(C), lo, hi, **opts)
    with contextlib.redirect_stdout(_NULL):
        res = solver.solve(raise_error=False)
    info = res.info
    if info.status_val != osqp.SolverStatus.OSQP_SOLVED:
        return None, str(info.status)
    if polished and info.status_polish != 1:
        return None, f"{info.status}, polishing failed"
    return np.array(res.x), str(info.status)


class _Null(io.TextIOBase):
    """Swallows OSQP's 'Polishing not needed' notes, which ignore verbose=False."""

    def write(self, s: str) -> int:
        return len(s)


_NULL = _Null()


class _OSQPLevel:
    """One OSQP workspace, kept between steps while the level's dimensions hold."""

    def __init__(self) -> None:
        self.shape: tuple[int, int] | None = None
        self.solver: Any = None
        self._iu: tuple[np.ndarray, np.ndarray] | None = None
        self.setups = 0

    def solve(
        self,
        P: np.ndarray,
        q: np.ndarray,
        C: np.ndarray,
        lo: np.ndarray,
        hi: np.ndarray,
        settings: dict[str, Any],
    ) -> tuple[np.ndarray | None, Any]:
        import osqp

        m, r = C.shape
        if self.shape != (m, r):
            import scipy.sparse as sp

            # dense patterns: upper triangle of P column by column, every entry of C
            cols, rows = np.tril_indices(r)  # (col, row) pairs with row <= col, csc order
            self._iu = (rows, cols)
            P_csc = sp.csc_matrix(
                (P[rows, cols], rows, np.concatenate([[0], np.cumsum(np.arange(1, r + 1))])),
                shape=(r, r),
            )
            C_csc = sp.csc_matrix(
                (C.T.ravel(), np.tile(np.arange(m), r), np.arange(0, m * r + 1, m)),
                shape=(m, r),
            )
            opts = dict(settings)
            if "polish" in opts:  # OSQP >= 1.0 calls it polishing
                opts["polishing"] = opts.pop("polish")
            self.solver = osqp.OSQP()
            self.solver.setup(P_csc, q, C_csc, lo, hi, **opts)
            self.shape = (m, r)
            self.setups += 1
        else:
            rows, cols = self._iu  # type: ignore[misc]
            self.solver.update(q=q, l=lo, u=hi, Px=P[rows, cols], Ax=C.T.ravel())
        with contextlib.redirect_stdout(_NULL):
            res = self.solver.solve(raise_error=False)
        status = res.info.status_val
        if status == osqp.SolverStatus.OSQP_SOLVED:
            return np.array(res.x), res.info
        return None, res.info


class HierarchicalQP:
    """The QP engine of a ``Stack(solver="qp")``."""

    def __init__(self, stack: Stack) -> None:
        self.stack = stack
        self._ws: dict[int, _OSQPLevel] = {}
        opts = dict(DEFAULT_OPTIONS.get(stack.qp_solver, {}))
        opts.update(stack.qp_options)
        self.options = opts
        self.use_workspace = stack.qp_solver == "osqp" and stack.osqp_workspace
        self.fallbacks = 0  # OSQP solves that needed the fallback (module doc)

    # ---------------------------------------------------------------- pieces
    def _level_data(
        self,
        k: int,
        A: np.ndarray,
        b: np.ndarray,
        damping: float,
        Z: np.ndarray | None,
        v: np.ndarray,
        bounds: tuple[np.ndarray, np.ndarray] | None,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, np.ndarray | None]:
        """(P, q, lo, hi) of level k, with lo ≤ Z w ≤ hi (None: no limits)."""
        r = A.shape[1]
        P = A.T @ A
        P.flat[:: r + 1] += damping * damping + _REG
        q = -(A.T @ b)
        if bounds is None:
            return P, q, None, None
        lb, ub = bounds
        lo = lb - v
        hi = ub - v
        if k > 0:
            # keep w = 0 feasible despite the solver's tolerance above, and snap the
            # slack of bounds the levels above left (nearly) active to exactly 0: a
            # residue of ~1e-7 makes a degenerate vertex OSQP does not converge on
            lo[lo > -_SNAP] = 0.0
            hi[hi < _SNAP] = 0.0
        return P, q, lo, hi

    @staticmethod
    def _problem(
        P: np.ndarray,
        q: np.ndarray,
        C: np.ndarray | None,
        lo: np.ndarray | None,
        hi: np.ndarray | None,
    ) -> Any:
        """qpsolvers.Problem of min ½xᵀPx + qᵀx s.t. lo ≤ C x ≤ hi (C None: a box on x)."""
        import qpsolvers

        if lo is None or hi is None:
            return qpsolvers.Problem(P, q)
        if C is None:
            return qpsolvers.Problem(P, q, lb=lo, ub=hi)
        if C.shape[0] == 0:
            return qpsolvers.Problem(P, q)
        G = np.vstack([C, -C])
        h = np.concatenate([hi, -lo])
        return qpsolvers.Problem(P, q, G=G, h=h)

    def _solve_level(
        self,
        k: int,
        P: np.ndarray,
        q: np.ndarray,
        C: np.ndarray | None,
        lo: np.ndarray | None,
        hi: np.ndarray | None,
    ) -> np.ndarray:
        """w* of level k (lo ≤ C w ≤ hi, C None: a box on w); OSQP and proxqp solve
        it in the whitened y (module doc)."""
        r = P.shape[0]
        name = self.stack.qp_solver
        white = name in _WHITENED
        T, Py, qy = _whiten(P, q) if white else (P, P, q)  # (T unused unwhitened)
        if lo is None or hi is None or (C is not None and C.shape[0] == 0):
            # no constraint: a box at ±1e10 keeps OSQP's A non-empty
            Cw, lw, uw = np.eye(r), np.full(r, -_BIG), np.full(r, _BIG)
        else:
            Cw, lw, uw = (np.eye(r) if C is None else C), lo, hi
        Cy = Cw.dot(T) if white else Cw
        x: np.ndarray | None = None
        if name == "osqp":
            y, status = self._osqp(k, Py, qy, Cy, lw, uw, self.options)
            if y is None and not self._is_infeasible(status):
                # the explicit fallback (module doc), two cold starts: the whitened QP
                # with a fixed rho = 1 (the adaptive rho stalls on a few vertices), then
                # the QP in w, taken only if OSQP's polishing succeeded (an exact
                # active-set solution; unpolished, ADMM's answer in w may be far off)
                self.fallbacks += 1
                y, status = _osqp_once(Py, qy, Cy, lw, uw, {**self.options, **OSQP_FALLBACK})
                if y is None:
                    x, status = _osqp_once(P, q, Cw, lw, uw, self.options, polished=True)
        elif name == "proxqp":
            y, status = _proxqp(Py, qy, Cy, lw, uw, self.options)
        else:  # the level as build_qp gives it (a box on w as lb/ub at the top)
            y, status = self._qpsolvers(P, q, C, lo, hi, self.options)
        if y is not None:
            x = T.dot(y) if white else y
        if x is None:
            cls = InfeasibleError if self._is_infeasible(status) else SolverError
            raise cls(
                f"{name} failed on level {k} ({self.stack.levels[k].name!r}): {status}",
                problem=self._problem(P, q, C, lo, hi),
                level=k,
            )
        return x

    @staticmethod
    def _is_infeasible(status: str) -> bool:
        return "infeasible" in status.lower()

    def _osqp(
        self,
        k: int,
        P: np.ndarray,
        q: np.ndarray,
        C: np.ndarray,
        lo: np.ndarray,
        hi: np.ndarray,
        settings: dict[str, Any],
    ) -> tuple[np.ndarray | None, str]:
        """OSQP on lo ≤ C y ≤ hi: the level's workspace, or qpsolvers (one-shot)."""
        if self.use_workspace and settings is self.options:
            ws = self._ws.get(k)
            if ws is None:
                ws = self._ws[k] = _OSQPLevel()
            x, info = ws.solve(P, q, C, lo, hi, settings)
            if x is None:
                ws.shape = None  # start afresh next time, not from a failed iterate
            return x, str(info.status)
        return self._qpsolvers(P, q, C, lo, hi, settings)

    def _qpsolvers(
        self,
        P: np.ndarray,
        q: np.ndarray,
        C: np.ndarray | None,
        lo: np.ndarray | None,
        hi: np.ndarray | None,
        settings: dict[str, Any],
    ) -> tuple[np.ndarray | None, str]:
        import qpsolvers

        problem = self._problem(P, q, C, lo, hi)
        name = self.stack.qp_solver
        if name == "osqp":  # OSQP wants csc matrices
            import scipy.sparse as sp

            problem.P = sp.csc_matrix(problem.P)
            if problem.G is not None:
                problem.G = sp.csc_matrix(problem.G)
        with contextlib.redirect_stdout(_NULL), warnings.catch_warnings():
            warnings.simplefilter("ignore")  # qpsolvers warns of a status we report
            sol = qpsolvers.solve_problem(problem, solver=name, **settings)
        if not sol.found or sol.x is None:
            info = sol.extras.get("info") if isinstance(sol.extras, dict) else None
            return None, str(getattr(info, "status", "no solution found"))
        return np.asarray(sol.x, dtype=float), "solved"

    # -------------------------------------------------------------- drivers
    def _run(self, state: State, dt: float, stop: int | None) -> Any:
        from sparedof.resolve.stack import LevelReport

        st = self.stack
        q = state.q
        n = q.shape[0]
        bounds = st._bounds(q, dt)
        v = np.zeros(n)
        Z: np.ndarray | None = None
        report = []
        for k, level in enumerate(st.levels):
            r_free = n if Z is None else Z.shape[1]
            if r_free == 0:
                if stop == k:
                    raise SolverError(f"level {k} has no free space left: it has no QP", level=k)
                report.append(st._empty_report(level, n, v))
                continue
            A, b, U, s, Vt, rank, nulls = st._level_step(level, state, Z, v)
            if rank < min(A.shape):  # the same truncation as pinv: drop σ below tolerance
                A = (U[:, :rank] * s[:rank]) @ Vt[:rank]
            P, qv, lo, hi = self._level_data(k, A, b, level.damping, Z, v, bounds)
            C: np.ndarray | None = Z
            F: np.ndarray | None = None  # basis of the unfrozen part of the free space
            if k > 0 and Z is not None and lo is not None and hi is not None:
                frozen = (lo == 0.0) | (hi == 0.0)
                if frozen.any():
                    # joints the levels above drove onto a bound stay there (as in SNS):
                    # an equality instead of a degenerate vertex of active inequalities
                    _, sc, Vc = np.linalg.svd(Z[frozen], full_matrices=True)
                    F = Vc[rank_of(sc, 1e-9, 1e-12) :].T
                    keep = ~frozen
                    P, qv = F.T @ P @ F, F.T @ qv
                    C, lo, hi = Z[keep] @ F, lo[keep], hi[keep]
            if stop == k:
                return self._problem(P, qv, C if k > 0 else None, lo, hi)
            how = st.qp_solver
            w = None
            if F is not None and F.shape[1] == 0:
                w, how = np.zeros(r_free), "frozen"
            elif st.qp_shortcut and F is None:
                # the unconstrained optimum, exact from the SVD; if it satisfies the
                # limits it is the QP's optimum too (convex problem)
                w0 = damped_solve(U, s, Vt, rank, b, level.damping)
                if lo is None or hi is None:
                    w, how = w0, "unconstrained"
                else:
                    Zw = w0 if Z is None else Z @ w0
                    if np.all(Zw >= lo) and np.all(Zw <= hi):
                        w, how = w0, "unconstrained"
            if w is None:
                y = self._solve_level(k, P, qv, C if k > 0 else None, lo, hi)
                w = y if F is None else F @ y
            v = v + (w if Z is None else Z @ w)
            Z = st._free_space(Z, Vt, rank, nulls)
            report.append(LevelReport(level.name, rank, s, Z, v, nulls is not None, how))
        st.report = report
        st.saturation = 1.0
        return v

    def solve(self, state: State, dt: float) -> np.ndarray:
        """The joint velocity of the whole hierarchy, rad/s."""
        out: np.ndarray = self._run(state, dt, None)
        return out

    def build(self, state: State, dt: float, level: int) -> Any:
        """The ``qpsolvers.Problem`` of ``level``, after solving the levels above."""
        return self._run(state, dt, level)
