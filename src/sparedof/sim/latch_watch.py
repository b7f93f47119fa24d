"""The truth's view of a latched null space during a run (for reports; never for control).

While a task holds redundant directions N̂ (its ``null_space(state)``, (n, k),
k > 0) and the scenario gave its truth (a :class:`~sparedof.sim.truth.TaskTruth`
with features), the simulation asks :class:`LatchWatch` to compare N̂ with the
true null space of the features' Jacobian at the current q. A check happens on
every step where N̂ changed (a new array: the estimator keeps one array until it
changes), and at least every ``every`` steps while it is held. Per check:

- ``angle``: how far the latched span is from lying inside the true null space,
  degrees: the largest principal angle between N̂ and the truth when
  k ≤ true count, and 90 when k > true count (some latched direction then
  moves the task);
- ``count`` k and the true count.

:meth:`LatchWatch.results` gives, per task, ``worst_latched_angle_deg`` (the
largest angle of any check; None if nothing was ever latched), ``latched_checks``,
``max_latched_count``, ``over_count`` (a check held more directions than the
truth) and ``first_right_s`` (the first check whose count equals the truth's
with an angle ≤ 5°, s). They join ``log.meta["final"][task]``; ``sparedof.report``
puts them under ``redundancy``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from sparedof.sim.truth import TaskTruth, true_null_space, with_features
from sparedof.subspace import largest_angle_deg
from sparedof.tasks.base import State, Task

__all__ = ["RIGHT_DEG", "LatchWatch"]

RIGHT_DEG = 5.0
"""A check with the true count and an angle at most this is right, degrees."""


@dataclass
class _Watched:
    task: Task
    features: Any
    last: Any = None
    last_k: int = -(10**9)
    checks: int = 0
    worst: float | None = None
    max_count: int = 0
    over: bool = False
    first_right_s: float | None = None


class LatchWatch:
    """Checks of the latched directions of ``tasks`` against the truth (module docstring).

    Args:
        tasks: the stack's tasks.
        truth: ``{task name: TaskTruth}``; the tasks whose truth has features are watched.
        every: check at least every this many steps while latched.
    """

    def __init__(
        self, tasks: Sequence[Task], truth: Mapping[str, TaskTruth], every: int = 5
    ) -> None:
        self.every = max(1, int(every))
        self._items = [_Watched(task, features) for task, features in with_features(tasks, truth)]

    def observe(
        self,
        k: int,
        state: State,
        moving: np.ndarray | None = None,
        spared: Mapping[str, np.ndarray] | None = None,
    ) -> None:
        """Check every watched task that holds directions at step k (``state``: t s, q).

        After a joint fault (``moving``: (n,) bool, the joints that move as commanded)
        the truth is the null space of J restricted to them, and what is checked is
        what the stack spares (``spared``: {task: free space after its level}) when
        given (sparedof.sim.truth.true_null_space; docs/notes/joint-faults.md).
        """
        for item in self._items:
            directions = item.task.null_space(state)
            held = moving is not None and spared is not None and item.task.name in spared
            if held and directions is not None and directions.ndim == 2 and directions.shape[1]:
                directions = spared[item.task.name]  # type: ignore[index]
            count = (
                int(directions.shape[1]) if directions is not None and directions.ndim == 2 else 0
            )
            if count == 0:
                item.last = None
                continue
            if directions is item.last and k - item.last_k < self.every:
                continue
            item.last, item.last_k = directions, k
            jacobian = np.asarray(item.features.jacobian(state.q), dtype=float)
            truth = true_null_space(jacobian, moving)
            true_count = truth.shape[1]
            if count > true_count or true_count == 0:
                angle = 90.0
            else:
                angle = float(largest_angle_deg(np.asarray(directions, float), truth) or 0.0)
            item.checks += 1
            item.worst = angle if item.worst is None else max(item.worst, angle)
            item.max_count = max(item.max_count, count)
            item.over = item.over or count > true_count
            if item.first_right_s is None and count == true_count and angle <= RIGHT_DEG:
                item.first_right_s = float(state.t)

    def results(self) -> dict[str, dict[str, Any]]:
        """Per watched task: the fields listed in the module docstring."""
        return {
            item.task.name: {
                "worst_latched_angle_deg": item.worst,
                "latched_checks": item.checks,
                "max_latched_count": item.max_count,
                "over_count": item.over,
                "first_right_s": item.first_right_s,
            }
            for item in self._items
        }
