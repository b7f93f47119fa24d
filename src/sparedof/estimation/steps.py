"""Which (Δθ, Δx) pairs reach the estimator: the dead zone and the step summing.

- Dead zone: a step with |Δθ| ≤ ``dead_zone`` (rad) is not an update. A robot at
  rest (Δθ = 0, or encoder noise below the dead zone) then neither forgets nor
  learns noise slopes.
- Summing: with ``min_motion2`` > 0 (rad²), consecutive steps are summed until
  |ΣΔθ|² ≥ min_motion2 or ``max_steps`` steps are summed, then released as one
  update. Under sensor noise the noise of ΣΔx stays that of two measurements while
  the motion grows. While a sum is open, dead-zone steps are added to it too, so
  that ΣΔx stays the difference of two measurements.
"""

from __future__ import annotations

import numpy as np

__all__ = ["StepFilter"]


class StepFilter:
    """Dead zone and step summing for an (m, n) estimator (see the module doc).

    Args:
        n, m: joints and task coordinates.
        dead_zone: rad, ≥ 0.
        min_motion2: |ΣΔθ|² a summed update needs, rad² (0: no summing).
        max_steps: release a sum after this many steps, ≥ 1.
    """

    def __init__(self, n: int, m: int, dead_zone: float, min_motion2: float, max_steps: int):
        self.dead_zone2 = float(dead_zone) ** 2
        self.min_motion2 = float(min_motion2)
        #: Whether steps are summed (else only dead-zone steps are refused).
        self.sums = self.min_motion2 > 0.0
        self.max_steps = int(max_steps)
        self._h = np.zeros(n)
        self._y = np.zeros(m)
        self._count = 0

    @property
    def pending(self) -> int:
        """Steps summed and not yet released."""
        return self._count

    def accept(
        self, h: np.ndarray, y: np.ndarray, hh: float
    ) -> tuple[np.ndarray, np.ndarray, float] | None:
        """The update to make for the step (h = Δθ rad, y = Δx, hh = |h|² rad²), or None.

        Returns (Δθ, Δx, |Δθ|²) of the update (the step itself, or the released sum),
        or None when the step is in the dead zone or held in the sum.
        """
        if hh <= self.dead_zone2:
            if self._count:  # keep ΣΔx the difference of two measurements
                self._h += h
                self._y += y
            return None
        if not self.sums:
            return h, y, hh
        self._h += h
        self._y += y
        self._count += 1
        hh = float(self._h.dot(self._h))
        if hh < self.min_motion2 and self._count < self.max_steps:
            return None
        h, y = self._h.copy(), self._y.copy()
        self._h[:] = 0.0
        self._y[:] = 0.0
        self._count = 0
        return h, y, hh
