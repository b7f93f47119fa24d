"""The priority stack: levels of tasks, limits, and the resolution that turns them
into a joint velocity command.

Level k acts only in the free space Z_{k-1} left by the levels above (Z_0 = I); the
shared level maths is in ``level_maths``, the two resolutions (``pinv``, ``qp``) are
peers behind ``resolution.Resolver``: ``solve(levels, state, dt, bounds)``.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from typing import Any, Literal

import numpy as np

from sparedof.checks import non_negative, positive
from sparedof.errors import ConfigurationError, NonFiniteError, ShapeError, SolverNotFound
from sparedof.limits import Limit, as_limits, combined_bounds
from sparedof.resolve.avoidance import build_avoidance_level
from sparedof.resolve.level import Level, LevelReport, Tolerances
from sparedof.resolve.pinv import PinvResolution
from sparedof.resolve.qp import QPResolution, build_qp
from sparedof.resolve.resolution import Resolver
from sparedof.resolve.spared_motion import spared_motion
from sparedof.tasks.base import State, Task

SOLVERS = ("pinv", "qp")


class Stack:
    """An ordered list of priority levels, limits and a resolution method.

    Args:
        levels: tasks or :class:`Level` objects, highest priority first.
        limits: a Limit or a list of them (``sparedof.limits``: JointLimits,
            VelocityLimit, AccelerationLimit, or your own): hard bounds on the
            command in both resolutions (qp: on every level's QP; pinv: saturation in
            the null space). pinv adds a soft avoidance task for each JointLimits.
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

    Raises:
        SolverNotFound: an unknown ``solver`` or ``qp_solver`` (the valid names listed).
        ConfigurationError: no level, a non-task, repeated task names, bad limits or
            a parameter outside its range.
    """

    def __init__(
        self,
        levels: Sequence[Task | Level],
        limits: Limit | Sequence[Limit] | None = None,
        solver: Literal["pinv", "qp"] = "pinv",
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
        self.levels: list[Level] = _as_levels(levels)
        self.limits: list[Limit] = as_limits(limits)
        self.solver = solver
        self.qp_solver = qp_solver
        self.rtol = non_negative("rtol", rtol)
        self.atol = non_negative("atol", atol)
        self.osqp_workspace = bool(osqp_workspace)
        self.qp_shortcut = bool(qp_shortcut)
        if avoidance_level is not None and not 0 <= avoidance_level <= len(self.levels):
            raise ConfigurationError(
                f"avoidance_level must be in 0..{len(self.levels)} or None, got {avoidance_level}"
            )
        self.avoidance_level = avoidance_level
        ang = float(positive("intersect_deg", intersect_deg))
        if ang >= 90.0:
            raise ConfigurationError(f"intersect_deg must be in (0, 90), got {intersect_deg}")
        self.intersect_deg = ang
        self.tolerances = Tolerances(self.rtol, self.atol, 1.0 - math.cos(math.radians(ang)))
        self.qp_options = dict(qp_options or {})
        # joint count: from the limits, else fixed by the first state seen
        self._n = self.limits[0].n if self.limits else 0
        self._resolver: Resolver
        self._resolve_levels: list[Level] = list(self.levels)
        if solver == "qp":
            from sparedof.resolve.qp_backends import check_solver

            check_solver(qp_solver)
            self._resolver = QPResolution(
                self.tolerances, qp_solver, self.qp_options,
                workspace=self.osqp_workspace, shortcut=self.qp_shortcut,
            )  # fmt: skip
        else:
            self._resolver = PinvResolution(self.tolerances)
            avoid = build_avoidance_level(self.limits)
            if avoid is not None:
                at = len(self.levels) if self.avoidance_level is None else self.avoidance_level
                self._resolve_levels.insert(at, avoid)
        # tasks that read the stack's command (a JointGuard)
        self._command_readers = [t for t in self.tasks if callable(getattr(t, "commanded", None))]
        self.report: list[LevelReport] = []
        self.saturation = 1.0
        self._last: tuple[float, bytes] | None = None
        self._v_prev: np.ndarray | None = None  # the last command (acceleration limits)
        self._t_prev = -math.inf

    @property
    def qp_fallbacks(self) -> int:
        """OSQP level solves so far that needed the explicit fallback (see
        resolve/qp_backends.py); 0 for pinv."""
        return self._resolver.fallbacks if isinstance(self._resolver, QPResolution) else 0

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
        """Let every task observe ``state`` once (a repeated state is not observed twice).

        Raises:
            ShapeError | NonFiniteError: q is not (n,) or not finite (no task observes).
        """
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

    def bounds(self, q: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray] | None:
        """The intersection of the limits' boxes on v for the next step, rad/s (None
        without limits), given the last command (none, i.e. at rest, before the first
        solve and after a solve at an earlier time than the one before)."""
        return combined_bounds(self.limits, q, dt, self._v_prev)

    def solve(self, state: State, dt: float) -> np.ndarray:
        """Joint velocity command for this control step, (n,), rad/s | m/s.

        Raises:
            NonFiniteError: a task gave a non-finite error or Jacobian (named).
        """
        if not (isinstance(dt, float) and 0.0 < dt < math.inf):
            dt = float(positive("dt", dt))
        if state.t < self._t_prev:  # time went back: a new run, starting at rest
            self._v_prev = None
        self._t_prev = state.t
        self.observe(state)
        bounds = combined_bounds(self.limits, state.q, dt, self._v_prev) if self.limits else None
        out = self._resolver.solve(self._resolve_levels, state, dt, bounds)
        out = spared_motion(self._resolve_levels, out, state, bounds)
        v = out.v
        self.report, self.saturation = out.reports, out.saturation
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
        self._v_prev = v
        for reader in self._command_readers:
            reader.commanded(v)  # type: ignore[attr-defined]
        return v

    def build_qp(self, state: State, dt: float, level: int = 0) -> Any:
        """The ``qpsolvers.Problem`` of level ``level`` (0 = highest) at this state.

        The levels above are solved first (their optimum fixes v_{k-1} and Z_{k-1}).
        The problem's variable is the reduced w, with v = v_{k-1} + Z_{k-1} w.

        Raises:
            ConfigurationError: not a qp stack, or ``level`` out of range.
        """
        if not isinstance(self._resolver, QPResolution):
            raise ConfigurationError("build_qp needs a Stack(solver='qp')")
        dt = float(positive("dt", dt))
        if not 0 <= level < len(self.levels):
            raise ConfigurationError(f"level must be in 0..{len(self.levels) - 1}, got {level}")
        self.observe(state)
        return build_qp(self._resolver, self.levels, state, self.bounds(state.q, dt), level)


def _as_levels(levels: Sequence[Task | Level]) -> list[Level]:
    """The stack's levels (a lone task is a level of its own); unique task names."""
    if isinstance(levels, (Task, Level)) or not isinstance(levels, Iterable):
        raise ConfigurationError(
            f"Stack: expected a sequence of Task or Level, got {type(levels).__name__}"
        )
    items = list(levels)
    if not items:
        raise ConfigurationError("a Stack needs at least one level")
    out: list[Level] = []
    for item in items:
        if isinstance(item, Level):
            out.append(item)
        elif isinstance(item, Task):
            out.append(Level([item]))
        else:
            raise ConfigurationError(f"Stack: expected Task or Level, got {item!r}")
    names = [t.name for lv in out for t in lv.tasks]
    dup = sorted({x for x in names if names.count(x) > 1})
    if dup:
        raise ConfigurationError(f"Stack: task names must be unique, repeated: {dup}")
    return out
