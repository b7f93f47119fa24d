"""AccelerationLimit: |v − v_prev| ≤ a_max·dt, so a command never jumps.

A box around the previous command: v_prev − a_max·dt ≤ v ≤ v_prev + a_max·dt, rad/s
(a_max in rad/s² | m/s²). The stack passes its own last command as ``v_prev``
(zero, at rest, before the first step). A box that excludes v = 0 is still a box:
with other limits the stack intersects them (see ``combined_bounds``: where boxes do
not overlap the earlier limit wins; ``JointLimits(a_max=)`` never conflicts with this).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from sparedof.checks import readonly
from sparedof.errors import ShapeError
from sparedof.limits.base import BIG, Bounds, Limit, check_q
from sparedof.limits.velocity import velocity_vector


class AccelerationLimit(Limit):
    """Joint acceleration limits between consecutive commands.

    Args:
        robot: a robot with ``a_max`` (or None with ``a_max``).
        a_max: (n,) rad/s² | m/s², > 0 (inf: no limit).
        name: name in reports and errors.
    """

    def __init__(self, robot: Any = None, *, a_max: Any = None, name: str = "acceleration") -> None:
        am = velocity_vector(name, a_max, robot, "a_max")
        self.n = am.shape[0]
        self.name = name
        self.a_max = readonly(am)
        self._am = np.minimum(am, BIG)
        self._lb = np.zeros(self.n)
        self._ub = np.zeros(self.n)

    def bounds(self, q: np.ndarray, dt: float, v_prev: np.ndarray | None = None) -> Bounds:
        """(v_prev − a_max dt, v_prev + a_max dt), rad/s (reused arrays)."""
        check_q(self, q)
        step = self._am * dt
        if v_prev is None:
            np.negative(step, out=self._lb)
            self._ub[:] = step
        else:
            if v_prev.shape != (self.n,):
                raise ShapeError(f"{self.name}: v_prev", f"({self.n},)", v_prev.shape)
            np.subtract(v_prev, step, out=self._lb)
            np.add(v_prev, step, out=self._ub)
        return self._lb, self._ub

    def violation(
        self,
        q: np.ndarray,
        v: np.ndarray | None = None,
        dt: float | None = None,
        v_prev: np.ndarray | None = None,
    ) -> float:
        """Largest |v_i − v_prev,i| − a_max,i dt, rad/s, ≥ 0 (0 without v and dt)."""
        if v is None or dt is None:
            return 0.0
        prev = np.zeros(self.n) if v_prev is None else v_prev
        return float(max(np.max(np.abs(v - prev) - self.a_max * dt), 0.0))

    def __repr__(self) -> str:
        return f"AccelerationLimit(n={self.n})"
