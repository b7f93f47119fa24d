"""The truth's view of a latched null space during a run (for reports; never for control).

While an adaptive task holds redundant directions N̂ (its estimator's
``redundant_directions``, (n, k), k > 0), the simulation asks :class:`LatchWatch`
to compare them with the true null space of the task's feature Jacobian at the
current q (Pinocchio's, through the task's ``ImageFeatures.jacobian``). A check
happens on every step where N̂ changed, and at least every ``every`` steps while it
is held. Per check:

- ``angle``: how far the latched span is from lying inside the true null space,
  degrees: the largest principal angle between N̂ and the truth when
  k ≤ true count, and 90 when k > true count (some latched direction then
  moves the task);
- ``count`` k and the ``true count``.

:meth:`LatchWatch.results` gives, per task, ``worst_latched_angle_deg`` (the
largest angle of any check; None if nothing was ever latched), ``latched_checks``,
``max_latched_count``, ``over_count`` (a check held more directions than the
truth) and ``first_right_s`` (the first check whose count equals the truth's
with an angle ≤ 5°, s). ``sparedof.report`` puts them under ``redundancy``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from sparedof.subspace import largest_angle_deg, null_space

__all__ = ["RIGHT_DEG", "LatchWatch"]

RIGHT_DEG = 5.0
"""A check with the true count and an angle at most this is right, degrees."""


@dataclass
class _Watched:
    name: str
    estimator: Any
    jacobian: Callable[[np.ndarray], np.ndarray]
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
        tasks: the stack's tasks; those with an estimator that has
            ``redundant_directions`` and whose ``features_of(task)`` has a
            ``jacobian(q)`` are watched.
        features_of: the task's ImageFeatures (or None).
        every: check at least every this many steps while latched.
    """

    def __init__(
        self, tasks: Sequence[Any], features_of: Callable[[Any], Any], every: int = 5
    ) -> None:
        self.every = max(1, int(every))
        self._items: list[_Watched] = []
        for task in tasks:
            est = getattr(task, "estimator", None)
            feats = features_of(task)
            if est is None or not hasattr(est, "redundant_directions"):
                continue
            if feats is None or not hasattr(feats, "jacobian"):
                continue
            self._items.append(_Watched(str(task.name), est, feats.jacobian))

    def observe(self, k: int, t: float, q: np.ndarray) -> None:
        """Check every watched task that holds directions (step k, time t s, joints q)."""
        for item in self._items:
            directions = item.estimator.redundant_directions
            count = int(np.shape(directions)[1]) if np.ndim(directions) == 2 else 0
            if count == 0:
                item.last = None
                continue
            if directions is item.last and k - item.last_k < self.every:
                continue
            item.last, item.last_k = directions, k
            truth = null_space(np.asarray(item.jacobian(q), dtype=float), rtol=1e-6)
            true_count = truth.shape[1]
            if count > true_count or true_count == 0:
                angle = 90.0
            else:
                angle = float(largest_angle_deg(np.asarray(directions, dtype=float), truth) or 0.0)
            item.checks += 1
            item.worst = angle if item.worst is None else max(item.worst, angle)
            item.max_count = max(item.max_count, count)
            item.over = item.over or count > true_count
            if item.first_right_s is None and count == true_count and angle <= RIGHT_DEG:
                item.first_right_s = float(t)

    def results(self) -> dict[str, dict[str, Any]]:
        """Per watched task: the fields listed in the module docstring."""
        return {
            item.name: {
                "worst_latched_angle_deg": item.worst,
                "latched_checks": item.checks,
                "max_latched_count": item.max_count,
                "over_count": item.over,
                "first_right_s": item.first_right_s,
            }
            for item in self._items
        }
