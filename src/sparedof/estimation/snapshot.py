"""What a detector may read of the estimator: a read-only snapshot at one check.

The estimator builds an :class:`EstimateSnapshot` on each detector check
(:meth:`JacobianEstimator.snapshot <sparedof.estimation.estimator.JacobianEstimator.snapshot>`)
and passes it to :meth:`Detector.observe <sparedof.estimation.detectors.Detector.observe>`.
It is the detectors' whole view of the estimator: a new detector reads these fields
and nothing else.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from sparedof.checks import readonly

__all__ = ["EstimateSnapshot"]


@dataclass(frozen=True)
class EstimateSnapshot:
    """The estimator's state at one check, read-only.

    A snapshot is valid for the check that received it: its arrays are read-only
    views of the estimator's state, which the next update changes (copy what you
    keep). Built by the estimator; detectors only read it.

    Eager fields:
        step: accepted updates so far (the check's time stamp).
        J: (m, n) the untruncated RLS estimate Ĵ, task units per rad (px/rad),
            read-only (not truncated by a latched redundancy).
        noise_variance: σ̂², the sensor noise on x per coordinate, px² (0: none or
            not yet known; then every uncertainty is 0 and detection is noise-free).
        read_factor, read_excitation, read_error_covariance: the estimator's readers
            behind the lazy fields (not for detectors).
        motion: (n,) the net joint displacement Σ Δθ over the accepted updates since
            the previous check while a redundancy is latched (zeros otherwise),
            rad | m, read-only (None: not kept).

    Lazy fields (read when first accessed, then kept): :attr:`pivots`, :attr:`U`,
    :attr:`excitation`, :attr:`error_covariance`.
    """

    step: int
    J: np.ndarray
    noise_variance: float
    read_factor: Callable[[], tuple[np.ndarray, np.ndarray]] = field(repr=False)
    read_excitation: Callable[[], np.ndarray] = field(repr=False)
    read_error_covariance: Callable[[], np.ndarray] = field(repr=False)
    motion: np.ndarray | None = field(default=None, repr=False)

    @property
    def noisy(self) -> bool:
        """Whether the estimator has seen sensor noise (σ̂ > 0)."""
        return self.noise_variance > 0.0

    @cached_property
    def _factor(self) -> tuple[np.ndarray, np.ndarray]:
        U, d = self.read_factor()
        return readonly(U), readonly(d)

    @property
    def pivots(self) -> np.ndarray:
        """(n,) d of P = U diag(d) Uᵀ, rad⁻² (for a matrix form: of its symmetric part).
        1/d_j are the information pivots; a wound-up direction has a large d_j."""
        return self._factor[1]

    @property
    def U(self) -> np.ndarray:
        """(n, n) unit upper-triangular factor of P; column j is the direction of d_j."""
        return self._factor[0]

    @cached_property
    def excitation(self) -> np.ndarray:
        """(n, n) E = Σ Δθ Δθᵀ / |Δθ|² over accepted updates (step-equivalents)."""
        return readonly(self.read_excitation())

    @cached_property
    def error_covariance(self) -> np.ndarray:
        """(n, n) C, the noise-induced error covariance of a row of Ĵ per unit noise
        variance of Δx, rad⁻² (P, its bound at steady excitation, if C is not kept)."""
        return readonly(self.read_error_covariance())

    @property
    def shape(self) -> tuple[int, int]:
        """(m, n)."""
        m, n = self.J.shape
        return m, n

    def uncertainty(self, T: np.ndarray) -> float:
        """About how far ‖Ĵ T‖₂ may be from ‖J T‖₂ by sensor noise alone, px/rad.

        σ̂ (2 m λ_max(Tᵀ C T))^½ for an (n, k) orthonormal T; 0 when σ̂ = 0 or k = 0.
        """
        var = self.noise_variance
        if var == 0.0 or T.shape[1] == 0:
            return 0.0
        C = self.error_covariance
        lam = float(np.linalg.eigvalsh(T.T @ C @ T)[-1])
        return math.sqrt(2.0 * var * self.J.shape[0] * max(lam, 0.0))
