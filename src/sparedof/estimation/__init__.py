"""Online Jacobian estimation (numpy only) and redundancy detection.

- :class:`JacobianEstimator`: eq. (4) of Hosoda & Asada, with the covariance as
  Bierman's U, d (default) or plain P; wind-up bounded by a dead zone and a pivot clamp.
- :class:`GapDetector` (``"gap"``), :class:`PivotDetector` (``"pivot"``): find the
  joint directions the task does not need; latch, keep the estimate truncated,
  release when the task's rank grows again.

This package imports only numpy and :mod:`sparedof.errors`.
"""

from sparedof.estimation.certified import CertifiedEstimator
from sparedof.estimation.detectors import (
    DetectionEvent,
    Detector,
    GapDetector,
    PivotDetector,
    make_detector,
)
from sparedof.estimation.estimator import JacobianEstimator
from sparedof.estimation.ud import ud_compose, ud_factor

__all__ = [
    "CertifiedEstimator",
    "DetectionEvent",
    "Detector",
    "GapDetector",
    "JacobianEstimator",
    "PivotDetector",
    "make_detector",
    "ud_compose",
    "ud_factor",
]
