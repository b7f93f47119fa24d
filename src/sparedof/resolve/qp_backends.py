"""The QP solvers behind the hierarchical QP: one level's problem in, w* out.

Each level is min ½xᵀPx + qᵀx s.t. lo ≤ C x ≤ hi (C None: a box on x).

**Whitening.** OSQP and proxqp see the level in the variable y, x = T y, where the
Hessian Tᵀ P T is I (T = V diag(d)^{-1/2} from the eigenpairs of P, d floored at
1e-8 of the largest): the same optimum. P = AᵀA + λ²I of a low-rank level (a posture
row in the 4-dim free space of a position task, λ = 1e-3) has condition σ²/λ² ~ 1e5:
its QP is nearly an LP whose optimum sits on the limits, where ADMM stalls or stops
far from the optimum along the flat directions. Active-set solvers (daqp, quadprog)
factor P themselves and get the level as is. Evidence: docs/notes/qp.md.

``qp_solver="osqp"`` with a workspace keeps one ``osqp.OSQP`` per level (dense
matrices, fixed sparsity) and updates it between steps (warm start); otherwise each
solve goes through ``qpsolvers.solve_problem``. OSQP runs with eps_abs = eps_rel =
1e-7 and solution polishing (exact active-set answers to ~1e-9).
**OSQP fallback** (explicit, counted in ``LevelSolver.fallbacks``): when OSQP stops
short of a solution, the level is solved once more from a cold start with rho = 1
fixed (``OSQP_FALLBACK``), and if that fails too, unwhitened, where the result counts
only if OSQP's polishing succeeded; a top level (a box on w) that OSQP solved to its
eps but could not polish is then solved exactly by bounded-variable least squares
(``box_qp``). If all fail, ``SolverError`` is raised with
the problem; the user's settings (max_iter, eps) hold in every attempt.
proxqp is called directly (dense, two-sided rows l ≤ C y ≤ u) with eps_abs = 1e-10
and its primal-infeasibility test off (``eps_primal_inf=0``): every level is
feasible by construction. Other solvers go through qpsolvers.
"""

from __future__ import annotations

import contextlib
import io
import warnings
from typing import Any

import numpy as np

from sparedof.errors import ConfigurationError, InfeasibleError, SolverError, SolverNotFound

_BIG = 1e10  # an inactive bound, rad/s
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
    # a false alarm (proxqp's test fires even at eps_primal_inf 1e-12 on these levels);
    # 0 turns it off: a solve that cannot finish still fails, at max_iter
    "proxqp": {"eps_abs": 1e-10, "eps_rel": 0.0, "eps_primal_inf": 0.0},
}
_WHITENED = ("osqp", "proxqp")  # first-order / proximal: their convergence needs it


def check_solver(name: str) -> None:
    """Raise SolverNotFound (listing ``qpsolvers.available_solvers``) for an unknown name."""
    import qpsolvers

    if name not in qpsolvers.available_solvers:
        raise SolverNotFound(str(name), qpsolvers.available_solvers, context="qpsolvers")


def problem(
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


def whiten(P: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(T, Tᵀ P T, Tᵀ q) with x = T y and Tᵀ P T ≈ I (module doc)."""
    d, V = eigh(P)
    df = np.maximum(d, _FLOOR * d[-1])
    T = V / np.sqrt(df)
    return T, np.diag(d / df), T.T.dot(q)  # Tᵀ P T, exactly I unless floored


def eigh(P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eigenvalues (ascending) and eigenvectors of the symmetric P (LAPACK syevd, lower
    triangle, as ``numpy.linalg.eigh`` without its checks)."""
    from scipy.linalg.lapack import dsyevd

    d, V, info = dsyevd(P, compute_v=1, lower=1)
    if info != 0:
        d, V = np.linalg.eigh(P)
        return d, V
    return d, np.ascontiguousarray(V)


class _Null(io.TextIOBase):
    """Swallows OSQP's 'Polishing not needed' notes, which ignore verbose=False."""

    def write(self, s: str) -> int:
        return len(s)


_NULL = _Null()


def _osqp_options(settings: dict[str, Any]) -> dict[str, Any]:
    opts = dict(settings)
    if "polish" in opts:  # OSQP >= 1.0 calls it polishing
        opts["polishing"] = opts.pop("polish")
    return opts


def proxqp_solve(
    P: np.ndarray,
    q: np.ndarray,
    C: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    settings: dict[str, Any],
) -> tuple[np.ndarray | None, str]:
    """proxqp (dense) on lo ≤ C y ≤ hi as two-sided rows (qpsolvers writes each row
    twice, C and −C, and cannot set ``eps_primal_inf``).

    Raises:
        ConfigurationError: a setting proxqp does not have (the valid ones listed).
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


def osqp_once(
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

    solver = osqp.OSQP()
    solver.setup(sp.csc_matrix(np.triu(P)), q, sp.csc_matrix(C), lo, hi, **_osqp_options(settings))
    with contextlib.redirect_stdout(_NULL):
        res = solver.solve(raise_error=False)
    info = res.info
    if info.status_val != osqp.SolverStatus.OSQP_SOLVED:
        return None, str(info.status)
    if polished and info.status_polish != 1:
        return None, f"{info.status}, polishing failed"
    return np.array(res.x), str(info.status)


class OSQPWorkspace:
    """One OSQP workspace, kept between steps while the level's dimensions hold."""

    def __init__(self) -> None:
        self.shape: tuple[int, int] | None = None
        self.solver: Any = None
        self._iu: tuple[np.ndarray, np.ndarray] | None = None
        self.setups = 0

    def _setup(self, P: np.ndarray, q: np.ndarray, C: np.ndarray, lo: np.ndarray,
               hi: np.ndarray, settings: dict[str, Any]) -> None:  # fmt: skip
        import osqp
        import scipy.sparse as sp

        m, r = C.shape
        # dense patterns: upper triangle of P column by column, every entry of C
        cols, rows = np.tril_indices(r)  # (col, row) pairs with row <= col, csc order
        self._iu = (rows, cols)
        P_csc = sp.csc_matrix(
            (P[rows, cols], rows, np.concatenate([[0], np.cumsum(np.arange(1, r + 1))])),
            shape=(r, r),
        )
        C_csc = sp.csc_matrix(
            (C.T.ravel(), np.tile(np.arange(m), r), np.arange(0, m * r + 1, m)), shape=(m, r)
        )
        self.solver = osqp.OSQP()
        self.solver.setup(P_csc, q, C_csc, lo, hi, **_osqp_options(settings))
        self.shape = (m, r)
        self.setups += 1

    def solve(
        self,
        P: np.ndarray,
        q: np.ndarray,
        C: np.ndarray,
        lo: np.ndarray,
        hi: np.ndarray,
        settings: dict[str, Any],
    ) -> tuple[np.ndarray | None, str]:
        """(x, status) of the level, warm-started from the last solve (x None: failed;
        the next solve then starts afresh)."""
        import osqp

        if self.shape != C.shape:
            self._setup(P, q, C, lo, hi, settings)
        else:
            rows, cols = self._iu  # type: ignore[misc]
            self.solver.update(q=q, l=lo, u=hi, Px=P[rows, cols], Ax=C.T.ravel())
        with contextlib.redirect_stdout(_NULL):
            res = self.solver.solve(raise_error=False)
        if res.info.status_val == osqp.SolverStatus.OSQP_SOLVED:
            return np.array(res.x), str(res.info.status)
        self.shape = None  # start afresh next time, not from a failed iterate
        return None, str(res.info.status)


def qpsolvers_solve(
    name: str,
    P: np.ndarray,
    q: np.ndarray,
    C: np.ndarray | None,
    lo: np.ndarray | None,
    hi: np.ndarray | None,
    settings: dict[str, Any],
) -> tuple[np.ndarray | None, str]:
    """The level through ``qpsolvers.solve_problem`` with solver ``name``."""
    import qpsolvers

    prob = problem(P, q, C, lo, hi)
    if name == "osqp":  # OSQP wants csc matrices
        import scipy.sparse as sp

        prob.P = sp.csc_matrix(prob.P)
        if prob.G is not None:
            prob.G = sp.csc_matrix(prob.G)
    with contextlib.redirect_stdout(_NULL), warnings.catch_warnings():
        warnings.simplefilter("ignore")  # qpsolvers warns of a status we report
        sol = qpsolvers.solve_problem(prob, solver=name, **settings)
    if not sol.found or sol.x is None:
        info = sol.extras.get("info") if isinstance(sol.extras, dict) else None
        return None, str(getattr(info, "status", "no solution found"))
    return np.asarray(sol.x, dtype=float), "solved"


def box_qp(
    P: np.ndarray, q: np.ndarray, lo: np.ndarray, hi: np.ndarray, max_iter: int | None = None
) -> tuple[np.ndarray | None, str]:
    """min ½xᵀPx + qᵀx s.t. lo ≤ x ≤ hi, exactly, by bounded-variable least squares
    (scipy's BVLS active set, at most ``max_iter`` iterations) on ‖Lᵀx + L⁻¹q‖² with
    P = L Lᵀ (P positive definite)."""
    from scipy.linalg import cho_factor, solve_triangular
    from scipy.optimize import lsq_linear

    try:
        L, _ = cho_factor(P, lower=True)
    except np.linalg.LinAlgError:
        return None, "box fallback: P is not positive definite"
    L = np.tril(L)
    rhs = -solve_triangular(L, q, lower=True)
    res = lsq_linear(L.T, rhs, bounds=(lo, hi), method="bvls", tol=1e-12, max_iter=max_iter)
    if not res.success:
        return None, f"box fallback: {res.message}"
    return np.asarray(res.x, dtype=float), "solved (box fallback)"


def is_infeasible(status: str) -> bool:
    return "infeasible" in status.lower()


class LevelSolver:
    """Solves one level's QP with the named solver (whitened for OSQP and proxqp).

    Args:
        name: a qpsolvers solver name.
        options: the solver's settings (merged over ``DEFAULT_OPTIONS``).
        workspace: with ``name="osqp"``, one warm OSQP workspace per level.
    """

    def __init__(self, name: str, options: dict[str, Any], workspace: bool) -> None:
        self.name = name
        opts = dict(DEFAULT_OPTIONS.get(name, {}))
        opts.update(options)
        self.options = opts
        self.use_workspace = name == "osqp" and workspace
        self._ws: dict[int, OSQPWorkspace] = {}
        self.fallbacks = 0  # OSQP solves that needed the fallback (module doc)

    def solve(
        self,
        k: int,
        level_name: str,
        P: np.ndarray,
        q: np.ndarray,
        C: np.ndarray | None,
        lo: np.ndarray | None,
        hi: np.ndarray | None,
    ) -> np.ndarray:
        """x* of level k (lo ≤ C x ≤ hi, C None: a box on x).

        Raises:
            InfeasibleError | SolverError: the solver found no solution (with
                ``.problem`` and ``.level``).
        """
        r = P.shape[0]
        name = self.name
        white = name in _WHITENED
        T, Py, qy = whiten(P, q) if white else (P, P, q)  # (T unused unwhitened)
        if lo is None or hi is None or (C is not None and C.shape[0] == 0):
            # no constraint: a box at ±1e10 keeps OSQP's A non-empty
            Cw, lw, uw = np.eye(r), np.full(r, -_BIG), np.full(r, _BIG)
        else:
            Cw, lw, uw = (np.eye(r) if C is None else C), lo, hi
        Cy = Cw.dot(T) if white else Cw
        x: np.ndarray | None = None
        if name == "osqp":
            y, status = self._osqp(k, Py, qy, Cy, lw, uw)
            if y is None and not is_infeasible(status):
                # the explicit fallback (module doc): whitened with rho = 1 fixed, then
                # unwhitened, taken only if polished (an exact active-set solution)
                self.fallbacks += 1
                y, status = osqp_once(Py, qy, Cy, lw, uw, {**self.options, **OSQP_FALLBACK})
                if y is None:
                    x, status = osqp_once(P, q, Cw, lw, uw, self.options, polished=True)
                if x is None and y is None and C is None and status.endswith("polishing failed"):
                    # a top level OSQP solved only to eps: its exact active set (BVLS)
                    x, status = box_qp(P, q, lw, uw, self.options.get("max_iter"))
        elif name == "proxqp":
            y, status = proxqp_solve(Py, qy, Cy, lw, uw, self.options)
        else:  # the level as build_qp gives it (a box on w as lb/ub at the top)
            y, status = qpsolvers_solve(name, P, q, C, lo, hi, self.options)
        if y is not None:
            x = T.dot(y) if white else y
        if x is None:
            cls = InfeasibleError if is_infeasible(status) else SolverError
            raise cls(
                f"{name} failed on level {k} ({level_name!r}): {status}",
                problem=problem(P, q, C, lo, hi),
                level=k,
            )
        return x

    def _osqp(
        self, k: int, P: np.ndarray, q: np.ndarray, C: np.ndarray, lo: np.ndarray, hi: np.ndarray
    ) -> tuple[np.ndarray | None, str]:
        """OSQP on lo ≤ C y ≤ hi: the level's workspace, or qpsolvers (one-shot)."""
        if self.use_workspace:
            ws = self._ws.get(k)
            if ws is None:
                ws = self._ws[k] = OSQPWorkspace()
            return ws.solve(P, q, C, lo, hi, self.options)
        return qpsolvers_solve("osqp", P, q, C, lo, hi, self.options)
