"""Unpowered joints: how a joint whose actuator lost power moves (the plant's truth).

The healthy joints stay on their velocity servo (they move as commanded, q̇_h = u_h,
as in the kinematic plant); an unpowered joint j feels only the arm's dynamics and
its gear friction. Its row of M(q) q̈ + h(q, q̇) = τ, with τ_j = −b q̇_j, gives

    q̈_j = (−b q̇_j − h_j(q, q̇) − M_jh q̈_h) / M_jj,

h from Pinocchio's RNEA (gravity, Coriolis), M from its CRBA, q̈_h the healthy
joints' change of commanded velocity over the step. It is integrated with
semi-implicit Euler sub-steps and stops at the joint's position limits. Why this
model: docs/notes/joint-faults.md.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["GEAR_FRICTION", "UnpoweredDynamics"]

#: default viscous friction of an unpowered geared joint, N·m·s/rad
GEAR_FRICTION = 50.0


class UnpoweredDynamics:
    """The motion of unpowered joints of a Pinocchio robot over one control step.

    Args:
        robot: a ``sparedof.Robot`` (its ``model``, ``to_pinocchio``, ``q_min``/``q_max``
            through ``limits()`` when it has them).
        substep: integration step, s.
    """

    def __init__(self, robot: Any, substep: float = 1e-3) -> None:
        import pinocchio as pin

        self._pin = pin
        self._robot = robot
        self._model = robot.model
        self._data = self._model.createData()
        self.substep = float(substep)
        n = int(robot.nv)
        lo = np.asarray(getattr(robot, "q_min", np.full(n, -np.inf)), dtype=float)
        hi = np.asarray(getattr(robot, "q_max", np.full(n, np.inf)), dtype=float)
        self._lo, self._hi = lo, hi

    def move(
        self,
        q: np.ndarray,
        qd: np.ndarray,
        free: np.ndarray,
        friction: np.ndarray,
        u_prev: np.ndarray,
        u: np.ndarray,
        dt: float,
    ) -> None:
        """Advance q and qd (n,) in place by ``dt`` s: healthy joints at ``u`` rad/s,
        the ``free`` (n,) bool joints by their dynamics (``friction`` (n,) N·m·s/rad)."""
        pin = self._pin
        steps = max(1, math.ceil(dt / self.substep))
        h = dt / steps
        healthy = ~free
        acc = np.zeros_like(q)
        acc[healthy] = (u[healthy] - u_prev[healthy]) / dt
        qd[healthy] = u[healthy]
        for _ in range(steps):
            qp = self._robot.to_pinocchio(q)
            M = pin.crba(self._model, self._data, qp)
            M = np.triu(M) + np.triu(M, 1).T
            bias = pin.rnea(self._model, self._data, qp, qd, np.zeros_like(qd))
            for j in np.flatnonzero(free):
                coupling = float(M[j, healthy] @ acc[healthy])
                qdd = (-friction[j] * qd[j] - bias[j] - coupling) / M[j, j]
                qd[j] += h * qdd
            q += h * qd
            stopped = free & ((q < self._lo) | (q > self._hi))
            if stopped.any():
                np.clip(q, self._lo, self._hi, out=q)
                qd[stopped] = 0.0
