"""The priority stack: levels of tasks, resolved by null-space projection or by a
hierarchical QP.

Level k acts only in the free space Z_{k-1} left by the levels above (Z_0 = I):

- pinv: v_k = v_{k-1} + Z_{k-1} (J_k Z_{k-1})⁺_λ (K_k e_k − J_k v_{k-1});
- qp: v_k = v_{k-1} + Z_{k-1} w*, w* = argmin ‖J_k Z_{k-1} w − r_k‖² + λ²‖w‖²
  subject to the joint limits on v (hard inequalities).

After a level whose tasks report a null space N (adaptive tasks), the free space is
span(Z_{k-1}) ∩ span(N); after a model level it is Z_{k-1}·null(J_k Z_{k-1}), from
the same SVD that gives the level's rank, singular values and (pinv) its step.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from typing import Any, NamedTuple

import numpy as np

from sparedof.errors import ConfigurationError, NonFiniteError, ShapeError, SolverNotFound
from sparedof.resolve.free_space import (
    empty_basis,
    intersect,
    null_from_svd,
    rank_of,
    svd_full,
    svd_thin,
)
from sparedof.resolve.pinv import damped_solve, saturate
from sparedof.tasks.base import State, Task, check_positive
from sparedof.tasks.joint_limits import JointLimits, as_limits

SOLVERS = ("pinv", "qp")
_ONE = np.ones((1, 1))
_ONE.flags.writeable = False
_NO_SV = np.zeros(0)  # the singular values of a level with no room
_NO_SV.flags.writeable = False
_UNIT: dict[int, tuple[np.ndarray, np.ndarray]] = {}


def _unit_svd(k: int) -> tuple[np.ndarray, np.ndarray]:
    """(σ = ones(k), Vt = I_k), read-only, shared: the SVD factors of an orthonormal basis."""
    out = _UNIT.get(k)
    if out is None:
        s1, I = np.ones(k), np.eye(k)
        s1.flags.writeable = False
        I.flags.writeable = False
        out = _UNIT[k] = (s1, I)
    return out


class Level:
    """One priority level: several tasks with weights, stacked (rows scaled by √w).

    Args:
        tasks: the tasks of the level.
        weights: one weight > 0 per task (default: each task's ``weight``).
        name: name of the level in reports (default: the task names joined by '+').
    """

    def __init__(
        self,
        tasks: Sequence[Task],
        weights: Sequence[float] | None = None,
        name: str | None = None,
    ) -> None:
        tasks = list(tasks)
        if not tasks:
            raise ConfigurationError("a Level needs at least one task")
        for t in tasks:
            if not isinstance(t, Task):
                raise ConfigurationError(f"Level: expected Task objects, got {t!r}")
        if weights is None:
            w = [t.weight for t in tasks]
        else:
            w = [check_positive("Level: weight", x) for x in weights]
            if len(w) != len(tasks):
                raise ConfigurationError(
                    f"Level: {len(tasks)} tasks but {len(w)} weights; give one weight per task"
                )
        self.tasks: tuple[Task, ...] = tuple(tasks)
        self.weights: tuple[float, ...] = tuple(w)
        self._sqrt_w = tuple(float(np.sqrt(x)) for x in w)
        self.name = name or "+".join(t.name for t in tasks)
        # damping of the stacked problem: the largest of the (weighted) task dampings
        self.damping = max(s * t.damping for s, t in zip(self._sqrt_w, self.tasks, strict=True))
        self._J: np.ndarray | None = None
        self._r: np.ndarray | None = None
        # a lone unweighted selection task (a posture): J v and J z are v[S] and z[S]
        sel = tasks[0].selection if len(tasks) == 1 and self._sqrt_w[0] == 1.0 else None
        self._sel: tuple[int, ...] | None = sel
        self._sel_idx = None if sel is None else np.array(sel, dtype=np.intp)
        self._sel_range = sel is not None and sel == tuple(range(len(sel)))

    def assemble(self, state: State) -> tuple[np.ndarray, np.ndarray, list[np.ndarray] | None]:
        """Stacked (J, r = √w K e, null spaces N of the adaptive tasks or None).

        J and r are reused buffers (reallocated only if the row count changes).
        """
        n = state.q.shape[0]
        if len(self.tasks) == 1:
            t = self.tasks[0]
            J = t.jacobian(state)
            if type(J) is not np.ndarray or J.dtype != np.float64:  # no numpy call when it is
                J = np.asarray(J, dtype=float)
            e = t.error(state)
            if type(e) is not np.ndarray or e.dtype != np.float64:
                e = np.asarray(e, dtype=float)
            sh = J.shape
            if len(sh) != 2 or sh[1] != n or e.shape != (sh[0],):
                _check_task(t, J, e, n)
            s = self._sqrt_w[0]
            r = e * (s * t.gain)  # a new array: e may be the task's own buffer
            if s != 1.0:
                J = J * s
            N = t.null_space(state)
            return J, r, None if N is None else [N]
        blocks = []
        nulls: list[np.ndarray] = []
        for t in self.tasks:
            J = np.asarray(t.jacobian(state), dtype=float)
            e = np.asarray(t.error(state), dtype=float)
            _check_task(t, J, e, n)
            blocks.append((J, e, t))
            N = t.null_space(state)
            if N is not None:
                nulls.append(N)
        m = sum(b[0].shape[0] for b in blocks)
        Jb, rb = self._J, self._r
        if Jb is None or rb is None or Jb.shape != (m, n):
            Jb, rb = np.zeros((m, n)), np.zeros(m)
            self._J, self._r = Jb, rb
        i = 0
        for (J, e, t), s in zip(blocks, self._sqrt_w, strict=True):
            k = J.shape[0]
            np.multiply(J, s, out=Jb[i : i + k])
            np.multiply(e, s * t.gain, out=rb[i : i + k])
            i += k
        if nulls and len(nulls) < len(self.tasks):
            # mixed level: the model tasks' own null space joins the intersection
            model_rows = np.vstack(
                [
                    J * s
                    for (J, _, t), s in zip(blocks, self._sqrt_w, strict=True)
                    if t.null_space(state) is None
                ]
            )
            _, sv, Vt = np.linalg.svd(model_rows, full_matrices=True)
            nulls.append(Vt[rank_of(sv, 1e-6, 1e-9) :].T)
        return Jb, rb, nulls or None

    def __repr__(self) -> str:
        return f"Level({[t.name for t in self.tasks]}, weights={list(self.weights)})"


def _check_task(t: Task, J: np.ndarray, e: np.ndarray, n: int) -> None:
    if J.ndim != 2 or J.shape[1] != n:
        raise ShapeError(f"task {t.name!r}: jacobian", f"(m, {n})", J.shape)
    if e.shape != (J.shape[0],):
        raise ShapeError(f"task {t.name!r}: error", f"({J.shape[0]},)", e.shape)


class LevelReport(NamedTuple):
    """What one level did in the last solve.

    Attributes:
        name: level name.
        rank: rank of J_k Z_{k-1} (singular values above the tolerance).
        singular_values: singular values of J_k Z_{k-1}, descending.
        free_space: Z_k, the (n, r_k) orthonormal basis left to the levels below.
        velocity: v_k, the joint velocity after this level, rad/s.
        adaptive: True if the free space came from the tasks' own null spaces.
        solved_by: ``"pinv"``, ``"unconstrained"`` (qp: the unconstrained optimum was
            feasible, no solver call), the QP solver's name, or ``"none"`` (no room).
    """

    name: str
    rank: int
    singular_values: np.ndarray
    free_space: np.ndarray
    velocity: np.ndarray
    adaptive: bool
    solved_by: str = "pinv"

    @property
    def projector(self) -> np.ndarray:
        """Z_k Z_kᵀ, the orthogonal projector onto the free space, (n, n)."""
        return self.free_space @ self.free_space.T


class Stack:
    """An ordered list of priority levels and a resolution method.

    Args:
        levels: tasks or :class:`Level` objects, highest priority first.
        limits: a JointLimits or a list of them (hard constraints in qp; avoidance
            task plus saturation in pinv).
        solver: ``"pinv"`` or ``"qp"``.
        qp_solver: any installed qpsolvers solver name (``"osqp"`` by default).
        rtol: rank tolerance relative to σ_max.
        atol: absolute rank tolerance, task units per rad.
        osqp_workspace: with ``qp_solver="osqp"``, keep one OSQP workspace per level
            and update it between steps instead of going through qpsolvers' per-call
            setup. ``build_qp`` returns the same problem either way.
        qp_shortcut: in qp, take a level's unconstrained optimum (exact, from its SVD)
            without calling the solver when it already satisfies the limits.
        avoidance_level: pinv only: where the limit-avoidance task goes. None (default)
            puts it below every level; k puts it just above user level k (e.g. 1: below
            the primary task, above a full posture that would leave it no room).
        intersect_deg: a direction of span(Z_{k-1}) belongs to span(Z_{k-1}) ∩ span(N)
            when its principal angle to span(N) is below this, deg (default 0.081°,
            cos θ > 1 − 1e-6). Detected null spaces are estimates: a cascade of
            adaptive tasks may need a few degrees.
        qp_options: extra keyword arguments for the QP solver.
    """

    def __init__(
        self,
        levels: Sequence[Task | Level],
        limits: JointLimits | Sequence[JointLimits] | None = None,
        solver: str = "pinv",
        qp_solver: str = "osqp",
        *,
        rtol: float = 1e-6,
        atol: float = 1e-9,
        osqp_workspace: bool = True,
        qp_shortcut: bool = True,
        avoidance_level: int | None = None,
        intersect_deg: float = 0.081,
        qp_options: dict[str, Any] | None = None,
    ) -> None:
        if solver not in SOLVERS:
            raise SolverNotFound(str(solver), SOLVERS, context="Stack(solver=...)")
        if isinstance(levels, (Task, Level)) or not isinstance(levels, Iterable):
            raise ConfigurationError(
                f"Stack: expected a sequence of Task or Level, got {type(levels).__name__}"
            )
        items = list(levels)
        if not items:
            raise ConfigurationError("a Stack needs at least one level")
        self.levels: list[Level] = []
        for item in items:
            if isinstance(item, Level):
                self.levels.append(item)
            elif isinstance(item, Task):
                self.levels.append(Level([item]))
            else:
                raise ConfigurationError(f"Stack: expected Task or Level, got {item!r}")
        names = [t.name for lv in self.levels for t in lv.tasks]
        dup = sorted({x for x in names if names.count(x) > 1})
        if dup:
            raise ConfigurationError(f"Stack: task names must be unique, repeated: {dup}")
        self.limits = as_limits(limits)
        self.solver = solver
        self.qp_solver = qp_solver
        if solver == "qp":
            from sparedof.resolve.qp import check_solver

            check_solver(qp_solver)
        self.rtol = check_positive("rtol", rtol, allow_zero=True)
        self.atol = check_positive("atol", atol, allow_zero=True)
        self.osqp_workspace = bool(osqp_workspace)
        self.qp_shortcut = bool(qp_shortcut)
        if avoidance_level is not None and not 0 <= avoidance_level <= len(self.levels):
            raise ConfigurationError(
                f"avoidance_level must be in 0..{len(self.levels)} or None, got {avoidance_level}"
            )
        self.avoidance_level = avoidance_level
        ang = check_positive("intersect_deg", intersect_deg)
        if ang >= 90.0:
            raise ConfigurationError(f"intersect_deg must be in (0, 90), got {intersect_deg}")
        self.intersect_deg = ang
        self._cos_tol = 1.0 - math.cos(math.radians(ang))
        self.qp_options = dict(qp_options or {})
        self._avoid = (
            Level([lim.avoidance for lim in self.limits], name="limits") if self.limits else None
        )
        # joint count: from the limits, else fixed by the first state seen
        self._n = self.limits[0].n if self.limits else 0
        self._pinv_levels = list(self.levels)
        if self._avoid is not None:
            at = len(self.levels) if avoidance_level is None else avoidance_level
            self._pinv_levels.insert(at, self._avoid)
        # tasks that read the stack's command (a JointGuard), and levels that may be idle
        self._command_readers = [t for t in self.tasks if callable(getattr(t, "commanded", None))]
        self._may_idle = {id(lv) for lv in self.levels if all(hasattr(t, "idle") for t in lv.tasks)}
        self.report: list[LevelReport] = []
        self.saturation = 1.0
        self._vmax: list[float] | None = None
        self._last: tuple[float, bytes] | None = None
        self._qp: Any = None  # sparedof.resolve.qp.HierarchicalQP, built on first use

    @property
    def qp_fallbacks(self) -> int:
        """OSQP level solves so far that needed the explicit fallback (see resolve/qp.py);
        0 for pinv or before the first QP solve."""
        return 0 if self._qp is None else int(self._qp.fallbacks)

    @property
    def tasks(self) -> list[Task]:
        """Every task of the stack, highest priority first (limits not included)."""
        return [t for lv in self.levels for t in lv.tasks]

    def task(self, name: str) -> Task:
        """The task of that name; NameNotFound lists the names."""
        from sparedof.errors import NameNotFound

        for t in self.tasks:
            if t.name == name:
                return t
        raise NameNotFound(name, [t.name for t in self.tasks], context="this stack")

    # ----------------------------------------------------------------- solve
    def observe(self, state: State) -> None:
        """Let every task observe ``state`` once (a repeated state is not observed twice)."""
        q = state.q
        # validate before any task observes: bad input changes no estimator
        if not isinstance(q, np.ndarray) or q.ndim != 1 or (self._n and q.shape[0] != self._n):
            raise ShapeError("state.q", f"({self._n or 'n'},)", np.shape(q))
        if not math.isfinite(sum(q.tolist())) or not math.isfinite(state.t):  # n is small
            raise NonFiniteError(f"state holds non-finite values: t = {state.t}, q = {q.tolist()}")
        key = (float(state.t), q.tobytes())
        if key == self._last:
            return
        for lv in self.levels:
            for t in lv.tasks:
                t.observe(state)
        self._last = key
        self._n = q.shape[0]

    def _bounds(self, q: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray] | None:
        if not self.limits:
            return None
        lb, ub = self.limits[0].bounds(q, dt)
        if len(self.limits) == 1:
            return lb, ub
        lb, ub = lb.copy(), ub.copy()
        for lim in self.limits[1:]:
            lo, hi = lim.bounds(q, dt)
            np.maximum(lb, lo, out=lb)
            np.minimum(ub, hi, out=ub)
        np.minimum(lb, ub, out=lb)  # conflicting limit sets: keep the QP feasible
        return lb, ub

    def solve(self, state: State, dt: float) -> np.ndarray:
        """Joint velocity command for this control step, (n,), rad/s | m/s."""
        if not (isinstance(dt, float) and 0.0 < dt < math.inf):
            dt = check_positive("dt", dt)
        self.observe(state)
        pinv = self.solver == "pinv"
        v = self._solve_pinv(state) if pinv else self._qp_engine().solve(state, dt)
        if not math.isfinite(sum(v.tolist())):  # NaN or inf: a task gave a non-finite error
            bad = [
                t.name
                for t in self.tasks
                if not (np.isfinite(t.error(state)).all() and np.isfinite(t.jacobian(state)).all())
            ]
            raise NonFiniteError(
                f"non-finite joint velocity {v.tolist()}: tasks {bad} gave a non-finite "
                "error or Jacobian"
            )
        for reader in self._command_readers:
            reader.commanded(v)  # type: ignore[attr-defined]
        return v

    def _level_step(
        self, level: Level, state: State, Z: np.ndarray | None, v: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, int, Any]:
        """(A = J Z, b = r − J v, U, s, Vt, rank, nulls) of one level."""
        J, r, nulls = level.assemble(state)
        sel = level._sel
        if Z is not None and sel is not None:  # a selection task (a posture) below the top
            if level._sel_range and len(sel) == Z.shape[0]:
                # J = I: A = Z, whose columns are orthonormal (every free space is), so
                # its SVD is U = Z, σ = 1, V = I without LAPACK (a 56×53 SVD is ~150 µs)
                k = Z.shape[1]
                G = Z.T.dot(Z)
                G.flat[:: k + 1] -= 1.0
                if k and float(np.abs(G).max()) < 1e-9:
                    s1, I = _unit_svd(k)
                    return Z, r - v, Z, s1, I, rank_of(s1, self.rtol, self.atol), nulls
                A, b = Z, r - v
            else:
                A, b = Z[level._sel_idx], r - v[level._sel_idx]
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
            s, Vt = np.array([norm]), _ONE
        elif nulls is not None or A.shape[0] >= A.shape[1]:
            # the step needs U[:, :rank] only, and the free space either comes from the
            # tasks or is Vt[rank:] with the thin Vt already n×n: no m×m U to compute
            U, s, Vt = svd_thin(A)
        else:
            U, s, Vt = svd_full(A)  # m < n: the null space needs the full Vt
        rank = rank_of(s, self.rtol, self.atol)
        return A, b, U, s, Vt, rank, nulls

    def _free_space(
        self, Z: np.ndarray | None, Vt: np.ndarray, rank: int, nulls: list[np.ndarray] | None
    ) -> np.ndarray:
        if nulls is None:
            return null_from_svd(Z, Vt, rank)
        F = Z
        for N in nulls:
            F = intersect(F, N, cos_tol=self._cos_tol)
        return F if F is not None else np.eye(Vt.shape[1])

    def _solve_pinv(self, state: State) -> np.ndarray:
        q = state.q
        n = q.shape[0]
        v = np.zeros(n)
        Z: np.ndarray | None = None  # None stands for the identity
        report = []
        E = empty_basis(n)
        for level in self._pinv_levels:
            r_free = n if Z is None else Z.shape[1]
            if r_free == 0:  # no room left: the level's report, inline (no call)
                report.append(LevelReport(level.name, 0, _NO_SV, E, v, False, "none"))
                continue
            if id(level) in self._may_idle and all(t.idle for t in level.tasks):  # type: ignore[attr-defined]
                # a guard holding no joint: it constrains nothing, Z stays as it is
                F = np.eye(n) if Z is None else Z
                report.append(LevelReport(level.name, 0, _NO_SV, F, v, False, "none"))
                continue
            if level is self._avoid and not self._avoidance_active(q):
                # every joint in its safe zone: the task is empty and leaves Z as it is
                F = np.eye(n) if Z is None else Z
                report.append(LevelReport(level.name, 0, np.zeros(0), F, v, False))
                continue
            if r_free == 1 and Z is not None:
                v, Z = self._column_step(level, state, Z, v, report)
                continue
            _, b, U, s, Vt, rank, nulls = self._level_step(level, state, Z, v)
            w = damped_solve(U, s, Vt, rank, b, level.damping)
            v = w if Z is None else v + Z.dot(w)
            Z = self._free_space(Z, Vt, rank, nulls)
            report.append(LevelReport(level.name, rank, s, Z, v, nulls is not None))
        self.saturation = 1.0
        if self.limits:
            v, self.saturation = saturate(v, self._vmax_list())
        self.report = report
        return v

    def _column_step(
        self, level: Level, state: State, Z: np.ndarray, v: np.ndarray, report: list[LevelReport]
    ) -> tuple[np.ndarray, np.ndarray]:
        """A pinv level with one free direction z left: its SVD is ‖J z‖ (no LAPACK call),
        its step w = (J z)ᵀ b / (‖J z‖² + λ²) along z."""
        J, r, nulls = level.assemble(state)
        z = Z[:, 0]
        sel = level._sel
        n = Z.shape[0]
        if sel is None:
            a = J.dot(z)
        elif level._sel_range and len(sel) == n:  # J = I
            a = z
        else:
            a = z[level._sel_idx]
        norm2 = float(a.dot(a))
        norm = math.sqrt(norm2)
        if not math.isfinite(norm):
            raise NonFiniteError(f"level {level.name!r}: non-finite Jacobian {J.tolist()}")
        rank = 1 if norm > max(self.rtol * norm, self.atol) else 0
        if rank:
            lam = level.damping
            if sel is None:
                Jv = J.dot(v)
            elif a is z:
                Jv = v
            else:
                Jv = v[level._sel_idx]
            b = r - Jv
            v = v + (float(a.dot(b)) / (norm2 + lam * lam)) * z
        if nulls is None:  # the model level's null space inside span(z)
            F = empty_basis(n) if rank else Z
        else:
            F = self._free_space(Z, _ONE, rank, nulls)
        report.append(LevelReport(level.name, rank, np.array([norm]), F, v, nulls is not None))
        return v, F

    def _empty_report(self, level: Level, n: int, v: np.ndarray) -> LevelReport:
        return LevelReport(level.name, 0, _NO_SV, empty_basis(n), v, False, "none")

    def _vmax_list(self) -> list[float]:
        """min over the limit sets of v_max, as plain floats (the limits are immutable)."""
        if self._vmax is None:
            vmax = np.minimum.reduce([lim.v_max for lim in self.limits])
            self._vmax = vmax.tolist()
        return self._vmax

    def _avoidance_active(self, q: np.ndarray) -> bool:
        active = False
        for lim in self.limits:
            lim.avoidance.activation(q)
            active = active or lim.avoidance.active
        return active

    # ------------------------------------------------------------------- qp
    def _qp_engine(self) -> Any:
        if self.solver != "qp":
            raise ConfigurationError("build_qp needs a Stack(solver='qp')")
        if self._qp is None:
            from sparedof.resolve.qp import HierarchicalQP

            self._qp = HierarchicalQP(self)
        return self._qp

    def build_qp(self, state: State, dt: float, level: int = 0) -> Any:
        """The ``qpsolvers.Problem`` of level ``level`` (0 = highest) at this state.

        The levels above are solved first (their optimum fixes v_{k-1} and Z_{k-1}).
        The problem's variable is the reduced w, with v = v_{k-1} + Z_{k-1} w.
        """
        dt = check_positive("dt", dt)
        if not 0 <= level < len(self.levels):
            raise ConfigurationError(f"level must be in 0..{len(self.levels) - 1}, got {level}")
        self.observe(state)
        return self._qp_engine().build(state, dt, level)
