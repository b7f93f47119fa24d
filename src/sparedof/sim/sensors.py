"""Simulated sensors: what a camera would measure, computed from the true robot."""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np

from sparedof.errors import ConfigurationError, NotVisibleError
from sparedof.tasks.base import State

__all__ = ["FeatureSensor"]


class _Features(Protocol):
    @property
    def size(self) -> int: ...

    def value(self, q: np.ndarray) -> np.ndarray: ...


class FeatureSensor:
    """The simulated camera: image features of the true robot, with optional noise.

    It computes the features from Pinocchio's forward kinematics (the truth), then
    adds zero-mean Gaussian pixel noise and rounds to a pixel grid if asked. An
    adaptive task only ever sees this output.

    Args:
        features: an ``ImageFeatures`` (``value(q) -> (m,)`` px, ``size``).
        noise_px: standard deviation of the additive pixel noise, px (0: none).
        quantize_px: pixel grid step, px (e.g. 1.0 for integer pixels); None: none.
        seed: seed of the noise generator, so runs are reproducible.

    Raises:
        ConfigurationError: ``noise_px < 0`` or ``quantize_px <= 0``.
    """

    def __init__(
        self,
        features: _Features,
        noise_px: float = 0.0,
        quantize_px: float | None = None,
        seed: int | None = 0,
    ) -> None:
        if not (math.isfinite(noise_px) and noise_px >= 0.0):
            raise ConfigurationError(f"noise_px must be a finite value >= 0 px, got {noise_px}")
        if quantize_px is not None and not (math.isfinite(quantize_px) and quantize_px > 0.0):
            raise ConfigurationError(f"quantize_px must be > 0 px or None, got {quantize_px}")
        self.features = features
        self.noise_px = float(noise_px)
        self.quantize_px = None if quantize_px is None else float(quantize_px)
        self._rng = np.random.default_rng(seed)

    @property
    def size(self) -> int:
        """Number of measured values m (2 per point per camera)."""
        return int(self.features.size)

    def __call__(self, state: State) -> np.ndarray:
        """Measure the features at ``state.q``, px, (m,).

        Raises:
            NotVisibleError: a point is behind a camera (no pixel exists for it).
        """
        x = np.asarray(self.features.value(state.q), dtype=float)
        if not np.all(np.isfinite(x)):
            raise NotVisibleError(f"features at q={np.asarray(state.q).tolist()} are not finite")
        if self.noise_px > 0.0:
            x = x + self._rng.normal(0.0, self.noise_px, size=x.shape)
        if self.quantize_px is not None:
            x = np.round(x / self.quantize_px) * self.quantize_px
        return x
