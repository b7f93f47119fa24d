"""ModelVisualServo: the same image features, with the true Jacobian from the model.

The model-based baseline of the adaptive servo: e = x_d(t) − x(q) and J = ∂x/∂q
from Pinocchio (through ``features.ImageFeatures``). A model task: its free space
is derived from its Jacobian by the stack.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from sparedof.checks import as_vector, readonly
from sparedof.errors import ShapeError
from sparedof.tasks.base import State, Task


class ModelVisualServo(Task):
    """Image-feature servo with the true feature Jacobian.

    Args:
        features: an ``ImageFeatures`` (``size``, ``value(q)``, ``jacobian(q)``), px.
        target: ``target(t) -> x_d`` (m,), px, or a constant (m,) vector.
        gain: K, 1/s.
        damping: λ, px/rad (small: the model Jacobian is exact).
        weight: weight inside a level.
        name: task name.

    Raises:
        ShapeError, NonFiniteError: a constant target of the wrong length or not
            finite; ``target(t)`` of the wrong length (at the step).
        NotVisibleError: a point is behind a camera (at the step).
    """

    def __init__(
        self,
        features: Any,
        target: Callable[[float], Any] | Any,
        gain: float = 1.0,
        *,
        damping: float = 1e-3,
        weight: float = 1.0,
        name: str = "model_servo",
    ) -> None:
        super().__init__(name, gain, weight, damping)
        self.features = features
        self.m = int(features.size)
        if callable(target):
            self._target: Callable[[float], Any] = target
        else:
            x_d = readonly(np.array(as_vector(f"{name}: target", target, self.m)))
            self._target = lambda t: x_d
        self._x = readonly(np.zeros(self.m))
        self._x_d = readonly(np.zeros(self.m))
        self._e = readonly(np.zeros(self.m))
        self._key: tuple[float, bytes] | None = None

    @property
    def size(self) -> int:
        return self.m

    def observe(self, state: State) -> None:
        """Measure x(q) and x_d(t) once for this step."""
        self._update(state)

    def _update(self, state: State) -> None:
        key = (float(state.t), np.asarray(state.q).tobytes())
        if key == self._key:
            return
        x = np.array(self.features.value(state.q), dtype=float)
        x_d = np.array(self._target(state.t), dtype=float)
        if x_d.shape != (self.m,):
            raise ShapeError(f"{self.name}: target(t)", f"({self.m},)", x_d.shape)
        # fresh read-only arrays each step: what error() handed out stays as it was
        self._x, self._x_d = readonly(x), readonly(x_d)
        self._e = readonly(x_d - x)
        self._key = key

    def error(self, state: State) -> np.ndarray:
        """x_d(t) − x(q), (m,) px, read-only."""
        self._update(state)
        return self._e

    def jacobian(self, state: State) -> np.ndarray:
        """The true ∂x/∂q, (m, n), px/rad: a new read-only array each call."""
        return readonly(np.array(self.features.jacobian(state.q), dtype=float))

    def metrics(self) -> dict[str, Any]:
        """x, x_d and error of the last step, (m,) px each."""
        return {"x": self._x, "x_d": self._x_d, "error": self._e}
