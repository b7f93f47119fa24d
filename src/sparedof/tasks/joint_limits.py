"""The pinv resolution's soft limit-avoidance task, built from a JointLimits.

(``JointLimits`` itself, the position and velocity limit, lives in
``sparedof.limits``; it is re-exported here for ``sparedof.tasks.JointLimits``.)

The task follows the safe/critical-zone idea of ViSP's joint-limit avoidance: each
joint has a safe zone [q_min + ρ₀Δ, q_max − ρ₀Δ] (Δ = q_max − q_min). Inside it
nothing happens. In the band beyond it, an activation a ∈ [0, 1] grows smoothly (a
C¹ smoothstep) and reaches 1 at the critical boundary, a fraction ρ₁ of the band
further. Row i of the task is a_i·e_iᵀ with error a_i·(q_safe,i − q_i), so the task
fades in and out continuously and pulls the joint back to its safe zone (rad).
The hard limits themselves are the box of ``JointLimits.bounds``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from sparedof.checks import readonly
from sparedof.limits import JointLimits
from sparedof.tasks.base import State, Task


class LimitAvoidance(Task):
    """Pulls joints in the avoidance band back to their safe zone (see module doc).

    Args:
        limits: the JointLimits (its ``safe``, ``critical``, ``avoidance_gain``,
            ``avoidance_damping`` and ``name``).
    """

    def __init__(self, limits: JointLimits) -> None:
        super().__init__(limits.name, limits.avoidance_gain, 1.0, limits.avoidance_damping)
        self.limits = limits
        lo, hi = limits.q_min, limits.q_max
        finite = np.isfinite(lo) & np.isfinite(hi)
        span = np.where(finite, hi - lo, 0.0)
        band = limits.safe * span
        self._finite = finite
        self._safe_lo = np.where(finite, lo + band, -np.inf)
        self._safe_hi = np.where(finite, hi - band, np.inf)
        self._width = np.where(finite, limits.critical * band, 1.0)
        n = limits.n
        self._J = readonly(np.zeros((n, n)))
        self._e = readonly(np.zeros(n))
        self._a = readonly(np.zeros(n))
        # plain floats for the per-joint loop (infinite limits never activate)
        self._lo_l = self._safe_lo.tolist()
        self._hi_l = self._safe_hi.tolist()
        self._w_l = self._width.tolist()
        self._key: bytes | None = None
        self.active = False

    @property
    def size(self) -> int:
        return self.limits.n

    def _update(self, q: np.ndarray) -> None:
        """Activation, error and Jacobian at q, in one pass of plain floats (n is small).

        Each change makes new read-only arrays: what a caller holds is never overwritten.
        """
        key = q.tobytes()
        if key == self._key:
            return
        lo, hi, width = self._lo_l, self._hi_l, self._w_l
        values = q.tolist()
        if not self.active and all(
            l_ <= qi <= h_ for qi, l_, h_ in zip(values, lo, hi, strict=True)
        ):
            self._key = key  # still all in the safe zone: a, e and J stay zero
            return
        n = len(values)
        a, e, J = np.zeros(n), np.zeros(n), np.zeros((n, n))
        for i, qi in enumerate(values):
            if qi < lo[i]:
                x = (lo[i] - qi) / width[i]
                bound = lo[i]
            elif qi > hi[i]:
                x = (qi - hi[i]) / width[i]
                bound = hi[i]
            else:
                continue
            if x > 1.0:
                x = 1.0
            ai = x * x * (3.0 - 2.0 * x)
            a[i] = J[i, i] = ai
            e[i] = ai * (bound - qi)
        self._a, self._e, self._J = readonly(a), readonly(e), readonly(J)
        self.active = bool(a.any())
        self._key = key

    def engaged(self, q: np.ndarray) -> bool:
        """True when some joint of q (rad | m, float array) is beyond its safe zone."""
        self._update(q)
        return self.active

    def activation(self, q: np.ndarray) -> np.ndarray:
        """a_i ∈ [0, 1] per joint: 0 in the safe zone, 1 past the critical boundary
        (read-only)."""
        self._update(np.asarray(q, dtype=float))
        return self._a

    def error(self, state: State) -> np.ndarray:
        """a_i·(q_safe,i − q_i), rad (read-only)."""
        self._update(state.q)
        return self._e

    def jacobian(self, state: State) -> np.ndarray:
        """diag(a), (n, n) (read-only)."""
        self._update(state.q)
        return self._J

    def metrics(self) -> dict[str, Any]:
        return {"activation": self._a}


__all__ = ["JointLimits", "LimitAvoidance"]
