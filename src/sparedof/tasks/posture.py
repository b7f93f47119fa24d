"""Posture: joint targets, as the gradient of Q = ‖θ_S − θ_S*‖².

The paper's second task is Q = (θ₃ + π/3)²: ``Posture(robot, {"joint3": -pi/3})``
(θ₃ is index 2, ``joint3`` of the arm4dof rig), or ``Posture(4, {2: -pi/3})``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from sparedof.checks import as_vector, readonly
from sparedof.errors import ConfigurationError, JointNotFound, ShapeError
from sparedof.tasks.base import State, Task

# a target beyond this, rad | m, is refused: its squared error would overflow the
# solver's norms long before it means anything (a target beyond a joint's limits is
# allowed: it pushes the joint against them, as examples/04 shows)
MAX_TARGET = 1e6


def _check_magnitude(
    name: str, idx: Sequence[int], names: Sequence[str], values: np.ndarray
) -> None:
    """ConfigurationError for a target beyond ±MAX_TARGET."""
    for j, value in zip(idx, values, strict=True):
        if not abs(value) <= MAX_TARGET:
            raise ConfigurationError(
                f"{name}: target {value:g} of joint {names[j]!r} is beyond "
                f"±{MAX_TARGET:g} (rad | m)"
            )


class Posture(Task):
    """Drive selected joints θ_S toward θ_S*: error θ* − θ, Jacobian the selection rows.

    Args:
        robot: a robot (anything with ``nv``, ``joint_names`` and ``joint_index(name)``),
            or the number of joints n.
        targets: ``{joint name or index: value}`` (rad | m), or a full (n,) vector.
        gain: K, 1/s.
        joints: with a full vector, the joints to use (names or indices); default all.
        mask: with a full vector, an (n,) boolean mask of the joints to use.
        weight: weight inside a level.
        damping: λ, rad/rad.
        name: task name.

    Raises:
        ConfigurationError: n <= 0, an index out of range, a target beyond ±1e6
            (rad | m), a joint selected twice or none, joints/mask with a mapping, or
            both joints and mask.
        JointNotFound: an unknown joint name (lists the valid ones).
        ShapeError, NonFiniteError: a target vector or mask of the wrong shape, or
            non-finite targets.
    """

    def __init__(
        self,
        robot: Any,
        targets: Mapping[str | int, float] | Sequence[float] | np.ndarray,
        gain: float = 1.0,
        *,
        joints: Sequence[str | int] | None = None,
        mask: Sequence[bool] | np.ndarray | None = None,
        weight: float = 1.0,
        damping: float = 1e-3,
        name: str = "posture",
    ) -> None:
        super().__init__(name, gain, weight, damping)
        if isinstance(robot, (int, np.integer)):
            n = int(robot)
            if n <= 0:
                raise ConfigurationError(f"{name}: number of joints must be > 0, got {n}")
            names: list[str] = [f"q{i}" for i in range(n)]
            index_of = None
        else:
            n = int(robot.nv)
            names = list(robot.joint_names)
            index_of = robot.joint_index

        def resolve(key: str | int) -> int:
            if isinstance(key, (int, np.integer)):
                if not 0 <= int(key) < n:
                    raise ConfigurationError(f"{name}: joint index {key} out of range 0..{n - 1}")
                return int(key)
            if index_of is None:
                raise JointNotFound(str(key), [str(i) for i in range(n)], context=name)
            return int(index_of(key))

        if isinstance(targets, Mapping):
            if joints is not None or mask is not None:
                raise ConfigurationError(f"{name}: joints/mask only go with a full target vector")
            idx = [resolve(k) for k in targets]
            values = as_vector(f"{name}: targets", [float(v) for v in targets.values()])
        else:
            full = np.array(as_vector(f"{name}: targets", targets, n))
            if joints is not None and mask is not None:
                raise ConfigurationError(f"{name}: give joints or mask, not both")
            if mask is not None:
                m = np.asarray(mask, dtype=bool)
                if m.shape != (n,):
                    raise ShapeError(f"{name}: mask", f"({n},)", m.shape)
                idx = [int(i) for i in np.flatnonzero(m)]
            elif joints is not None:
                idx = [resolve(k) for k in joints]
            else:
                idx = list(range(n))
            values = full[idx]
        if len(set(idx)) != len(idx):
            raise ConfigurationError(f"{name}: a joint is selected twice: {idx}")
        if not idx:
            raise ConfigurationError(f"{name}: no joint selected")
        _check_magnitude(name, idx, names, np.asarray(values, dtype=float))
        self.n = n
        self.indices: tuple[int, ...] = tuple(idx)
        self.joint_names = tuple(names[i] for i in idx)
        self.target = readonly(np.array(values))
        S = np.zeros((len(idx), n))
        S[np.arange(len(idx)), idx] = 1.0
        self._S = readonly(S)
        self._e = readonly(np.zeros(len(idx)))
        self._idx = np.array(idx, dtype=np.intp)
        self._all = idx == list(range(n))

    @property
    def size(self) -> int:
        return len(self.indices)

    @property
    def selection(self) -> tuple[int, ...]:
        """The selected joints: the Jacobian is their selection rows."""
        return self.indices

    def error(self, state: State) -> np.ndarray:
        """θ* − θ on the selected joints, rad | m: a new read-only array each call."""
        q = state.q
        if q.shape != (self.n,):
            raise ShapeError(f"{self.name}: state.q", f"({self.n},)", q.shape)
        e = self.target - (q if self._all else q[self._idx])
        self._e = readonly(e)
        return e

    def jacobian(self, state: State) -> np.ndarray:
        """The selection rows, (|S|, n), read-only."""
        return self._S

    def cost(self, q: np.ndarray) -> float:
        """Q = ‖θ_S − θ_S*‖², rad²."""
        return float(sum((q[i] - t) ** 2 for i, t in zip(self.indices, self.target, strict=True)))

    def metrics(self) -> dict[str, Any]:
        """``error``: the last error (rad | m); ``cost``: its Q = ‖e‖², rad²."""
        return {"error": self._e, "cost": float(self._e @ self._e)}
