"""A priority level (tasks stacked with weights) and the report of its last solve."""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from sparedof.checks import positive
from sparedof.errors import ConfigurationError, ShapeError
from sparedof.subspace import null_space
from sparedof.tasks.base import State, Task


class Tolerances(NamedTuple):
    """The stack's tolerances, passed down to every rank and null-space decision.

    Attributes:
        rtol: a singular value counts when above max(rtol·σ_max, atol).
        atol: absolute rank tolerance, task units per rad.
        cos_tol: a direction belongs to an intersection of free spaces when the
            cosine of its principal angle exceeds 1 − cos_tol.
    """

    rtol: float = 1e-6
    atol: float = 1e-9
    cos_tol: float = 1e-6


class Level:
    """One priority level: several tasks with weights, stacked (rows scaled by √w).

    Args:
        tasks: the tasks of the level.
        weights: one weight > 0 per task (default: each task's ``weight``).
        name: name of the level in reports (default: the task names joined by '+').

    Raises:
        ConfigurationError: no task, a non-Task, or a weight count that differs.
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
            w = [float(positive("Level: weight", x)) for x in weights]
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
        self.selection: tuple[int, ...] | None = sel
        self.selection_index = None if sel is None else np.array(sel, dtype=np.intp)
        self.selection_is_range = sel is not None and sel == tuple(range(len(sel)))
        # tasks that may say they constrain nothing now (a JointGuard holding no joint)
        self._may_idle = all(hasattr(t, "idle") for t in tasks)

    def assemble(
        self, state: State, tol: Tolerances | None = None
    ) -> tuple[np.ndarray, np.ndarray, list[np.ndarray] | None]:
        """Stacked (J, r = √w K e, null spaces N of the adaptive tasks or None).

        J and r are reused buffers (reallocated only if the row count changes). In a
        level mixing adaptive and model tasks, the model rows' null space (rank at
        ``tol``) joins the adaptive tasks' N.

        Raises:
            ShapeError: a task's Jacobian is not (m, n) or its error not (m,).
        """
        n = state.q.shape[0]
        if len(self.tasks) == 1:  # the usual case, inline: no numpy call when J, e are float
            t = self.tasks[0]
            J = t.jacobian(state)
            if type(J) is not np.ndarray or J.dtype != np.float64:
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
        tol = tol or Tolerances()
        blocks = []
        nulls: list[np.ndarray] = []
        for t in self.tasks:
            J = np.asarray(t.jacobian(state), dtype=float)
            e = np.asarray(t.error(state), dtype=float)
            _check_task(t, J, e, n)
            N = t.null_space(state)
            blocks.append((J, e, t, N is None))
            if N is not None:
                nulls.append(N)
        m = sum(b[0].shape[0] for b in blocks)
        Jb, rb = self._J, self._r
        if Jb is None or rb is None or Jb.shape != (m, n):
            Jb, rb = np.zeros((m, n)), np.zeros(m)
            self._J, self._r = Jb, rb
        i = 0
        for (J, e, t, _), s in zip(blocks, self._sqrt_w, strict=True):
            k = J.shape[0]
            np.multiply(J, s, out=Jb[i : i + k])
            np.multiply(e, s * t.gain, out=rb[i : i + k])
            i += k
        if nulls and len(nulls) < len(self.tasks):
            # mixed level: the model tasks' own null space joins the intersection
            model_rows = np.vstack(
                [J * s for (J, _, _, model), s in zip(blocks, self._sqrt_w, strict=True) if model]
            )
            nulls.append(null_space(model_rows, tol.rtol, tol.atol))
        return Jb, rb, nulls or None

    def idle(self, state: State) -> bool:
        """True when the level has nothing to do at ``state`` and leaves the free space
        as it is: every task has an ``idle`` attribute and it is true (a guard holding no
        joint), and none reports a null space; see also ``AvoidanceLevel``. pinv then
        skips the level. An adaptive task that is idle (too few trusted points) still
        spares only what it has found: the levels below must not move what it cannot
        see (its zero rows leave them span(N), as the qp resolution does)."""
        return self._may_idle and all(
            t.idle and t.null_space(state) is None  # type: ignore[attr-defined]
            for t in self.tasks
        )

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
            feasible, no solver call), the QP solver's name, ``"frozen"`` (qp: every
            free direction moves a joint held on its bound) or ``"none"`` (no room).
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
