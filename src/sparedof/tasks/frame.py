"""FrameTask: the position (3) or pose (6) of a robot frame, world-aligned, model-based.

Position: e = p* − p, J = the frame origin's linear rows (m/rad).
Pose: e = [p* − p; log₃(R* Rᵀ)] (m, rad), the rotation error as a world-frame
rotation vector, and J = the world-aligned 6×n frame Jacobian (linear velocity of
the origin, angular velocity, both in world coordinates). For small errors
d/dt log₃(R* Rᵀ) ≈ −ω, so v = J⁺ K e drives the error to zero.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any, Literal

import numpy as np

from sparedof.checks import readonly
from sparedof.errors import ConfigurationError, ShapeError
from sparedof.tasks.base import State, Task

FrameMode = Literal["position", "pose"]
MODES: tuple[FrameMode, ...] = ("position", "pose")


def _as_target(value: Any, mode: str) -> tuple[np.ndarray, np.ndarray | None]:
    """(p*, R* or None) from a (3,) point, a 4×4 matrix or anything with translation/rotation."""
    if isinstance(value, np.ndarray) and value.shape == (4, 4) and value.dtype == float:
        if not math.isfinite(sum(value.ravel().tolist())):
            raise ConfigurationError(f"FrameTask target holds non-finite values: {value!r}")
        return value[:3, 3].copy(), value[:3, :3].copy()  # the common case, fast
    if not isinstance(value, np.ndarray) and hasattr(value, "rotation"):
        p, R = np.array(value.translation, dtype=float), np.array(value.rotation, dtype=float)
    else:
        a = np.asarray(value, dtype=float)
        if a.shape == (3,):
            p, R = a.copy(), None
        elif a.shape == (4, 4):
            p, R = a[:3, 3].copy(), a[:3, :3].copy()
        else:
            raise ShapeError("FrameTask target", "(3,) point, (4, 4) pose or pin.SE3", a.shape)
    if not (math.isfinite(p.sum()) and (R is None or math.isfinite(R.sum()))):
        raise ConfigurationError(f"FrameTask target holds non-finite values: {value!r}")
    if mode == "pose" and R is None:
        raise ConfigurationError("FrameTask(mode='pose') needs a pose target (4×4 or pin.SE3)")
    return p, R


class FrameTask(Task):
    """Drive a frame of the robot to a target position or pose.

    Args:
        robot: a ``sparedof.Robot``.
        frame: frame name (``FrameNotFound`` lists the valid ones).
        target: (3,) position (m), 4×4 / ``pin.SE3`` pose, or ``target(t)`` returning one.
        gain: K, 1/s.
        mode: ``"position"`` or ``"pose"``; default from the target (pose if it has a
            rotation, else position).
        mask: per-row selection, (3,) or (6,) booleans (e.g. ignore the yaw: the last
            row of a pose False).
        damping: λ, m/rad.
        weight: weight inside a level.
        name: task name (default the frame's name).

    Raises:
        FrameNotFound: an unknown frame (lists the valid ones).
        ConfigurationError: an unknown mode, a pose mode with a point target, a
            non-finite target, or a mask that selects no row.
        ShapeError: a target or mask of the wrong shape.
    """

    def __init__(
        self,
        robot: Any,
        frame: str,
        target: Any,
        gain: float = 1.0,
        *,
        mode: FrameMode | None = None,
        mask: Sequence[bool] | np.ndarray | None = None,
        damping: float = 1e-3,
        weight: float = 1.0,
        name: str | None = None,
    ) -> None:
        super().__init__(name or str(frame), gain, weight, damping)
        self.robot = robot
        self.frame = frame
        self.frame_id = robot.frame_id(frame)  # FrameNotFound lists the names
        if callable(target):
            first = target(0.0)
            self._target_fn: Callable[[float], Any] | None = target
        else:
            first = target
            self._target_fn = None
        if mode is None:
            mode = "position" if np.shape(first) == (3,) else "pose"
        if mode not in MODES:
            raise ConfigurationError(f"{self.name}: mode must be one of {MODES}, got {mode!r}")
        self.mode = mode
        self._p, self._R = _as_target(first, mode)
        rows = 3 if mode == "position" else 6
        if mask is None:
            sel = np.ones(rows, dtype=bool)
        else:
            sel = np.asarray(mask, dtype=bool)
            if sel.shape != (rows,):
                raise ShapeError(f"{self.name}: mask", f"({rows},)", sel.shape)
            if not sel.any():
                raise ConfigurationError(f"{self.name}: mask selects no row")
        self._rows = np.flatnonzero(sel)
        self._full = bool(sel.all())
        self._e6 = readonly(np.zeros(rows))
        self._e = readonly(np.zeros(self._rows.size))
        self._J = readonly(np.zeros((self._rows.size, robot.nv)))
        self._key: tuple[float, bytes] | None = None
        self._state: State | None = None
        # a private Pinocchio Data: the task's kinematics never disturb the robot's cache
        self._model = robot.model
        self._data = robot.model.createData()
        self._identity_q = robot.model.nq == robot.nv  # no continuous joint: q is Pinocchio's

    @property
    def size(self) -> int:
        return int(self._rows.size)

    def _update(self, state: State) -> None:
        if state is self._state:  # the stack passes one State to observe/error/jacobian
            return
        key = (float(state.t), np.asarray(state.q).tobytes())
        if key == self._key:
            self._state = state
            return
        import pinocchio as pin

        if self._target_fn is not None:
            self._p, self._R = _as_target(self._target_fn(state.t), self.mode)
        q = state.q
        if q.shape != (self.robot.nv,):
            raise ShapeError(f"{self.name}: state.q", f"({self.robot.nv},)", q.shape)
        q_pin = q if self._identity_q else self.robot.to_pinocchio(q)
        # one call: forward kinematics, this frame's placement and its Jacobian
        J = pin.computeFrameJacobian(
            self._model, self._data, q_pin, self.frame_id, pin.LOCAL_WORLD_ALIGNED
        )
        M = self._data.oMf[self.frame_id]
        if self.mode == "position":
            e = self._p - M.translation
            J = J[:3]
        else:
            e = np.empty(6)
            e[:3] = self._p - M.translation
            e[3:] = pin.log3(self._R @ M.rotation.T)
        # fresh arrays each step, read-only: what error() and jacobian() hand out stays as it was
        self._e6 = readonly(e)
        self._e = self._e6 if self._full else readonly(e[self._rows])
        self._J = readonly(J if self._full else J[self._rows])
        self._key = key
        self._state = state

    def observe(self, state: State) -> None:
        self._update(state)

    def error(self, state: State) -> np.ndarray:
        """p* − p (m), and for a pose log₃(R* Rᵀ) (rad), on the selected rows; read-only."""
        self._update(state)
        return self._e

    def jacobian(self, state: State) -> np.ndarray:
        """World-aligned frame Jacobian rows, (size, n), m/rad and rad/rad; read-only."""
        self._update(state)
        return self._J

    def metrics(self) -> dict[str, Any]:
        """``error``: the last error, (size,), m and rad."""
        return {"error": self._e}
