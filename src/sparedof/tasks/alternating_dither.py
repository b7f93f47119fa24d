"""AlternatingDither: a task whose error gets ±amplitude/K on alternate control steps.

A zero-mean excitation at the Nyquist rate that the adaptive servo above cannot
cancel within a step, so its estimator keeps seeing what motion along the spared
direction does (the paper's case 2, ``tasks/paper_4dof.py``). Why it is needed and
what it costs: docs/notes/excitation.md.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from sparedof.checks import non_negative, positive, readonly
from sparedof.tasks.base import State, Task


class AlternatingDither(Task):
    """Wraps a task and adds ±amplitude/K to its error on alternate control steps.

    The wrapped task's Jacobian, null space, selection and metrics are unchanged, and
    so are its name, gain, weight and damping.

    Args:
        task: the task to excite (e.g. the posture below an adaptive servo).
        amplitude: velocity of the excitation, rad/s | m/s in the task's units per
            second (0: the task unchanged).
        dt: the control period, s (the step parity is counted from ``state.t``).
    """

    def __init__(self, task: Task, amplitude: float, dt: float) -> None:
        super().__init__(task.name, task.gain, task.weight, task.damping)
        self.inner = task
        self.amplitude = non_negative(f"{task.name}: dither amplitude", amplitude)
        self.dt = positive(f"{task.name}: dither dt", dt)

    @property
    def size(self) -> int | None:
        return self.inner.size

    @property
    def selection(self) -> tuple[int, ...] | None:
        return self.inner.selection

    def observe(self, state: State) -> None:
        self.inner.observe(state)

    def error(self, state: State) -> np.ndarray:
        """The inner task's error plus ±amplitude/K (+ on odd steps), read-only."""
        e = self.inner.error(state)
        if self.amplitude == 0.0 or self.gain == 0.0:
            return e
        sign = 1.0 if round(state.t / self.dt) % 2 else -1.0
        return readonly(e + sign * self.amplitude / self.gain)

    def jacobian(self, state: State) -> np.ndarray:
        return self.inner.jacobian(state)

    def null_space(self, state: State) -> np.ndarray | None:
        return self.inner.null_space(state)

    def metrics(self) -> dict[str, Any]:
        return self.inner.metrics()
