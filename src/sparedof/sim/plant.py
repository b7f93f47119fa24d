"""The simulated plant: a kinematic, velocity-controlled robot, as in the paper."""

from __future__ import annotations

import numpy as np

__all__ = ["Plant"]


class Plant:
    """θ ← θ + clip(u, ±v_max)·Δt, with faulty joints ignoring their command.

    Args:
        q0: (n,) initial joint positions, rad | m (copied).
        v_max: (n,) velocity limits, rad/s | m/s; a non-finite or non-positive
            entry means "no limit".

    Attributes:
        q: (n,) current joint positions, rad | m (updated in place by :meth:`move`).
    """

    def __init__(self, q0: np.ndarray, v_max: np.ndarray) -> None:
        n = q0.shape[0]
        self.q = np.array(q0, dtype=float)
        v_max = np.asarray(v_max, dtype=float)
        self._v_max = np.where(np.isfinite(v_max) & (v_max > 0), v_max, np.inf)
        self._u = np.zeros(n)
        self._overridden = np.zeros(n, dtype=bool)  # joints whose command the plant ignores
        self._forced = np.zeros(n)  # their velocity

    def fault(self, joint: int, velocity: float) -> None:
        """From now on joint ``joint`` moves at ``velocity`` rad/s | m/s (0: locked)."""
        self._overridden[joint] = True
        self._forced[joint] = velocity

    def move(self, command: np.ndarray, dt: float) -> None:
        """Apply ``command`` (n,) rad/s | m/s for ``dt`` s (clipped, faults overriding)."""
        u = self._u
        np.clip(command, -self._v_max, self._v_max, out=u)
        if self._overridden.any():
            u[self._overridden] = self._forced[self._overridden]
        self.q += u * dt
