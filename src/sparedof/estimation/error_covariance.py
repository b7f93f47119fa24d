"""C: the covariance of the noise-induced error of a row of Ĵ, per unit noise of Δx.

The error E = Ĵ − J of eq. (4) obeys E ← E (I − Δθ Kᵀ) + ν Kᵀ (ν the noise of the
innovation), so per row::

    C ← (I − K Δθᵀ) C (I − Δθ Kᵀ) + K Kᵀ,    C(0) = 0        (rad⁻²)

(the prior's error is a bias, which the singular values show). P is no measure of
it: a wound-up direction has a huge P but an error that has not grown since it was
last excited. ‖(Ĵ − J) T‖ for an (n, k) orthonormal T is then about
σ̂ (2 m λ_max(Tᵀ C T))^½ (:meth:`EstimateSnapshot.uncertainty
<sparedof.estimation.snapshot.EstimateSnapshot.uncertainty>`).

C is stored unsymmetrised as D (only its symmetric part is C): then the update is
the rank-1 D ← D + g Kᵀ, with g = a K − (D + Dᵀ) Δθ, a = Δθᵀ C Δθ + 1. Its right
factor is the gain of eq. (4), so the estimator stacks D below Ĵ and updates both
with one product (:meth:`left_factor`); :meth:`update` does it alone.
"""

from __future__ import annotations

import numpy as np

__all__ = ["ErrorCovariance"]


class ErrorCovariance:
    """C for n joints (see the module doc).

    Args:
        n: joints.
        storage: an (n, n) array to hold D (e.g. rows of the estimator's [Ĵ; D]),
            zeroed; None: its own.
    """

    def __init__(self, n: int, storage: np.ndarray | None = None) -> None:
        self.D = np.zeros((n, n)) if storage is None else storage
        self.D[...] = 0.0
        self._t = np.empty(n)

    def left_factor(self, h: np.ndarray, K: np.ndarray, g: np.ndarray) -> np.ndarray:
        """Turn ``g`` = D h (given, (n,)) into the left factor of D ← D + g Kᵀ, in place.

        Args:
            h: Δθ, rad. K: the gain of this update, rad⁻¹. g: D Δθ on entry.
        """
        t = self._t
        h.dot(self.D, out=t)  # Dᵀ Δθ
        np.add(g, t, out=g)  # 2 C Δθ = (D + Dᵀ) Δθ
        a = 0.5 * float(h.dot(g)) + 1.0
        np.multiply(K, a, out=t)
        np.subtract(t, g, out=g)
        return g

    def update(self, h: np.ndarray, K: np.ndarray) -> None:
        """C ← (I − K hᵀ) C (I − h Kᵀ) + K Kᵀ (h = Δθ rad, K rad⁻¹)."""
        g = self.left_factor(h, K, self.D.dot(h))
        self.D += np.multiply.outer(g, K)

    @property
    def matrix(self) -> np.ndarray:
        """(n, n) C, rad⁻², symmetric (a new array)."""
        return 0.5 * (self.D + self.D.T)
