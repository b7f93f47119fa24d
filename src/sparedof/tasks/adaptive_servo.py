"""AdaptiveVisualServo: feature tracking with a Jacobian estimated online.

The task never reads a robot model. It sees a measurement function
``sensor(state) -> x`` (the simulator's projects Pinocchio points through
cameras, a real robot's reads a tracker) and the joint encoders; it feeds the
estimator with (Δθ, Δx) only. The estimator's detected redundant directions are
the task's null space: the joint directions it spares to the tasks below.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from sparedof.errors import ConfigurationError, ShapeError
from sparedof.log import Detection
from sparedof.tasks.base import State, Task, as_vector
from sparedof.tasks.excitation import Excitation

Sensor = Callable[[State], Any]
Target = Callable[[float], Any]


class AdaptiveVisualServo(Task):
    """Image-feature servo, e = x_d(t) − x, with the Jacobian estimated from (Δθ, Δx).

    Args:
        sensor: ``sensor(state) -> x`` (m,), px: any measurement function.
        target: ``target(t) -> x_d`` (m,), px; or a constant (m,) vector.
        estimator: a ``JacobianEstimator`` (or anything with its interface:
            ``update(dtheta, dx)``, ``J``, ``redundant_directions``, ``rank``,
            ``detections``). If None, one is built from ``J0``, ``rho``, ``detector``.
        gain: K, 1/s.
        damping: λ of the damped least squares, px/rad. About 20 px/rad keeps a
            small singular value of a not-yet-truncated estimate from becoming a
            huge command (see ERRATA, "Damping").
        J0: (m, n) initial estimate, px/rad (when ``estimator`` is None), e.g. the
            paper's deliberately wrong 100·[I; I]. With neither ``estimator`` nor
            ``J0`` (the default), the task builds a ``CertifiedEstimator`` from a
            zero prior at its first measurement (m from the sensor, n from the
            encoders): it identifies its Jacobian by small exploratory motions first,
            then certifies its redundancy (docs/notes/discovery.md).
        rho: forgetting factor in (0, 1] (when ``estimator`` is None; None: the
            estimator's default).
        detector: with ``J0``: the estimator's redundancy detector; ``"certified"``
            (the default) builds a ``CertifiedEstimator``, ``"gap"``/``"pivot"``/None
            a ``JacobianEstimator`` with that detector.
        excite: add the estimator's designed excitation (``excitation_request``, if
            it has one) to the task's command: extra rows along the candidate
            directions (``sparedof.tasks.excitation``). Default True.
        seed: seed of the excitation's random signs.
        weight: weight inside a level.
        name: task name.

    Attributes:
        detections: the detection events seen so far, with their control time.
    """

    def __init__(
        self,
        sensor: Sensor,
        target: Target | np.ndarray | Any,
        estimator: Any = None,
        *,
        gain: float = 1.0,
        damping: float = 20.0,
        J0: Any = None,
        rho: float | None = None,
        detector: Any = "certified",
        excite: bool = True,
        seed: int = 0,
        weight: float = 1.0,
        name: str = "servo",
    ) -> None:
        super().__init__(name, gain, weight, damping)
        if not callable(sensor):
            raise ConfigurationError(f"{name}: sensor must be callable state -> x, got {sensor!r}")
        if estimator is not None and J0 is not None:
            raise ConfigurationError(f"{name}: give an estimator or J0, not both")
        self._rho, self._detector_spec = rho, detector
        if estimator is None and J0 is not None:
            estimator = _make_estimator(np.asarray(J0, dtype=float), rho, detector)
        self.estimator = estimator
        self.m, self.n = (0, 0) if estimator is None else (int(s) for s in np.shape(estimator.J))
        self.excite = bool(excite)
        self._seed = int(seed)
        self._excitation: Excitation | None = None
        if callable(target):
            self._target: Target = target
        else:
            x_d = np.asarray(target, dtype=float)
            if estimator is not None:
                x_d = as_vector(f"{name}: target", target, self.m)
            self._target = lambda t: x_d
        self._sensor = sensor
        # public, so the simulator finds the features and world target (playback, truth)
        self.sensor = sensor
        self.target = target
        self.detections: list[Detection] = []
        self.step = 0
        self._q_prev: np.ndarray | None = None
        self._x_prev: np.ndarray | None = None
        self._t_obs: float | None = None
        self._x = np.zeros(self.m)
        self._x_d = np.zeros(self.m)
        self._e = np.zeros(self.m)
        self._n_events = 0 if estimator is None else len(estimator.detections)
        self.accepted = False
        self._dt: float | None = None

    def _build_estimator(self, state: State, x: np.ndarray) -> None:
        """The default estimator, sized by the first measurement (no prior: identify)."""
        self.m, self.n = int(x.shape[0]), int(state.q.shape[0])
        self.estimator = _make_estimator(np.zeros((self.m, self.n)), self._rho, self._detector_spec)
        self._x = np.zeros(self.m)
        self._x_d = np.zeros(self.m)
        self._e = np.zeros(self.m)

    @property
    def size(self) -> int:
        return self.m

    def _measure(self, state: State) -> tuple[np.ndarray, np.ndarray]:
        x = self._sensor(state)
        if type(x) is not np.ndarray or x.dtype != np.float64:  # no numpy call when it is
            x = np.asarray(x, dtype=float)
        if x.shape != (self.m,):
            raise ShapeError(f"{self.name}: sensor(state)", f"({self.m},)", x.shape)
        x_d = self._target(state.t)
        if type(x_d) is not np.ndarray or x_d.dtype != np.float64:
            x_d = np.asarray(x_d, dtype=float)
        if x_d.shape != (self.m,):
            raise ShapeError(f"{self.name}: target(t)", f"({self.m},)", x_d.shape)
        return x, x_d

    def observe(self, state: State) -> None:
        """Measure x, feed the estimator with (Δθ, Δx), store e = x_d(t) − x.

        A second call at the same time stamp does not update the estimator again.
        """
        q = state.q
        if self.estimator is None:
            x0 = np.asarray(self._sensor(state), dtype=float)
            if x0.ndim != 1 or x0.size == 0:
                raise ShapeError(f"{self.name}: sensor(state)", "(m,) with m >= 1", x0.shape)
            self._build_estimator(state, x0)
        if q.shape != (self.n,):
            raise ShapeError(f"{self.name}: state.q", f"({self.n},)", q.shape)
        if self._t_obs is not None and state.t == self._t_obs:
            return
        x, x_d = self._measure(state)
        if self._q_prev is not None and self._x_prev is not None:
            est = self.estimator
            self.accepted = bool(est.update(q - self._q_prev, x - self._x_prev))
            events = est.detections
            # a new event is rare: no slice (a new list) on the steps without one
            for ev in events[self._n_events :] if len(events) != self._n_events else ():
                self.detections.append(
                    Detection(
                        task=self.name,
                        step=self.step,
                        t=float(state.t),
                        kind=str(getattr(ev, "kind", "detect")),
                        directions=np.array(ev.directions, dtype=float),
                    )
                )
            self._n_events = len(events)
        self._q_prev = q.copy()  # the caller may reuse its q buffer
        self._x_prev = x
        if self._t_obs is not None:
            self._dt = float(state.t) - self._t_obs
        self._t_obs = float(state.t)
        if self.excite:
            if self._excitation is None:
                self._excitation = Excitation(self.n, self._seed)
            self._excitation.plan(self.estimator, self.estimator.J, self.gain, self._dt)
        # x and x_d are kept by reference, as x_prev already is (the sensor's and the
        # target's arrays are theirs to hand out, not to rewrite); metrics() copies them
        self._x = x
        self._x_d = x_d
        self._e = x_d - x
        self.step += 1

    def error(self, state: State) -> np.ndarray:
        """x_d(t) − x, px (measured at ``observe``; measured afresh at another time)."""
        if self._t_obs is not None and state.t == self._t_obs:
            if self._excitation is not None:
                return self._excitation.stack(self.estimator.J, self._e)[1]
            return self._e
        x, x_d = self._measure(state)
        return x_d - x

    def jacobian(self, state: State) -> np.ndarray:
        """The estimate Ĵ (truncated to its latched rank after a detection), px/rad."""
        J = np.asarray(self.estimator.J)
        if self._excitation is not None and self._t_obs is not None and state.t == self._t_obs:
            return self._excitation.stack(J, self._e)[0]
        return J

    def null_space(self, state: State) -> np.ndarray:
        """The detected redundant directions (n, k); n×0 before any detection."""
        N = np.asarray(self.estimator.redundant_directions)
        if N.ndim != 2:  # an estimator that reports nothing spares nothing
            return np.zeros((self.n, 0))
        return N

    def metrics(self) -> dict[str, Any]:
        """x, x_d, error (px), sigma (singular values of Ĵ), d (UD pivots), rank."""
        est = self.estimator
        sigma = getattr(est, "singular_values", None)
        if sigma is None:
            sigma = np.linalg.svd(np.asarray(est.J), compute_uv=False)
        out: dict[str, Any] = {
            "x": self._x.copy(),
            "x_d": self._x_d.copy(),
            "error": self._e.copy(),
            "sigma": np.array(sigma, dtype=float),
            "rank": int(est.rank),
        }
        # a "plain" estimator has no UD pivots (its .d raises rather than being None)
        d = getattr(est, "d", None) if getattr(est, "covariance", "ud") == "ud" else None
        if d is not None:
            out["d"] = np.array(d, dtype=float)
        return out


def _make_estimator(J0: np.ndarray, rho: float | None, detector: Any) -> Any:
    """The estimator the servo builds: certified detection by default."""
    from sparedof.estimation import CertifiedEstimator, JacobianEstimator

    if detector == "certified":
        return CertifiedEstimator(J0) if rho is None else CertifiedEstimator(J0, rho=rho)
    return JacobianEstimator(J0, rho=0.8 if rho is None else rho, detector=detector)
