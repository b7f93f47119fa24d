"""The adaptive Jacobian estimator of Hosoda & Asada, eq. (4), with redundancy detection.

Each accepted step (Δθ, Δx) does::

    K = P Δθ / (ρ + Δθᵀ P Δθ)         covariance form (covariance.py), eq. (5)
    e = Δx − Ĵ Δθ                     the innovation
    Ĵ ← Ĵ + e Kᵀ                      eq. (4)

The parts, each in its own module and testable alone:

- :class:`~sparedof.estimation.steps.StepFilter`: the dead zone (|Δθ| ≤
  ``dead_zone`` is no update: a robot at rest neither forgets nor learns noise) and,
  under a known sensor noise, the summing of small steps;
- a covariance form (:mod:`~sparedof.estimation.covariance`): UD (default), plain
  (the symmetric reference) or literal (eq. 5 as printed). Its pivots are clamped
  to ``d_max`` and, under sensor noise, to ``noise_slope``² / (2σ̂²), so P stays
  bounded however long the excitation stays in a subspace;
- :class:`~sparedof.estimation.noise.NoiseEstimate`: σ̂ of x, given or online;
- with a detector: :class:`~sparedof.estimation.error_covariance.ErrorCovariance`
  C (the noise-induced error of Ĵ), :class:`~sparedof.estimation.excitation.ExcitationMeter`
  E, and the detector, which sees an
  :class:`~sparedof.estimation.snapshot.EstimateSnapshot` every ``refresh`` updates.

With a detector, :attr:`J` is the estimate truncated to the latched rank,
Ĵ (I − N Nᵀ), and :attr:`redundant_directions` is N: what a task spares to the tasks
below it. Directions never excited are :attr:`unknown_directions`, neither spared
nor used. Why each part is there, and measurements: docs/notes/estimation.md.

Bad input (wrong shape, NaN or inf, values whose squares overflow) raises a
:class:`~sparedof.errors.SparedofError` before anything is modified.
"""

from __future__ import annotations

import copy
import math
from typing import Any

import numpy as np

from sparedof.checks import as_array, as_vector, non_negative, readonly
from sparedof.errors import ConfigurationError, NonFiniteError, ShapeError
from sparedof.estimation.covariance import PYTHON_MAX_N, CovarianceKind, make_covariance
from sparedof.estimation.detectors import DetectionEvent, Detector, DetectorName, make_detector
from sparedof.estimation.error_covariance import ErrorCovariance
from sparedof.estimation.excitation import ExcitationMeter
from sparedof.estimation.noise import NoiseEstimate
from sparedof.estimation.row_groups import RowGroups
from sparedof.estimation.snapshot import EstimateSnapshot
from sparedof.estimation.steps import StepFilter

__all__ = ["ACCUMULATE_SLOPE", "ESTIMATED_NOISE_D_FLOOR", "NOISE_SLOPE", "JacobianEstimator"]

_FLOAT = np.dtype(np.float64)
#: Default ``noise_slope`` with a detector, px/rad.
NOISE_SLOPE = 10.0
#: With an estimated (not given) noise, the noise clamp of the pivots stays above this, rad⁻².
ESTIMATED_NOISE_D_FLOOR = 1e5
#: Default ``accumulate_slope`` with a detector, px/rad.
ACCUMULATE_SLOPE = 50.0


def _pivot_clamp(d_max: Any, P0: np.ndarray) -> float:
    """``d_max`` in rad⁻²: None gives 1e10 · max diag P0; inf is allowed (no clamp)."""
    if d_max is None:
        return 1e10 * float(np.max(np.diag(P0)))
    if isinstance(d_max, bool) or not (
        isinstance(d_max, (int, float, np.integer, np.floating)) and d_max > 0.0
    ):
        raise ConfigurationError(f"d_max must be > 0 rad⁻², got {d_max!r}")
    return float(d_max)


def _slope(name: str, value: Any, default: float) -> float:
    """A slope option, px/rad: None gives ``default``; inf is allowed (disabled)."""
    if value is None:
        return default
    if isinstance(value, bool) or not (
        isinstance(value, (int, float, np.integer, np.floating)) and value > 0.0
    ):
        raise ConfigurationError(f"{name} must be > 0 px/rad or None, got {value!r}")
    return float(value)


class JacobianEstimator:
    """Recursive least-squares estimate of a task Jacobian from (Δθ, Δx) pairs.

    Args:
        J0: (m, n) initial estimate, task units per rad (e.g. px/rad).
        rho: forgetting factor in (0, 1] (the paper: 0.8).
        P0: (n, n) initial covariance, symmetric positive definite, rad⁻²
            (default identity).
        covariance: ``"ud"`` (Bierman, default), ``"plain"`` (the symmetric
            reference, exact RLS) or ``"literal"`` (eq. 5 as printed, corrected;
            loses positiveness on long runs: shown, not used).
        detector: None (default): no detection, the bare estimate of eq. (4) (it
            spares nothing: :attr:`redundant_directions` stays empty; this is the
            control estimate :class:`~sparedof.estimation.CertifiedEstimator` wraps,
            the library's recommended detection and ``AdaptiveVisualServo``'s
            default); ``"gap"``, ``"pivot"`` or a
            :class:`~sparedof.estimation.detectors.Detector` object (copied: read
            the estimator's own through :attr:`detector`): detection on Ĵ itself.
        dead_zone: skip updates with |Δθ| ≤ dead_zone, rad (default 1e-6).
        d_max: clamp of each pivot (diagonal element for the matrix forms) after
            forgetting, rad⁻² (default 1e10 · max diag P0; ``inf`` disables it).
        python_max_n: largest n for the UD update on plain floats (default 10).
        noise_px: standard deviation of the sensor noise on x, px, if known (a
            quantised sensor: add step²/12 to its variance); None (default):
            estimated online from the innovations when there is a detector or a
            finite ``noise_slope`` (:attr:`noise`).
        noise_window: accepted updates in the median of the online noise
            estimate (default 32, ≥ 8).
        noise_floor_px: an online estimate below this is taken as no noise, px
            (default 0.05; 0 disables). A given ``noise_px`` is used as it is.
        noise_slope: under sensor noise, clamp the pivots to noise_slope² / (2σ̂²),
            px/rad (never below ESTIMATED_NOISE_D_FLOOR with the online σ̂): a
            direction that is not excited stops winding up once the noise slopes it
            would learn reach about noise_slope. None (default): NOISE_SLOPE with a
            detector, none without (the textbook RLS); ``inf`` disables it.
        accumulate_slope: with a given ``noise_px``, sum consecutive (Δθ, Δx) and
            update once |ΣΔθ| ≥ √2 σ / accumulate_slope, px/rad. None (default):
            ACCUMULATE_SLOPE with a detector, none without; ``inf`` disables it.
        accumulate_max: update after at most this many summed steps (default 10).
        **detector_options: passed to the detector named by ``detector``
            (e.g. ``gap=0.05``, ``refresh=5``, ``min_excitation=2.0``).

    Raises:
        ShapeError, NonFiniteError, ConfigurationError: on bad arguments.
    """

    def __init__(
        self,
        J0: Any,
        rho: float = 0.8,
        P0: Any = None,
        covariance: CovarianceKind = "ud",
        detector: DetectorName | Detector | None = None,
        *,
        dead_zone: float = 1e-6,
        d_max: float | None = None,
        python_max_n: int = PYTHON_MAX_N,
        noise_px: float | None = None,
        noise_window: int = 32,
        noise_floor_px: float = 0.05,
        noise_slope: float | None = None,
        accumulate_slope: float | None = None,
        accumulate_max: int = 10,
        **detector_options: Any,
    ) -> None:
        J = np.array(as_array("J0", J0, (None, None)), dtype=float)
        if J.shape[0] < 1 or J.shape[1] < 1:
            raise ShapeError("J0", "(m, n) with m, n >= 1", J.shape)
        m, n = J.shape
        if isinstance(rho, bool) or not (
            isinstance(rho, (int, float, np.floating)) and 0.0 < rho <= 1.0
        ):
            raise ConfigurationError(f"rho must be in (0, 1], got {rho!r}")
        P = np.eye(n) if P0 is None else as_array("P0", P0, (n, n))
        self._m, self._n, self._rho = m, n, float(rho)
        self._m_shape, self._n_shape = (m,), (n,)
        self._covariance = make_covariance(covariance, P, rho, python_max_n)
        self._d_max = _pivot_clamp(d_max, P)
        self._detector = self._make_detector(detector, detector_options, n)
        with_detector = self._detector is not None
        slope = _slope("noise_slope", noise_slope, NOISE_SLOPE if with_detector else math.inf)
        self._noise_slope2 = 0.0 if math.isinf(slope) else slope**2
        # the online σ̂ serves a detector and the noise clamp of the pivots
        online = with_detector or bool(self._noise_slope2)
        self._noise = self._make_noise(noise_px, noise_window, noise_floor_px, online)
        # with an estimated noise the clamp never goes below this, rad⁻²
        self._slope_floor = 0.0 if noise_px is not None else ESTIMATED_NOISE_D_FLOOR
        self._steps_in = self._make_step_filter(
            dead_zone, noise_px, accumulate_slope, accumulate_max, with_detector
        )
        # Ĵ and, with a detector, D (C stored unsymmetrised, error_covariance.py) stacked
        # as [Ĵ; D]: both take a rank-1 update with the gain as right factor, so one
        # product [Ĵ; D] Δθ and one rank-1 product do both
        self._stacked = np.zeros((m + (n if with_detector else 0), n))
        self._stacked[:m] = J
        # [Ĵ Δθ; D Δθ], then [e; g], in two rows used in turn: the last innovation stays
        # for the noise estimate, which reads both rows in place
        self._v_pair = np.zeros((2, m + (n if with_detector else 0)))
        self._row = 0
        self._dstacked = np.empty_like(self._stacked)
        self._excitation = ExcitationMeter(n) if with_detector else None
        self._motion = np.zeros(n)  # net Δθ since the last check while latched, rad | m
        self._error = ErrorCovariance(n, self._stacked[m:]) if with_detector else None
        self._groups = RowGroups(m, n)  # rows with a P of their own (none while all learn)
        self._no_rows = np.zeros(m, dtype=bool)
        # a subclass overriding observe is called at every update, the base every refresh
        det = self._detector
        self._observe_always = det is not None and type(det).observe is not Detector.observe
        self._N_none = readonly(np.zeros((n, 0)))
        self._identity = np.eye(n)
        self._N = self._N_none  # the latched N (a read-only copy), and its source
        self._N_source: np.ndarray | None = None
        self._projector: np.ndarray | None = None  # I − N Nᵀ while latched
        self._events: list[DetectionEvent] = []
        self._paused = False  # detection paused while a joint is held (pause_detection)
        self._count = 0
        self._J_read: np.ndarray | None = None  # J as read (truncated), None: stale
        self._sv_read: np.ndarray | None = None  # its singular values, None: stale
        self._link()

    @staticmethod
    def _make_detector(
        spec: str | Detector | None, options: dict[str, Any], n: int
    ) -> Detector | None:
        if spec is None:
            if options:
                raise ConfigurationError(
                    f"unknown options {sorted(options)} (detector options need a detector)"
                )
            return None
        det = make_detector(spec, **options)
        if det is spec:  # a caller's object: never share its state between estimators
            det = copy.deepcopy(det)
        det.bind(n)
        return det

    def _make_step_filter(
        self, dead_zone: Any, noise_px: Any, slope: Any, most: Any, with_detector: bool
    ) -> StepFilter:
        acc = _slope("accumulate_slope", slope, ACCUMULATE_SLOPE if with_detector else math.inf)
        if isinstance(most, bool) or not (isinstance(most, (int, np.integer)) and most >= 1):
            raise ConfigurationError(f"accumulate_max must be an integer >= 1 step, got {most!r}")
        given2 = 0.0 if noise_px is None else float(noise_px) ** 2
        # |ΣΔθ|² a summed update needs, rad² (0: no summing)
        need = 0.0 if math.isinf(acc) else 2.0 * given2 / acc**2
        return StepFilter(self._n, self._m, non_negative("dead_zone", dead_zone), need, int(most))

    def _make_noise(self, noise_px: Any, window: Any, floor_px: Any, online: bool) -> NoiseEstimate:
        if noise_px is not None:
            noise_px = non_negative("noise_px", noise_px)
        if isinstance(window, bool) or not (isinstance(window, (int, np.integer)) and window >= 8):
            raise ConfigurationError(
                f"noise_window must be an integer >= 8 updates, got {window!r}"
            )
        floor = non_negative("noise_floor_px", floor_px)
        # only a detector and the noise clamp read the online estimate (when not given)
        return NoiseEstimate(self._m, noise_px, online, int(window), floor)

    def _link(self) -> None:
        """Views into the buffers (rebuilt after a copy: deepcopy does not keep views)."""
        m = self._m
        self._J = self._stacked[:m]  # the untruncated RLS estimate Ĵ
        self._J_view = readonly(self._J.view())  # what a snapshot shows of it
        if self._error is not None:
            self._error.D = self._stacked[m:]
        rows = list(self._v_pair)
        self._v_rows = rows
        self._e_rows = [v[:m] for v in rows]
        self._g_rows = [v[m:] for v in rows]
        self._v_columns = [v.reshape(-1, 1) for v in rows]
        self._noise.share(self._v_pair[:, :m])
        self._K_row = self._covariance.gain.reshape(1, self._n)

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        for name in ("_J", "_J_view", "_v_rows", "_e_rows", "_g_rows", "_v_columns", "_K_row"):
            state.pop(name, None)
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._link()

    # ---------------------------------------------------------------- update
    def update(self, dtheta: Any, dx: Any, rows: Any = None, *, frames: int = 1) -> bool:
        """One step of eq. (4) and of the covariance update (and the detector).

        Args:
            dtheta: (n,) joint displacement over the step, rad | m.
            dx: (m,) sensor change over the step, task units (e.g. px).
            rows: None (every row has data), or (m,) bool: the rows of Δx with data
                at both ends (missing features, rejected outliers). The others may be
                NaN: they are no evidence either way. Each row is its own exact
                least-squares problem over the steps it had data at: a row without
                data keeps its row of Ĵ and only forgets (P ← P / ρ), and from then on
                has a covariance of its own until the forgetting has made it equal to
                the shared one (:mod:`~sparedof.estimation.row_groups`); it gives the
                noise estimate no sample (docs/notes/trackers.md). A step where no
                row has data is no update; its motion still ages a latch.
            frames: sensor periods the pair spans (> 1: a pair bridging frames the
                sensor could not give on every row). Such a pair, and the next one,
                give the online noise estimate no sample: it is a second difference
                of consecutive measurements (noise.py).

        Returns:
            True if the update was applied, False if skipped by the dead zone or
            held to be summed with the next steps (``accumulate_slope``).

        Raises:
            ShapeError: wrong shape. NonFiniteError: NaN/inf, or values whose
            squares overflow. The state is unchanged in every case.
        """
        mask = None
        if rows is not None:
            mask, dx = self._masked(rows, dx)
            if mask is not None and not mask.any():
                self._moved_blind(dtheta)
                return False
        # float vectors of the right shape pass as they are; anything else is converted
        # and checked by as_vector (finiteness through the squares below)
        h, y = dtheta, dx
        if type(h) is not np.ndarray or h.dtype is not _FLOAT or h.shape != self._n_shape:
            h = as_vector("dtheta", dtheta, self._n, finite=False)
        if type(y) is not np.ndarray or y.dtype is not _FLOAT or y.shape != self._m_shape:
            y = as_vector("dx", dx, self._m, finite=False)
        hh = float(h.dot(h))
        yy = float(y.dot(y))
        if not (math.isfinite(hh) and math.isfinite(yy)):
            self._refuse(h, y, hh, yy)
        steps_in = self._steps_in
        if hh <= steps_in.dead_zone2 or steps_in.sums:  # else the step is the update
            step = steps_in.accept(h, y, hh, mask)
            if step is None:
                return False
            h, y, hh = step
            mask = steps_in.rows

        d_max = self._d_max
        if self._noise_slope2:  # under sensor noise, no pivot whose noise slopes pass it
            var = self._noise.variance()
            if var > 0.0:
                d_max = min(d_max, max(self._noise_slope2 / (2.0 * var), self._slope_floor))
        # a pair over several frames gives the noise estimate no sample (rows: none)
        no_sample = None if frames == 1 else self._no_rows
        if mask is None and not self._groups.groups:
            self._update_all(h, y, d_max, no_sample)
        else:
            self._update_rows(h, y, mask, d_max, no_sample)
        self._count += 1
        self._J_read = self._sv_read = None

        det = self._detector
        if det is not None and self._excitation is not None:
            self._excitation.add(h, 1.0 / math.sqrt(hh))
            latched = self._N is not self._N_none
            if latched:  # the motion since the last check ages a latch (detectors.py)
                self._motion += h
            if not self._paused:
                due = self._observe_always or not self._count % det.refresh
                # rows that learnt from different steps are no evidence (notes/trackers.md)
                if due and not self._groups.groups:
                    self._check(det)
                elif latched and det.unrenewed:  # a latch no check could renew ages now
                    self._take(det, det.age(self._motion, self._count))
        return True

    def _moved_blind(self, dtheta: Any) -> None:
        """A step with no row of data is no update, but the plant moved: a latch ages
        by it as by any step (the motion a latched statement was not renewed over)."""
        h = as_vector("dtheta", dtheta, self._n)
        det = self._detector
        if det is None or self._N is self._N_none:
            return
        self._motion += h
        if not self._paused and det.unrenewed:
            self._take(det, det.age(self._motion, self._count))

    def _update_all(
        self, h: np.ndarray, y: np.ndarray, d_max: float, noise_rows: np.ndarray | None
    ) -> None:
        """Eq. (4)–(5) on every row, one shared P (the usual step); ``noise_rows``: the
        rows of the noise sample (None: all)."""
        K = self._covariance.gain  # K_{k−1} until the covariance form rewrites it
        noise = self._noise
        if noise.online:  # what K_{k−1} predicted of this step, for the noise sample
            c = 1.0 - float(K.dot(h))
        self._covariance.update(h, d_max)  # eq. (5): K = P Δθ / (ρ + Δθᵀ P Δθ), P ← P(k)
        row = self._row
        self._stacked.dot(h, out=self._v_rows[row])  # [Ĵ Δθ; D Δθ]
        e = self._e_rows[row]
        np.subtract(y, e, out=e)  # the innovation e = Δx − Ĵ Δθ
        if self._error is not None:
            self._error.left_factor(h, K, self._g_rows[row])  # D Δθ → g: D ← D + g Kᵀ
        # eq. (4), Ĵ ← Ĵ + e Kᵀ, and D ← D + g Kᵀ, as one (m+n, 1)·(1, n) product
        self._v_columns[row].dot(self._K_row, out=self._dstacked)
        np.add(self._stacked, self._dstacked, out=self._stacked)
        if noise.online:
            noise.record_shared(row, c, noise_rows)
            self._row = 1 - row

    def _update_rows(
        self,
        h: np.ndarray,
        y: np.ndarray,
        mask: np.ndarray | None,
        d_max: float,
        noise_rows: np.ndarray | None,
    ) -> None:
        """A step where some rows have no data, or some rows have their own P: each
        row group learns with its own P, or only forgets (row_groups.py)."""
        groups = self._groups
        data = np.ones(self._m, dtype=bool) if mask is None else mask
        groups.split(data, self._covariance, self._error)
        noise = self._noise
        main_K = self._covariance.gain
        c = groups.one_minus_gain(h, main_K) if noise.online else None
        row = self._row
        self._stacked.dot(h, out=self._v_rows[row])  # [Ĵ Δθ; D Δθ]
        e = self._e_rows[row]
        np.subtract(y, e, out=e)  # the innovation e = Δx − Ĵ Δθ
        e[~data] = 0.0  # no data: no evidence either way
        main = groups.main
        if data[main].any():  # after the split: data on all of main's rows
            K = self._covariance.update(h, d_max)
            others = ~main
            theirs = e[others]  # the other groups learn with their own gains
            e[others] = 0.0
            if self._error is not None:
                self._error.left_factor(h, K, self._g_rows[row])
            self._v_columns[row].dot(self._K_row, out=self._dstacked)
            np.add(self._stacked, self._dstacked, out=self._stacked)
            e[others] = theirs
        else:
            self._covariance.forget(d_max)
        groups.learn(h, e, data, d_max, self._J)
        if c is not None:
            noise.record_shared(row, c, mask if noise_rows is None else noise_rows)
            self._row = 1 - row
        groups.merge(self._covariance)

    def _masked(self, rows: Any, dx: Any) -> tuple[np.ndarray | None, Any]:
        """(the row mask as (m,) bool, or None when every row is there; Δx with 0 on the
        rows without data)."""
        mask = np.asarray(rows, dtype=bool)
        if mask.shape != (self._m,):
            raise ShapeError("rows", f"({self._m},) bool", mask.shape)
        if mask.all():
            return None, dx
        return mask, np.where(mask, np.asarray(dx, dtype=float), 0.0)

    def _refuse(self, h: np.ndarray, y: np.ndarray, hh: float, yy: float) -> None:
        """Raise the error for a step with NaN, inf or squares that overflow."""
        as_vector("dtheta", h, self._n)
        as_vector("dx", y, self._m)
        raise NonFiniteError(f"dtheta or dx too large (|dtheta|² = {hh}, |dx|² = {yy} overflow)")

    def _check(self, det: Detector) -> None:
        """Show the detector a snapshot; take its latched directions and event (the
        motion since the check starts again from zero)."""
        event = det.observe(self.snapshot())
        self._motion[:] = 0.0
        self._take(det, event)

    def _take(self, det: Detector, event: DetectionEvent | None) -> None:
        """The detector's latched directions and its event, if any."""
        if det.directions is not self._N_source:
            self._set_N(det.directions)
        if event is not None:
            self._events.append(event)

    def snapshot(self) -> EstimateSnapshot:
        """The read-only view of the estimator a detector sees (see its fields); its
        arrays show the state at this call until the next update (copy to keep)."""
        return EstimateSnapshot(  # fields in order: step, J, noise_variance, readers
            self._count,
            self._J_view,
            self._noise.variance(),
            self._covariance.factor,
            self._excitation_matrix,
            self._error_matrix,
            readonly(self._motion.view()),
        )

    def _excitation_matrix(self) -> np.ndarray:
        if self._excitation is None:
            return np.zeros((self._n, self._n))
        return self._excitation.matrix

    def _error_matrix(self) -> np.ndarray:
        if self._error is not None:
            C = self._error.matrix
            return self._groups.mean_error(C) if self._groups else C
        P = self._covariance.P
        return P if self._covariance.kind == "ud" else 0.5 * (P + P.T)

    def _set_N(self, N: np.ndarray | None) -> None:
        """Take the detector's latched N (a read-only copy, and its projector)."""
        self._N_source = N
        if N is None or N.shape[1] == 0:
            self._N = self._N_none
            self._projector = None
        else:
            self._N = readonly(np.array(N, dtype=float))
            NNt = self._N.dot(self._N.T)
            self._projector = np.subtract(self._identity, NNt, out=NNt)
        self._J_read = self._sv_read = None

    def release(self) -> None:
        """Drop the latched redundancy (e.g. after a joint fault); records a release event."""
        if self._detector is None:
            return
        event = self._detector.release(self._count)
        if event is not None:
            self._events.append(event)
        self._set_N(self._detector.directions)

    def pause_detection(self, paused: bool) -> None:
        """Pause (True) or resume (False) the detector; Ĵ goes on learning.

        While a joint is held (``sparedof.tasks.JointGuard``) the motion lacks its
        direction and the detector would judge a changed arm on a column it can no
        longer learn: the latched directions N stay as they were (the stack keeps
        of them only what lies in the joints left), and :attr:`J` is the untruncated
        estimate, since a direction near N may now be needed by the task and is
        learnt from the motion only there (docs/notes/joint-faults.md)."""
        self._paused = bool(paused)
        self._J_read = self._sv_read = None

    @property
    def detection_paused(self) -> bool:
        """True while :meth:`pause_detection` holds the detector."""
        return self._paused

    def copy(self) -> JacobianEstimator:
        """An independent deep copy (state, detector and history)."""
        return copy.deepcopy(self)

    # ---------------------------------------------------------------- state
    @property
    def J(self) -> np.ndarray:
        """(m, n) current estimate, read-only, task units per rad; truncated to the
        latched rank: Ĵ (I − N Nᵀ) (not while detection is paused). A new array after
        each change (an earlier read stays as it was)."""
        c = self._J_read
        if c is None:
            proj = self._projector
            c = self._J.copy() if proj is None or self._paused else self._J.dot(proj)
            c = self._J_read = readonly(c)
        return c

    @property
    def estimate(self) -> np.ndarray:
        """(m, n) the untruncated RLS estimate Ĵ, task units per rad (a read-only copy)."""
        return readonly(self._J.copy())

    @property
    def P(self) -> np.ndarray:
        """(n, n) covariance, rad⁻² (composed from U, d for "ud"; a read-only copy): the
        shared one, of the rows that have had data at every step (or got back to it;
        :meth:`row_covariance` for one row)."""
        return readonly(self._covariance.P)

    def row_covariance(self, row: int) -> np.ndarray:
        """(n, n) the covariance P of Ĵ's row ``row``, rad⁻² (read-only copy): the shared
        :attr:`P`, or the row's own after it missed data (see :meth:`update`).

        Raises:
            ConfigurationError: ``row`` is not an integer in [0, m).
        """
        if (
            isinstance(row, bool)
            or not isinstance(row, (int, np.integer))
            or not (0 <= row < self._m)
        ):
            raise ConfigurationError(f"row must be an integer in [0, {self._m}), got {row!r}")
        return readonly(self._groups.covariance_of(int(row), self._covariance).P)

    @property
    def covariance_groups(self) -> int:
        """How many covariances the rows use now (1: all share P)."""
        return 1 + len(self._groups.groups)

    @property
    def U(self) -> np.ndarray:
        """(n, n) unit upper-triangular factor of P ("ud" only)."""
        self._need_ud("U")
        return readonly(self._covariance.U)  # type: ignore[union-attr]

    @property
    def d(self) -> np.ndarray:
        """(n,) pivots of P = U diag(d) Uᵀ, rad⁻² ("ud" only)."""
        self._need_ud("d")
        return readonly(self._covariance.d)  # type: ignore[union-attr]

    @property
    def gain(self) -> np.ndarray:
        """(n,) gain K of the last accepted update, rad⁻¹ (zeros before the first)."""
        return readonly(self._covariance.gain.copy())

    @property
    def information_pivots(self) -> np.ndarray:
        """(n,) 1/d, rad²: the LDLᵀ pivots of the information matrix P⁻¹ ("ud" only)."""
        self._need_ud("information_pivots")
        return readonly(1.0 / self._covariance.d)  # type: ignore[union-attr]

    @property
    def singular_values(self) -> np.ndarray:
        """Singular values of :attr:`J`, descending, task units per rad (cached)."""
        c = self._sv_read
        if c is None:
            c = self._sv_read = readonly(np.linalg.svd(self.J, compute_uv=False))
        return c

    @property
    def noise(self) -> float:
        """Standard deviation of the sensor noise on x, px: ``noise_px`` if given, else
        the online estimate (kept with a detector or a finite ``noise_slope``; 0 below
        ``noise_floor_px``, before 8 updates, and without either)."""
        return math.sqrt(self._noise.variance())

    @property
    def error_covariance(self) -> np.ndarray:
        """(n, n) C, the noise-induced error covariance of a row of Ĵ per unit noise
        variance of Δx, rad⁻² (kept with a detector; else P, its bound at steady
        excitation). Read-only copy."""
        return readonly(self._error_matrix())

    def uncertainty(self, T: Any) -> float:
        """About how far ‖Ĵ T‖₂ may be from ‖J T‖₂ by sensor noise alone, px/rad.

        σ̂ (2 m λ_max(Tᵀ C T))^½ for an (n, k) orthonormal T (unit joint
        directions; a vector is one column), C as :attr:`error_covariance`. Zero
        when the noise is zero (or not yet estimated).

        Raises:
            ShapeError: T is not (n, k).
        """
        T = np.asarray(T, dtype=float)
        if T.ndim == 1:
            T = T[:, None]
        if T.ndim != 2 or T.shape[0] != self._n:
            raise ShapeError("T", f"({self._n}, k)", T.shape)
        return self.snapshot().uncertainty(T)

    @property
    def redundant_directions(self) -> np.ndarray:
        """(n, k) orthonormal joint-space basis of the latched redundancy, k >= 0
        (read-only; a new array whenever it changes)."""
        return self._N

    @property
    def unknown_directions(self) -> np.ndarray:
        """(n, u) directions a detector found never excited (unknown, not spared)."""
        if self._detector is None:
            return readonly(np.zeros((self._n, 0)))
        return readonly(np.array(self._detector.unknown_directions))

    @property
    def rank(self) -> int:
        """n − k: the joint directions the task keeps."""
        return self._n - self._N.shape[1]

    @property
    def detections(self) -> list[DetectionEvent]:
        """Detection and release events, in order (a copy of the list)."""
        return list(self._events)

    @property
    def steps(self) -> int:
        """Accepted updates so far."""
        return self._count

    @property
    def detector(self) -> Detector | None:
        """The detector object, or None."""
        return self._detector

    @property
    def excitation(self) -> np.ndarray:
        """(n, n) Σ Δθ Δθᵀ / |Δθ|² over accepted updates (kept with a detector only)."""
        return readonly(self._excitation_matrix())

    @property
    def d_max(self) -> float:
        """The clamp of the pivots after forgetting, rad⁻² (inf: none)."""
        return self._d_max

    @property
    def rho(self) -> float:
        """Forgetting factor."""
        return self._rho

    @property
    def covariance(self) -> str:
        """``"ud"``, ``"plain"`` or ``"literal"``."""
        return self._covariance.kind

    @property
    def shape(self) -> tuple[int, int]:
        """(m, n)."""
        return self._m, self._n

    def _need_ud(self, name: str) -> None:
        if self._covariance.kind != "ud":
            raise ConfigurationError(
                f"{name} exists only for covariance='ud' (this estimator is "
                f"{self._covariance.kind!r})"
            )

    def __repr__(self) -> str:
        det = self._detector.name if self._detector else None
        return (
            f"JacobianEstimator(m={self._m}, n={self._n}, rho={self._rho}, "
            f"covariance={self.covariance!r}, detector={det!r}, steps={self._count}, "
            f"rank={self.rank})"
        )
