"""The simulated plant: a kinematic, velocity-controlled robot, as in the paper."""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["Plant"]


class Plant:
    """θ ← θ + clip(u, ±v_max)·Δt, with faulty joints ignoring their command
    (locked or forced to a velocity, or unpowered and moved by the arm's dynamics).

    Args:
        q0: (n,) initial joint positions, rad | m (copied).
        v_max: (n,) velocity limits, rad/s | m/s; a non-finite or non-positive
            entry means "no limit".
        dynamics: a :class:`~sparedof.sim.unpowered.UnpoweredDynamics` that moves
            the unpowered joints (:meth:`unpower`); None: they cannot be simulated.

    Attributes:
        q: (n,) current joint positions, rad | m (updated in place by :meth:`move`).
    """

    def __init__(self, q0: np.ndarray, v_max: np.ndarray, dynamics: Any = None) -> None:
        n = q0.shape[0]
        self._dynamics = dynamics  # an UnpoweredDynamics, for unpowered joints
        self._free = np.zeros(n, dtype=bool)  # unpowered joints, moved by the dynamics
        self._friction = np.zeros(n)
        self._qd = np.zeros(n)  # joint velocities of the last step, rad/s | m/s
        self._u_prev = np.zeros(n)
        self.q = np.array(q0, dtype=float)
        v_max = np.asarray(v_max, dtype=float)
        self._v_max = np.where(np.isfinite(v_max) & (v_max > 0), v_max, np.inf)
        self._u = np.zeros(n)
        self._overridden = np.zeros(n, dtype=bool)  # joints whose command the plant ignores
        self._forced = np.zeros(n)  # their velocity

    @property
    def faulty(self) -> np.ndarray:
        """(n,) bool: the joints whose command the plant ignores (a copy)."""
        return self._overridden | self._free

    @property
    def any_faulty(self) -> bool:
        """True once a joint is faulty (and not repaired)."""
        return bool(self._overridden.any() or self._free.any())

    @property
    def can_unpower(self) -> bool:
        """True when the plant has the dynamics an unpowered joint needs."""
        return self._dynamics is not None

    def unpower(self, joint: int, friction: float) -> None:
        """From now on joint ``joint`` moves by the arm's dynamics, against a viscous
        ``friction`` N·m·s/rad (needs ``dynamics``)."""
        self._free[joint] = True
        self._friction[joint] = friction

    def fault(self, joint: int, velocity: float) -> None:
        """From now on joint ``joint`` moves at ``velocity`` rad/s | m/s (0: locked)."""
        self._overridden[joint] = True
        self._forced[joint] = velocity

    def repair(self, joint: int) -> None:
        """From now on joint ``joint`` follows its command again."""
        self._overridden[joint] = False
        self._free[joint] = False
        self._forced[joint] = 0.0

    def move(self, command: np.ndarray, dt: float) -> None:
        """Apply ``command`` (n,) rad/s | m/s for ``dt`` s (clipped, faults overriding)."""
        u = self._u
        np.clip(command, -self._v_max, self._v_max, out=u)
        if self._overridden.any():
            u[self._overridden] = self._forced[self._overridden]
        if self._dynamics is not None and self._free.any():
            self._dynamics.move(self.q, self._qd, self._free, self._friction, self._u_prev, u, dt)
        else:
            self.q += u * dt
            self._qd[:] = u
        self._u_prev[:] = u
