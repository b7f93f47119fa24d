"""Target paths in 3-D: a circle (the paper's task) and any parametric curve.

Ground floor: numpy, :mod:`sparedof.errors` and :mod:`sparedof.checks` only. A path is callable,
``path(t) -> (3,)`` in m, and holds still outside ``[0, duration]``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from sparedof.checks import as_vector, positive, readonly
from sparedof.errors import ConfigurationError, ShapeError, check_finite

__all__ = ["Circle", "ParametricPath", "Path"]


def _vec3(name: str, value: Any) -> np.ndarray:
    return readonly(np.array(as_vector(name, value, 3)))


def _time(t: Any) -> float:
    try:
        x = float(t)
    except (TypeError, ValueError):
        raise ConfigurationError(f"time t must be a number (s), got {t!r}") from None
    if math.isnan(x):
        raise ConfigurationError("time t must not be NaN")
    return x


class Path:
    """Base of the paths: ``position(t)``, ``positions(ts)``, ``duration``; callable."""

    duration: float

    def position(self, t: float) -> np.ndarray:  # pragma: no cover - abstract
        """Position (3,) at time ``t`` (s), m."""
        raise NotImplementedError

    def __call__(self, t: float) -> np.ndarray:
        return self.position(t)

    def positions(self, ts: Sequence[float] | np.ndarray) -> np.ndarray:
        """Positions (N, 3) at the times ``ts`` (s), m."""
        times = np.asarray(ts, dtype=float).reshape(-1)
        out = np.empty((times.size, 3))
        for i, t in enumerate(times):
            out[i] = self.position(float(t))
        return out

    def sample(self, n: int = 200) -> np.ndarray:
        """``n`` positions (n, 3) evenly spaced in time over ``[0, duration]``, m."""
        if int(n) < 2:
            raise ConfigurationError(f"sample needs n >= 2 points, got {n!r}")
        return self.positions(np.linspace(0.0, self.duration, int(n)))


class Circle(Path):
    """A circle traversed at constant speed, ``cycles`` times, then held at its end.

    The paper's target is ``Circle(center=(0.6, -0.05, 0.55), diameter=0.1,
    period=5.0, cycles=10)``: in the y-z plane (``normal=(1, 0, 0)``), starting
    at ``center + radius * e1`` = (0.6, 0, 0.55).

    The in-plane basis (e1, e2) is right-handed about ``normal`` (e1 × e2 =
    normal): e1 is world y projected into the plane (world z if ``normal`` is
    along y), so for ``normal=(1, 0, 0)`` e1 = +y, e2 = +z, and the motion runs
    counter-clockwise seen from +x.

    Args:
        center: (3,) centre, m.
        diameter: m, > 0.
        period: time of one turn, s, > 0.
        cycles: number of turns (may be fractional), > 0.
        normal: (3,) normal of the plane (normalised here).
        start_angle: angle at t = 0 from e1 towards e2, rad.
    """

    def __init__(
        self,
        center: Any,
        diameter: float,
        period: float,
        cycles: float = 1.0,
        normal: Any = (1.0, 0.0, 0.0),
        start_angle: float = 0.0,
    ) -> None:
        self.center = _vec3("center", center)
        self.diameter = positive("diameter", diameter)
        self.period = positive("period", period)
        self.cycles = positive("cycles", cycles)
        n = np.array(_vec3("normal", normal))
        norm = float(np.linalg.norm(n))
        if norm < 1e-12:
            raise ConfigurationError(f"normal must be non-zero, got {n.tolist()}")
        n /= norm
        start = float(start_angle)
        if not math.isfinite(start):
            raise ConfigurationError(f"start_angle must be finite, got {start_angle!r}")
        self.start_angle = start
        ref = np.array([0.0, 1.0, 0.0]) if abs(n[1]) < 0.9 else np.array([0.0, 0.0, 1.0])
        e1 = ref - (ref @ n) * n
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(n, e1)
        self.normal = n
        self.e1 = e1
        self.e2 = e2
        for a in (self.normal, self.e1, self.e2):
            readonly(a)
        self.radius = self.diameter / 2.0
        self.duration = self.period * self.cycles
        self._omega = 2.0 * math.pi / self.period

    def angle(self, t: float) -> float:
        """Angle on the circle at time ``t`` (clamped into [0, duration]), rad."""
        tc = min(max(_time(t), 0.0), self.duration)
        return self.start_angle + self._omega * tc

    def position(self, t: float) -> np.ndarray:
        """Position (3,) at time ``t`` (s), m; held at the ends outside [0, duration]."""
        a = self.angle(t)
        c, s = math.cos(a), math.sin(a)
        r = self.radius
        e1, e2, o = self.e1, self.e2, self.center
        return np.array(
            [
                o[0] + r * (c * e1[0] + s * e2[0]),
                o[1] + r * (c * e1[1] + s * e2[1]),
                o[2] + r * (c * e1[2] + s * e2[2]),
            ]
        )

    def velocity(self, t: float) -> np.ndarray:
        """Velocity (3,) at time ``t``, m/s (zero outside (0, duration))."""
        tt = _time(t)
        if tt < 0.0 or tt > self.duration:
            return np.zeros(3)
        a = self.angle(tt)
        k = self.radius * self._omega
        return k * (-math.sin(a) * self.e1 + math.cos(a) * self.e2)

    def __repr__(self) -> str:
        return (
            f"Circle(center={self.center.tolist()}, diameter={self.diameter}, "
            f"period={self.period}, cycles={self.cycles}, normal={self.normal.tolist()}, "
            f"start_angle={self.start_angle})"
        )


class ParametricPath(Path):
    """Any curve ``fn(t) -> (3,)`` for t in [0, duration], held at its ends outside.

    Args:
        fn: the curve, m, called with a float time in s.
        duration: s, > 0.
    """

    def __init__(self, fn: Callable[[float], Any], duration: float) -> None:
        if not callable(fn):
            raise ConfigurationError(f"fn must be callable, got {type(fn).__name__}")
        self.fn = fn
        self.duration = positive("duration", duration)
        _vec3("fn(0)", fn(0.0))  # fail early on a curve of the wrong shape

    def position(self, t: float) -> np.ndarray:
        """Position (3,) at time ``t`` (s), m, checked for shape and finiteness."""
        tc = min(max(_time(t), 0.0), self.duration)
        p = np.array(self.fn(tc), dtype=float)
        if p.shape != (3,):
            raise ShapeError(f"fn({tc})", "(3,)", p.shape)
        check_finite(f"fn({tc})", p)
        return p

    def __repr__(self) -> str:
        return (
            f"ParametricPath({getattr(self.fn, '__name__', self.fn)!r}, duration={self.duration})"
        )
