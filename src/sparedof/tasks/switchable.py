"""Switchable: a task that scheduled events turn on and off (``sim.TaskSwitch``)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from sparedof.checks import readonly
from sparedof.log import Detection
from sparedof.tasks.base import State, Task


class Switchable(Task):
    """A task that can be switched on and off while the stack runs.

    While off it reports a zero error and a zero Jacobian of the inner task's size,
    so its level commands nothing and leaves the whole free space to the levels
    below. It keeps observing, so an adaptive task goes on learning from the motion
    the other tasks cause. Any other attribute (``estimator`` ...) is the inner
    task's.

    Args:
        task: the task to wrap (its name, gain, weight and damping are kept).
        on: whether it starts switched on.
    """

    def __init__(self, task: Task, on: bool = True) -> None:
        super().__init__(task.name, task.gain, task.weight, task.damping)
        self.inner = task
        self.active = bool(on)
        self._zero_e: np.ndarray | None = None
        self._zero_j: np.ndarray | None = None

    def __getattr__(self, name: str) -> Any:
        if name == "inner":  # not set yet (copy, pickle): no recursion
            raise AttributeError(name)
        return getattr(self.inner, name)

    def set_active(self, on: bool) -> None:
        """Switch the task on (True) or off (False)."""
        self.active = bool(on)

    @property
    def size(self) -> int | None:
        return self.inner.size

    @property
    def detections(self) -> Sequence[Detection]:  # type: ignore[override]
        """The inner task's detection events."""
        return self.inner.detections

    def observe(self, state: State) -> None:
        self.inner.observe(state)

    def error(self, state: State) -> np.ndarray:
        """The inner task's error while on; zeros of its shape while off (read-only)."""
        e = self.inner.error(state)
        if self.active:
            return e
        if self._zero_e is None or self._zero_e.shape != np.shape(e):
            self._zero_e = readonly(np.zeros(np.shape(e)))
        return self._zero_e

    def jacobian(self, state: State) -> np.ndarray:
        """The inner task's Jacobian while on; zeros of its shape while off (read-only)."""
        j = self.inner.jacobian(state)
        if self.active:
            return j
        if self._zero_j is None or self._zero_j.shape != np.shape(j):
            self._zero_j = readonly(np.zeros(np.shape(j)))
        return self._zero_j

    def null_space(self, state: State) -> np.ndarray | None:
        """The inner task's while on; None while off (the stack derives "everything")."""
        return self.inner.null_space(state) if self.active else None

    def spared_speed(self, state: State) -> float | None:
        """The inner task's while on; None while off."""
        return self.inner.spared_speed(state) if self.active else None

    def spared_excitation(self, state: State) -> np.ndarray | None:
        """The inner task's while on; None while off."""
        return self.inner.spared_excitation(state) if self.active else None

    def metrics(self) -> dict[str, Any]:
        """The inner task's metrics and ``active`` (1.0 on, 0.0 off)."""
        out = dict(self.inner.metrics())
        out["active"] = 1.0 if self.active else 0.0
        return out
