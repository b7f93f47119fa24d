"""How fast the true null space turns during a run (for reports; never for control).

A window test of (Δθ, Δx) pairs states what J was over the pairs it holds. When the
truth's null space turns by more than the "right" tolerance (5°) within the time the
fewest pairs a fit can use take, no window can be right there, whatever the detector
(docs/notes/discovery.md, "How fast the truth turns"). :class:`NullTurn` measures it
from the simulator: every ``every`` steps it takes the true null space of each watched
task's features at the current q, and the largest principal angle to the one taken
``horizon_s`` earlier (when both have the same dimension), degrees.

:meth:`NullTurn.results` gives, per task, ``true_null_turn_deg`` and
``true_null_turn_p90_deg``: the median and the 90th percentile of those angles over the
run (None when there was none), and ``true_null_turn_horizon_s``. They join
``log.meta["final"][task]``; ``sparedof.report`` puts them under ``redundancy``.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from sparedof.sim.truth import TaskTruth, true_null_space, with_features
from sparedof.subspace import largest_angle_deg
from sparedof.tasks.base import State, Task

__all__ = ["NullTurn"]


@dataclass
class _Turning:
    name: str
    features: Any
    past: deque[tuple[float, np.ndarray]] = field(default_factory=deque)
    angles: list[float] = field(default_factory=list)


class NullTurn:
    """The turn of each watched task's true null space over ``horizon_s`` (module doc).

    Args:
        tasks: the stack's tasks.
        truth: ``{task name: TaskTruth}``; the tasks whose truth has features are watched.
        horizon_s: the time over which the turn is measured, s.
        every: sample the truth every this many steps.
    """

    def __init__(
        self,
        tasks: Sequence[Task],
        truth: Mapping[str, TaskTruth],
        horizon_s: float = 1.0,
        every: int = 5,
    ) -> None:
        self.horizon_s = float(horizon_s)
        self.every = max(1, int(every))
        self._items = [_Turning(task.name, feats) for task, feats in with_features(tasks, truth)]

    def observe(self, k: int, state: State, moving: np.ndarray | None = None) -> None:
        """Sample at step k (``state``: t s, q); after a joint fault, ``moving`` (n,) bool
        restricts the truth to the joints that move (sparedof.sim.truth.true_null_space)."""
        if k % self.every:
            return
        t = float(state.t)
        for item in self._items:
            N = true_null_space(np.asarray(item.features.jacobian(state.q), float), moving)
            # the front stays the newest sample at least horizon_s old (1e-9: t = k dt)
            due = t - self.horizon_s + 1e-9
            while len(item.past) > 1 and item.past[1][0] <= due:
                item.past.popleft()
            if item.past and item.past[0][0] <= due:
                old = item.past[0][1]
                if old.shape[1] == N.shape[1] and N.shape[1]:
                    item.angles.append(float(largest_angle_deg(old, N) or 0.0))
            item.past.append((t, N))

    def angles(self, task: str) -> list[float]:
        """The sampled angles of ``task``'s true null space over ``horizon_s``, degrees."""
        return [a for item in self._items if item.name == task for a in item.angles]

    def results(self) -> dict[str, dict[str, Any]]:
        """Per watched task: the fields listed in the module docstring."""
        out: dict[str, dict[str, Any]] = {}
        for item in self._items:
            a = np.asarray(item.angles, dtype=float)
            out[item.name] = {
                "true_null_turn_deg": float(np.median(a)) if a.size else None,
                "true_null_turn_p90_deg": float(np.percentile(a, 90)) if a.size else None,
                "true_null_turn_horizon_s": self.horizon_s,
            }
        return out
