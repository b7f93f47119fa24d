"""Online Jacobian estimation (numpy only) and redundancy detection.

- :class:`JacobianEstimator`: eq. (4) of Hosoda & Asada, a composition of parts
  (step filter, covariance form, noise estimate, error covariance, excitation
  meter); the covariance as Bierman's U, d (default), the symmetric plain P (the
  reference) or eq. (5) as printed (``"literal"``).
- :class:`GapDetector` (``"gap"``), :class:`PivotDetector` (``"pivot"``): find the
  joint directions the task does not need from an :class:`EstimateSnapshot`;
  latch, keep the estimate truncated, release when the task's rank grows again.

This package imports only numpy and sparedof's ground floor (errors, checks,
kernels).
"""

from sparedof.estimation.certified import STATUS_REASONS, CertifiedEstimator
from sparedof.estimation.detectors import (
    DetectionEvent,
    Detector,
    GapDetector,
    PivotDetector,
    Proposal,
    Spectrum,
    make_detector,
)
from sparedof.estimation.estimator import JacobianEstimator
from sparedof.estimation.snapshot import EstimateSnapshot
from sparedof.estimation.ud import ud_compose, ud_factor

__all__ = [
    "STATUS_REASONS",
    "CertifiedEstimator",
    "DetectionEvent",
    "Detector",
    "EstimateSnapshot",
    "GapDetector",
    "JacobianEstimator",
    "PivotDetector",
    "Proposal",
    "Spectrum",
    "make_detector",
    "ud_compose",
    "ud_factor",
]
