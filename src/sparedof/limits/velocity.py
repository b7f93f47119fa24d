"""VelocityLimit: |v_i| ≤ v_max_i, a box on the joint velocity, rad/s | m/s."""

from __future__ import annotations

from typing import Any

import numpy as np

from sparedof.checks import readonly
from sparedof.errors import ConfigurationError, ShapeError
from sparedof.limits.base import BIG, Bounds, Limit, check_q


def velocity_vector(name: str, value: Any, robot: Any, attr: str) -> np.ndarray:
    """A (n,) vector of positive limits, from ``value`` or ``robot.<attr>``.

    Raises:
        ConfigurationError: neither is given, or an entry is ≤ 0 or NaN.
        ShapeError: the value is not one-dimensional.
    """
    if value is None:
        if robot is None:
            raise ConfigurationError(f"{name}: give a robot or {attr}")
        value = getattr(robot, attr)
    a = np.array(value, dtype=float)
    if a.ndim != 1:
        raise ShapeError(f"{name}: {attr}", "(n,)", a.shape)
    if np.any(np.isnan(a)) or np.any(a <= 0):
        raise ConfigurationError(f"{name}: {attr} must be > 0, got {a.tolist()}")
    return a


class VelocityLimit(Limit):
    """Joint speed limits: −v_max ≤ v ≤ v_max.

    Args:
        robot: a robot with ``v_max`` (or None with ``v_max``).
        v_max: (n,) rad/s | m/s, > 0 (inf: no limit).
        name: name in reports and errors.
    """

    def __init__(self, robot: Any = None, *, v_max: Any = None, name: str = "velocity") -> None:
        vm = velocity_vector(name, v_max, robot, "v_max")
        self.n = vm.shape[0]
        self.name = name
        self.v_max = readonly(vm)
        self._ub = readonly(np.minimum(vm, BIG))
        self._lb = readonly(-self._ub)

    def bounds(self, q: np.ndarray, dt: float, v_prev: np.ndarray | None = None) -> Bounds:
        """(−v_max, v_max), read-only, whatever q, dt and v_prev."""
        check_q(self, q)
        return self._lb, self._ub

    def violation(
        self, q: np.ndarray, v: np.ndarray | None = None, dt: float | None = None
    ) -> float:
        """Largest |v_i| − v_max_i, rad/s, ≥ 0 (0 without v)."""
        if v is None:
            return 0.0
        return float(max(np.max(np.abs(v) - self.v_max), 0.0))

    def __repr__(self) -> str:
        return f"VelocityLimit(n={self.n})"
