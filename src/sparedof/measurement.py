"""What a sensor returns: the features and which of them are valid (ground floor, numpy only).

A real tracker loses points (occlusion, a point leaving the image) and sometimes
reports a wrong one. The sensor contract of the adaptive servo is therefore
``sensor(state) -> Measurement(x, valid)``, or a plain (m,) array in which NaN marks
a missing value. :func:`as_measurement` turns either into one checked form:

- ``x``: (m,) float, task units (px); NaN exactly where ``valid`` is False;
- ``valid``: (m,) bool.

An infinite value is not a missing value: it is a broken sensor, and raises.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

from sparedof.errors import NonFiniteError, ShapeError

__all__ = ["Measurement", "as_measurement"]


class Measurement(NamedTuple):
    """Features and their validity.

    Attributes:
        x: (m,) features, task units (px); NaN where not valid.
        valid: (m,) bool, True where the sensor has a value.
    """

    x: np.ndarray
    valid: np.ndarray


def as_measurement(name: str, value: Any, m: int) -> Measurement:
    """A sensor's output as a checked :class:`Measurement` of m values.

    Args:
        name: what to call the value in errors (e.g. ``"servo: sensor(state)"``).
        value: a :class:`Measurement` (or any ``(x, valid)`` pair with attributes
            ``x`` and ``valid``), or an (m,) array with NaN for missing values.
        m: the number of values expected.

    Raises:
        ShapeError: x or valid is not (m,), or x is not numbers.
        NonFiniteError: x holds inf (a broken sensor, not a missing value).
    """
    valid_in = getattr(value, "valid", None)
    raw = getattr(value, "x", None) if valid_in is not None else value
    x = raw if type(raw) is np.ndarray and raw.dtype == np.float64 else None
    if x is None:
        try:
            x = np.asarray(raw, dtype=float)
        except (TypeError, ValueError):
            raise ShapeError(name, f"({m},) floats", f"{type(raw).__name__}") from None
    if x.shape != (m,):
        raise ShapeError(name, f"({m},)", x.shape)
    if valid_in is None:
        if math.isfinite(sum(x.tolist())):  # the usual case: all there, no numpy call
            return Measurement(x, _all_valid(m))
        valid = ~np.isnan(x)
    else:
        valid = np.asarray(valid_in, dtype=bool)
        if valid.shape != (m,):
            raise ShapeError(f"{name}.valid", f"({m},)", valid.shape)
        valid = valid & ~np.isnan(x)
    if np.isinf(x[valid]).any():
        raise NonFiniteError(f"{name} holds inf at {np.flatnonzero(np.isinf(x)).tolist()}")
    if not valid.all():
        x = np.where(valid, x, np.nan)
    return Measurement(x, valid)


_ALL: dict[int, np.ndarray] = {}


def _all_valid(m: int) -> np.ndarray:
    """A shared read-only all-True mask of length m."""
    a = _ALL.get(m)
    if a is None:
        a = np.ones(m, dtype=bool)
        a.flags.writeable = False
        _ALL[m] = a
    return a
