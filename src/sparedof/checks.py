"""Input checks and read-only marking shared by every module (ground floor, numpy only).

Each check either returns the value in the form the caller works with or raises a
:class:`~sparedof.errors.SparedofError` subclass whose message names the argument,
what was expected and what was given. Complex values are refused everywhere: every
quantity in sparedof is real.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from sparedof.errors import ConfigurationError, NonFiniteError, ShapeError

__all__ = ["as_array", "as_vector", "non_negative", "positive", "readonly"]


def readonly(a: np.ndarray) -> np.ndarray:
    """Mark ``a`` read-only in place and return it (no copy)."""
    a.flags.writeable = False
    return a


def _to_float_array(name: str, value: Any, expected: str) -> np.ndarray:
    try:
        if np.iscomplexobj(value):
            raise ShapeError(name, expected, "complex values")
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError) as err:
        if isinstance(err, ShapeError):
            raise
        given = f"{type(value).__name__} {value!r:.60}"
        raise ShapeError(name, expected, given) from None


def as_array(
    name: str, value: Any, shape: tuple[int | None, ...], *, finite: bool = True
) -> np.ndarray:
    """``value`` as a float array of ``shape`` (None: any size on that axis).

    Not copied when it already is one. Raises ShapeError (wrong shape, ragged, text,
    complex) or NonFiniteError (NaN or inf, when ``finite``).
    """
    sizes = ["any" if s is None else str(s) for s in shape]
    expected = "(" + ", ".join(sizes) + ("," if len(sizes) == 1 else "") + ")"
    a = _to_float_array(name, value, expected + " floats")
    wrong = [s is not None and s != d for s, d in zip(shape, a.shape, strict=False)]
    if a.ndim != len(shape) or any(wrong):
        raise ShapeError(name, expected, a.shape)
    if finite and not np.isfinite(a).all():
        raise NonFiniteError(f"{name} holds NaN or inf")
    return a


def as_vector(name: str, value: Any, n: int | None = None, *, finite: bool = True) -> np.ndarray:
    """``value`` as a float vector of length ``n`` (any length if None); see :func:`as_array`.

    The hot path (a float64 vector of the right length) costs one plain-float sum.
    """
    fast = type(value) is np.ndarray and value.dtype == np.float64 and value.ndim == 1
    # a plain-float sum tells finite; it overflows only near 1e308, and then the
    # full check in as_array decides
    if (
        fast
        and (n is None or value.shape[0] == n)
        and (not finite or math.isfinite(sum(value.tolist())))
    ):
        return value
    return as_array(name, value, (n,), finite=finite)


def positive(name: str, value: Any, *, integer: bool = False) -> Any:
    """``value`` as a finite number > 0 (an int if ``integer``), else ConfigurationError."""
    kind = "a positive integer" if integer else "a finite number > 0"
    if isinstance(value, (bool, complex, np.bool_, np.complexfloating)):
        raise ConfigurationError(f"{name} must be {kind}, got {value!r}")
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ConfigurationError(f"{name} must be {kind}, got {value!r}") from None
    if not (math.isfinite(x) and x > 0) or (integer and x != int(x)):
        raise ConfigurationError(f"{name} must be {kind}, got {value!r}")
    return int(x) if integer else x


def non_negative(name: str, value: Any) -> float:
    """``value`` as a finite float >= 0, else ConfigurationError (see :func:`positive`)."""
    real = isinstance(value, (int, float, np.integer, np.floating))
    if real and not isinstance(value, (bool, np.bool_)) and value == 0:
        return 0.0
    try:
        return float(positive(name, value))
    except ConfigurationError:
        raise ConfigurationError(f"{name} must be a finite number >= 0, got {value!r}") from None
