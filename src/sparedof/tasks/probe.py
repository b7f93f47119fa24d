"""Probe: excite the joint directions an adaptive task's estimator has not seen yet.

An estimator never spares a direction it has not seen excited (it is *unknown*, not
redundant). The probe moves those directions on purpose. It reads the estimator's
excitation E = Σ Δθ Δθᵀ / |Δθ|² (step-equivalents per direction) and, while some
direction has less than ``threshold``, asks for a small multisine joint velocity in
the span V of those directions:

    v_probe = V Vᵀ a s(t),   s_j(t) = sin(2π f_j t + φ_j),   f_j spread over [f, 2f].

Its Jacobian is Vᵀ (one row per under-excited direction) and its error Vᵀ a s(t)
(gain 1, so that the stack's K e is v_probe): its error is a velocity reference, not
a function of q. Put it at the **top** of the stack. Once every direction is excited
(or after ``duration``) it is a single zero row and takes no room at all.
:meth:`Probe.dither` is a never-finishing probe for the lowest level (persistent
excitation of what the levels above spare).

Why, the two ways of using it, and what they were measured to do:
docs/notes/excitation.md.
"""

from __future__ import annotations

import math
from typing import Any, Literal

import numpy as np

from sparedof.checks import non_negative, positive, readonly
from sparedof.errors import ConfigurationError
from sparedof.tasks.base import State, Task

ProbeDirections = Literal["unexcited", "all"]

_NEVER = 1e12  # a dither's threshold: never reached, so a dither never finishes


class Probe(Task):
    """A top-priority excitation of the directions an estimator has not seen.

    Args:
        estimator: the ``JacobianEstimator`` to complete (it must have a detector,
            which is what accumulates ``excitation``).
        amplitude: a, the multisine's amplitude per joint, rad/s | m/s.
        frequency: f, lowest frequency of the multisine, Hz (the joints use f … 2f).
            Choose it so that a few periods fit in the estimator's memory
            (about dt / (1 − ρ) s): the probe must turn through every direction
            within it.
        threshold: excitation (step-equivalents) a direction needs before the probe
            leaves it; default 2.5× the detector's ``min_excitation``.
        directions: ``"unexcited"``: probe only the directions below ``threshold``
            (alongside a running task); ``"all"``: every joint direction, until all
            are above it (an identification phase, with the task switched off).
        duration: stop probing after this time, s, whatever is left (None: no limit).
        start: start probing at this time, s.
        seed: seed of the multisine's phases.
        name: task name.

    Attributes:
        active: True while some direction is still being probed.
        finished_at: the time the probe finished (all directions excited or
            ``duration`` reached), s; None before.
        estimator: the estimator it completes.

    Raises:
        ConfigurationError: an estimator without ``excitation`` or without a
            detector, a non-positive amplitude, frequency, threshold or duration, a
            negative start, or an unknown ``directions``.
    """

    def __init__(
        self,
        estimator: Any,
        amplitude: float = 0.05,
        frequency: float = 2.0,
        *,
        threshold: float | None = None,
        directions: ProbeDirections = "unexcited",
        duration: float | None = None,
        start: float = 0.0,
        seed: int = 0,
        name: str = "probe",
    ) -> None:
        super().__init__(name, gain=1.0, weight=1.0, damping=0.0)
        if not hasattr(estimator, "excitation"):
            raise ConfigurationError(
                f"{name}: the estimator has no 'excitation' (a JacobianEstimator is needed)"
            )
        if getattr(estimator, "detector", None) is None:
            raise ConfigurationError(
                f"{name}: the estimator has no detector, so it does not record its excitation; "
                "build it with detector='gap' or 'pivot'"
            )
        self.estimator = estimator
        self.amplitude = positive(f"{name}: amplitude", amplitude)
        self.frequency = positive(f"{name}: frequency", frequency)
        if threshold is None:
            threshold = 2.5 * float(getattr(estimator.detector, "min_excitation", 2.0))
        self.threshold = positive(f"{name}: threshold", threshold)
        self.duration = None if duration is None else positive(f"{name}: duration", duration)
        if directions not in ("unexcited", "all"):
            raise ConfigurationError(
                f"{name}: directions must be 'unexcited' or 'all', got {directions!r}"
            )
        self.directions = directions
        self.start = non_negative(f"{name}: start", start)
        n = int(np.shape(estimator.J)[1])
        self.n = n
        rng = np.random.default_rng(seed)
        self._phase = rng.uniform(0.0, 2.0 * math.pi, n)
        self._omega = 2.0 * math.pi * self.frequency * (1.0 + np.arange(n) / max(1, n - 1))
        self._none = readonly(np.zeros((n, 0)))
        self._all = readonly(np.eye(n))
        self._zero_row = readonly(np.zeros((1, n)))
        self._zero = readonly(np.zeros(1))
        self._V = self._none
        self._J = self._zero_row
        self._e = self._zero
        self._t_obs: float | None = None
        self.active = True
        self.finished_at: float | None = None
        self.min_excitation = 0.0

    @classmethod
    def dither(
        cls,
        estimator: Any,
        amplitude: float,
        frequency: float = 2.0,
        *,
        seed: int = 0,
        name: str = "dither",
    ) -> Probe:
        """A never-finishing multisine over every joint direction, for the lowest level.

        The stack confines it to what the levels above spare: a persistent excitation
        of their redundant directions. Put it in the lowest task's ``Level``
        (docs/notes/excitation.md). Arguments as for :class:`Probe`.
        """
        return cls(
            estimator,
            amplitude=amplitude,
            frequency=frequency,
            directions="all",
            threshold=_NEVER,
            seed=seed,
            name=name,
        )

    @property
    def size(self) -> int | None:
        return None  # the number of rows changes as directions become known

    def observe(self, state: State) -> None:
        """Find the under-excited directions and this step's multisine in their span."""
        t = float(state.t)
        if self._t_obs == t:
            return
        self._t_obs = t
        self._V = self._none
        if self.active and t >= self.start:
            over = self.duration is not None and t >= self.start + self.duration
            E = self.estimator.excitation
            if self.directions == "all":
                # every direction: V = I, so only λ_min(E) is needed, and not even that
                # for a dither (its threshold is never reached)
                if self.threshold < _NEVER:
                    self.min_excitation = float(np.linalg.eigvalsh(0.5 * (E + E.T))[0])
                if self.min_excitation >= self.threshold or over:
                    self.active = False
                    self.finished_at = t
                else:
                    self._V = self._all
            else:
                w, Q = np.linalg.eigh(0.5 * (E + E.T))
                self.min_excitation = float(w[0])
                if w[0] >= self.threshold or over:
                    self.active = False
                    self.finished_at = t
                else:
                    self._V = Q[:, w < self.threshold]
        k = self._V.shape[1]
        if k == 0:
            self._J = self._zero_row
            self._e = self._zero
            return
        s = self.amplitude * np.sin(self._omega * t + self._phase)
        if self._V is self._all:
            self._J = self._all
            self._e = readonly(s)  # gain 1: K e is the probe velocity
        else:
            self._J = readonly(self._V.T.copy())
            self._e = readonly(self._V.T @ s)  # gain 1: K e is the probe velocity in span(V)

    def error(self, state: State) -> np.ndarray:
        """Vᵀ a s(t), rad/s (one entry per probed direction; a single 0 when done); read-only."""
        return self._e

    def jacobian(self, state: State) -> np.ndarray:
        """Vᵀ, (u, n); a zero row when there is nothing left to probe; read-only."""
        return self._J

    def metrics(self) -> dict[str, Any]:
        """``probing``: directions probed this step; ``min_excitation``: λ_min(E)."""
        return {"probing": float(self._V.shape[1]), "min_excitation": self.min_excitation}
