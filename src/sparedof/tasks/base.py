"""The task contract: a task is an error and a Jacobian at the current state.

A task reads a :class:`State` (time and joint encoders, nothing else), and gives

- ``error(state)``: e = x_d − x, in task units (px, m, rad ...);
- ``jacobian(state)``: dx/dq, so that v = J⁺ K e reduces e;
- ``null_space(state)``: ``None`` for a model task (the stack derives the free
  space from the Jacobian), or the (n, k) orthonormal basis of the joint
  directions the task found it does not need (adaptive tasks; k may be 0);
- ``metrics()``: what the run log records for the task;
- ``detections``: the task's redundancy-detection events so far, oldest first
  (``log.Detection``; empty for tasks that detect nothing).

``observe(state)`` is called once per control step before the others; adaptive
tasks update their estimator there.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from sparedof import checks
from sparedof.checks import non_negative, positive, readonly
from sparedof.errors import ShapeError, check_shape
from sparedof.log import Detection


@dataclass(frozen=True)
class State:
    """What a controller may read: time and joint encoders, nothing else.

    Attributes:
        t: time, s.
        q: (n,) joint positions, rad | m.
    """

    t: float
    q: np.ndarray


class Task:
    """Base class of every task.

    Attributes:
        name: unique name (the key of the task in the run log).
        gain: K, 1/s. The stack asks for a task velocity K e.
        weight: relative weight inside a :class:`~sparedof.resolve.Level`.
        damping: λ of the damped least squares, in task units per rad.
        detections: the redundancy-detection events the task has made, oldest first
            (an adaptive task appends to it; empty for the others).

    Arrays a task returns (``error``, ``jacobian``, ``null_space``) are read-only and
    stay as they were when the task is called again (tests/test_task_jacobians.py).

    Raises:
        ConfigurationError: a negative or non-finite gain or damping, a weight <= 0.
    """

    name: str
    gain: float
    weight: float
    damping: float
    detections: Sequence[Detection] = ()

    def __init__(
        self, name: str, gain: float = 1.0, weight: float = 1.0, damping: float = 1e-3
    ) -> None:
        self.name = str(name)
        self.gain = non_negative(f"{name}: gain", gain)
        self.weight = float(positive(f"{name}: weight", weight))
        self.damping = non_negative(f"{name}: damping", damping)

    @property
    def size(self) -> int | None:
        """Number of task rows m, if known before the first call (else None)."""
        return None

    @property
    def selection(self) -> tuple[int, ...] | None:
        """Joint indices S if the Jacobian is the constant selection rows e_iᵀ (i ∈ S),
        else None. A hint that lets the stack index instead of multiplying."""
        return None

    def observe(self, state: State) -> None:
        """Called once per control step, before ``error`` and ``jacobian``."""

    def error(self, state: State) -> np.ndarray:
        """e = x_d − x at ``state``, (m,), task units."""
        raise NotImplementedError

    def jacobian(self, state: State) -> np.ndarray:
        """dx/dq at ``state``, (m, n), task units per rad."""
        raise NotImplementedError

    def null_space(self, state: State) -> np.ndarray | None:
        """None: the stack derives the free space from ``jacobian`` (model tasks)."""
        return None

    def spared_speed(self, state: State) -> float | None:
        """The largest speed the levels below may move along :meth:`null_space`, rad/s
        (‖Nᵀ v‖; None: no bound). A task whose spared directions are a statement about
        the configuration it was made at bounds how fast the plant may leave it."""
        return None

    def spared_excitation(self, state: State) -> np.ndarray | None:
        """A joint velocity (n,) rad/s the stack adds after every level, inside
        :meth:`null_space` (a designed excitation the levels below must not cancel);
        None: none."""
        return None

    def metrics(self) -> dict[str, Any]:
        """Quantities the run log records for this task at each step."""
        return {}

    def __repr__(self) -> str:
        return f"{type(self).__name__}(name={self.name!r}, gain={self.gain})"


ArrayOrFn = np.ndarray | Callable[[State], Any]


class LinearTask(Task):
    """A task with a given Jacobian and error: constants or functions of the state.

    Handy for tests and for users with their own kinematics.

    Args:
        jacobian: (m, n) array, or ``f(state) -> (m, n)``.
        error: (m,) array, or ``f(state) -> (m,)``; e = x_d − x. Default 0.
        null_space: None (model task), or an (n, k) basis / ``f(state) -> (n, k)``
            to act like an adaptive task that reports its own redundancy.
        gain: K, 1/s.
        weight: weight inside a level.
        damping: λ, task units per rad.
        name: task name.

    Raises:
        ShapeError, NonFiniteError: a constant of the wrong shape (the error must
            have the Jacobian's rows), or a non-finite constant error.
        ConfigurationError: as :class:`Task`.
    """

    def __init__(
        self,
        jacobian: ArrayOrFn,
        error: ArrayOrFn | None = None,
        *,
        null_space: ArrayOrFn | None = None,
        gain: float = 1.0,
        weight: float = 1.0,
        damping: float = 1e-3,
        name: str = "linear",
    ) -> None:
        super().__init__(name, gain, weight, damping)
        if callable(jacobian):
            self._J: ArrayOrFn = jacobian
            m: int | None = None
        else:
            J = np.array(jacobian, dtype=float)
            check_shape(f"{name}: jacobian", J, (None, None))
            self._J = readonly(J)
            m = J.shape[0]
        if error is None:
            self._e: ArrayOrFn | None = None
        elif callable(error):
            self._e = error
        else:
            self._e = readonly(np.array(checks.as_vector(f"{name}: error", error, m)))
            m = self._e.shape[0]
        if null_space is None or callable(null_space):
            self._N: ArrayOrFn | None = null_space
        else:
            N = np.array(null_space, dtype=float)
            check_shape(f"{name}: null_space", N, (None, None))
            self._N = readonly(N)
        self._m = m

    @property
    def size(self) -> int | None:
        return self._m

    def jacobian(self, state: State) -> np.ndarray:
        """The given Jacobian (m, n), read-only (a function's result is copied)."""
        return self._J if not callable(self._J) else readonly(np.array(self._J(state), float))

    def error(self, state: State) -> np.ndarray:
        """The given error (m,), read-only (a function's result is copied); zeros if none."""
        if self._e is None:
            return readonly(np.zeros(self.jacobian(state).shape[0]))
        return self._e if not callable(self._e) else readonly(np.array(self._e(state), float))

    def null_space(self, state: State) -> np.ndarray | None:
        """The given basis (n, k), read-only; None when none was given.

        Raises:
            ShapeError: the basis is not (n, k).
        """
        if self._N is None:
            return None
        N = self._N if not callable(self._N) else readonly(np.array(self._N(state), float))
        if N.ndim != 2 or N.shape[0] != state.q.shape[0]:
            raise ShapeError(f"{self.name}: null_space", f"({state.q.shape[0]}, k)", N.shape)
        return N

    def metrics(self) -> dict[str, Any]:
        return {}
