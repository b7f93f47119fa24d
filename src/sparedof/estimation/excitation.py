"""How much each joint direction has been moved: E = Σ Δθ Δθᵀ / |Δθ|² (no forgetting).

Each accepted update adds one unit of trace, so vᵀ E v counts the "step-equivalents"
of excitation along a unit direction v. The detectors call a direction with too
little of it unknown rather than redundant.
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["ExcitationMeter"]

#: Rows Δθ/|Δθ| that wait before they are added to E as one product.
BUFFER = 16


class ExcitationMeter:
    """E for n joints (dimensionless, trace = accepted updates)."""

    def __init__(self, n: int) -> None:
        self._E = np.zeros((n, n))
        self._rows = np.empty((BUFFER, n))
        self._row_views = list(self._rows)
        self._count = 0

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        del state["_row_views"]  # views: a copy would not share the rows
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._row_views = list(self._rows)

    def add(self, h: np.ndarray, inv_norm: float) -> None:
        """Add the direction of h (rad), given 1/|h| (rad⁻¹)."""
        k = self._count
        np.multiply(h, inv_norm, out=self._row_views[k])
        self._count = k + 1
        if k + 1 == BUFFER:
            self._flush()

    def _flush(self) -> None:
        k = self._count
        if k:
            H = self._rows[:k]
            self._E += H.T.dot(H)
            self._count = 0

    @property
    def matrix(self) -> np.ndarray:
        """(n, n) E (a new array)."""
        self._flush()
        return self._E.copy()
