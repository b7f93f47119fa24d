"""Fault injection: a sensor wrapper that makes a tracker misbehave on purpose.

:class:`FaultySensor` wraps any feature sensor (the simulated ``FeatureSensor``, the
rendered-image ``ImageSensor``, a user's function) and, per frame (per new time
stamp), corrupts its output the ways a real tracker does:

- ``outliers``: each image point, independently, is replaced by a wrong position
  with this probability: ``outlier_px`` px away in a random direction, or (0)
  anywhere in its camera's image;
- ``missing``: in this fraction of the frames one random point is missing (NaN);
- ``occlude``: ``"name@t0:t1"`` hides a point between t0 and t1 s (in every camera;
  ``"cam/name@t0:t1"`` in one). Several: separated by ``;``.

It returns a :class:`~sparedof.measurement.Measurement`. What it did is kept for
the benchmarks (``last_outliers``, ``last_hidden``, counts): the truth about the
faults, which the controller never reads. The scenario parameters of the same
names build it (``tasks/paper_4dof.py``, ``tasks/urdf_swap.py``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any, NamedTuple

import numpy as np

from sparedof.errors import ConfigurationError, NameNotFound
from sparedof.measurement import Measurement, as_measurement

__all__ = ["FaultySensor", "Occlusion", "parse_occlusions"]


class Occlusion(NamedTuple):
    """A point hidden over a time window.

    Attributes:
        name: the point's name (``point1``), or ``camera/point`` for one camera.
        t0, t1: the window, s (hidden for t0 <= t < t1).
    """

    name: str
    t0: float
    t1: float


def parse_occlusions(spec: str) -> list[Occlusion]:
    """``"point1@10:12; cam2/point2@3:4"`` → occlusions ("" → none).

    Raises:
        ConfigurationError: an item that is not ``name@t0:t1`` with 0 <= t0 < t1 (s).
    """
    out = []
    for item in (s.strip() for s in str(spec).replace(",", ";").split(";")):
        if not item:
            continue
        name, sep, window = item.rpartition("@")
        a, colon, b = window.partition(":")
        try:
            t0, t1 = float(a), float(b)
        except ValueError:
            t0 = t1 = math.nan
        if not sep or not colon or not name.strip() or not (0.0 <= t0 < t1 < math.inf):
            raise ConfigurationError(
                f"occlude: expected name@t0:t1 with 0 <= t0 < t1 (s), e.g. point1@10:12; "
                f"got {item!r}"
            )
        out.append(Occlusion(name.strip(), t0, t1))
    return out


def _fraction(name: str, value: float) -> float:
    v = float(value)
    if not (0.0 <= v <= 1.0):
        raise ConfigurationError(f"{name} must be a fraction in [0, 1], got {value!r}")
    return v


class FaultySensor:
    """A sensor whose output gets outliers, missing points and occlusions.

    Args:
        sensor: ``sensor(state) -> x`` (m,) px or a ``Measurement``; with
            ``features`` (an ``ImageFeatures``) the point names and image sizes are
            read from it.
        outliers: probability that a point is wrong in a frame, in [0, 1].
        outlier_px: how far a wrong point lands, px (> 0), or 0: anywhere in its image.
        missing: fraction of frames in which one random point is missing, in [0, 1].
        occlude: occlusions, ``"name@t0:t1; ..."`` or a list of :class:`Occlusion`.
        seed: seed of the fault generator.
        point_names: one name per point (m / 2), when the sensor has no ``features``.
        image_size: (width, height) px of every image, when the sensor has no
            ``features``.

    Attributes:
        last_outliers: (P,) bool, the points made wrong in the last frame.
        last_hidden: (P,) bool, the points removed (missing or occluded) in the last frame.
        outlier_count, hidden_count: (P,) int, frames each point was wrong / removed.

    Raises:
        ConfigurationError: a fraction outside [0, 1], a negative ``outlier_px``, a bad
            occlusion, or names/sizes that do not fit. NameNotFound: an occlusion
            names a point the sensor does not have (the valid names are listed).
    """

    def __init__(
        self,
        sensor: Callable[[Any], Any],
        *,
        outliers: float = 0.0,
        outlier_px: float = 0.0,
        missing: float = 0.0,
        occlude: str | Sequence[Occlusion] = "",
        seed: int | None = 0,
        point_names: Sequence[str] | None = None,
        image_size: tuple[float, float] = (640.0, 480.0),
    ) -> None:
        if not callable(sensor):
            raise ConfigurationError(f"sensor must be callable state -> x, got {sensor!r}")
        self.sensor = sensor
        self.features = getattr(sensor, "features", None)
        self.outliers = _fraction("outliers", outliers)
        self.missing = _fraction("missing", missing)
        if not (math.isfinite(outlier_px) and outlier_px >= 0.0):
            raise ConfigurationError(f"outlier_px must be >= 0 px, got {outlier_px!r}")
        self.outlier_px = float(outlier_px)
        self.occlusions = parse_occlusions(occlude) if isinstance(occlude, str) else list(occlude)
        names, sizes = self._layout(point_names, image_size)
        self.point_names = names
        self._sizes = sizes  # (P, 2) width, height of each point's image
        self._hide = self._occlusion_masks(names)
        self._rng = np.random.default_rng(seed)
        P = len(names)
        self.last_outliers = np.zeros(P, dtype=bool)
        self.last_hidden = np.zeros(P, dtype=bool)
        self.outlier_count = np.zeros(P, dtype=int)
        self.hidden_count = np.zeros(P, dtype=int)
        self._t: float | None = None
        self._last: Measurement | None = None

    @property
    def size(self) -> int:
        """Number of values m (2 per point)."""
        return 2 * len(self.point_names)

    def _layout(
        self, point_names: Sequence[str] | None, image_size: tuple[float, float]
    ) -> tuple[list[str], np.ndarray]:
        feats = self.features
        cams = getattr(feats, "cameras", None)
        pts = getattr(getattr(feats, "points", None), "names", None)
        if point_names is None and cams is not None and pts is not None:
            names = [f"{c.name}/{p}" for c in cams for p in pts]
            sizes = [(float(c.width), float(c.height)) for c in cams for _ in pts]
            return names, np.array(sizes)
        size = getattr(self.sensor, "size", None)
        if point_names is None:
            if size is None:
                raise ConfigurationError(
                    "FaultySensor: give point_names (the sensor has no features and no size)"
                )
            point_names = [f"p{i}" for i in range(int(size) // 2)]
        names = [str(n) for n in point_names]
        w, h = (float(v) for v in image_size)
        return names, np.tile([w, h], (len(names), 1))

    def _occlusion_masks(self, names: list[str]) -> list[tuple[float, float, np.ndarray]]:
        short = [n.rsplit("/", 1)[-1] for n in names]
        valid = sorted(set(short) | set(names))
        out = []
        for occ in self.occlusions:
            mask = np.array([occ.name in (full, s) for full, s in zip(names, short, strict=True)])
            if not mask.any():
                raise NameNotFound(occ.name, valid, context="the sensor's points (occlude)")
            out.append((occ.t0, occ.t1, mask))
        return out

    def __call__(self, state: Any) -> Measurement:
        """The inner sensor's features at ``state``, with this frame's faults.

        A second call at the same time stamp returns the same (faulty) frame.
        """
        t = float(state.t)
        if self._last is not None and t == self._t:
            return self._last
        P = len(self.point_names)
        x, valid = as_measurement("FaultySensor: sensor(state)", self.sensor(state), 2 * P)
        x = x.copy()
        pts = x.reshape(P, 2)
        wrong = self._rng.random(P) < self.outliers
        if wrong.any():
            pts[wrong] = self._wrong_positions(pts[wrong], self._sizes[wrong])
        hidden = np.zeros(P, dtype=bool)
        if self.missing > 0.0 and self._rng.random() < self.missing:
            hidden[self._rng.integers(P)] = True
        for t0, t1, mask in self._hide:
            if t0 <= t < t1:
                hidden |= mask
        pts[hidden] = np.nan
        valid = valid & ~np.repeat(hidden, 2)
        self.last_outliers = wrong & ~hidden
        self.last_hidden = hidden
        self.outlier_count += self.last_outliers
        self.hidden_count += hidden
        self._t, self._last = t, Measurement(x, valid)
        return self._last

    def _wrong_positions(self, true: np.ndarray, sizes: np.ndarray) -> np.ndarray:
        k = len(true)
        if self.outlier_px > 0.0:
            phi = self._rng.uniform(0.0, 2.0 * math.pi, k)
            return true + self.outlier_px * np.column_stack([np.cos(phi), np.sin(phi)])
        return self._rng.uniform(0.0, 1.0, (k, 2)) * sizes
