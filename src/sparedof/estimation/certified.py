"""CertifiedEstimator: the control estimate of eq. (4) plus certified redundancy detection.

Composition (numpy only):

- the control estimate Ĵ is a :class:`~sparedof.estimation.JacobianEstimator`
  without a detector (its ρ, its prior), unchanged: it drives the task;
- the evidence is a window of the last ``window`` (Δθ, Δx) pairs with its own
  memory; at every ``refresh``-th pair it is fitted over nested recent lengths
  (``window``/16 … ``window``, at least 6 n + 8: the shorter follow a drifting plant,
  the longer hold more information) by
  :func:`~sparedof.estimation.evidence.fit_window`;
- a detection is the largest k whose k trailing directions two fits certify
  (:func:`~sparedof.estimation.evidence.certify`), ``confirm`` checks in a row.
  Once latched, N follows the freshest subspace two fits certify at the keep rule
  (closest basis to the latched one); it is released when the shortest constant fit
  and a drifting fit show ‖J N‖ above the keep threshold with confidence (the spared
  span moves the task), when a renewal failed and the plant has since moved half of
  ``stale``, or when it has moved ``stale`` rad (``stale_along`` along N) since the
  last renewal (then a check runs at once, whatever ``refresh``); a step without a
  complete pair counts its motion too. A span released for want of evidence (not
  shown to move the task) stays out of :attr:`J` until a fit shows it does;
- :attr:`spared_step` bounds how far the levels below may move along N per pair
  (the stack applies it: ``Task.spared_speed``, ``sparedof.resolve.spared_motion``);
- designed excitation: :meth:`excitation_request` names the not-yet-decided
  trailing directions and an amplitude for each, min(a_max, budget / one-σ upper
  bound of ‖J v‖) (at least a_max · ``min_fraction``; along a latched N no more than
  its renewal needs): motion along a truly redundant
  direction costs the task nothing, so its amplitude grows as the evidence says the
  candidate is right; a direction that moves the task is excited only at the image
  cost ``budget``. The adaptive servo adds it to its command
  (``sparedof.tasks.AdaptiveVisualServo``; along N after the whole stack).

What is spared is a certified statement (docs/notes/discovery.md): with
probability about 1 − e^{−z²/2} per check, each spared direction moves the task
by less than ``resolution`` · σ₁ and the spared span lies within asin(``tilt``) of
the true null space (towards the weakest kept direction), averaged over the fit's
window. :attr:`status` says why nothing (more) is spared.
"""

from __future__ import annotations

import copy
from typing import Any

import numpy as np

from sparedof.checks import positive
from sparedof.errors import ConfigurationError, ShapeError, check_finite
from sparedof.estimation.covariance import CovarianceKind
from sparedof.estimation.detectors import STALE_ALONG_RAD, STALE_RAD, DetectionEvent
from sparedof.estimation.estimator import NOISE_SLOPE, JacobianEstimator
from sparedof.estimation.evidence import (
    REASONS,
    Verdict,
    WindowFit,
    certify,
    fit_window,
    null_bound_constant,
)
from sparedof.estimation.noncentral import norm_upper_bound

#: Every value of ``CertifiedEstimator.status["reason"]``, in a fixed order (a run log
#: records the index: ``AdaptiveVisualServo.metrics()["detection_reason"]``):
#: "no evidence yet" (no fit so far), "latched" (every direction beyond the latched ones
#: is known to move the task), then the verdicts of evidence.REASONS.
STATUS_REASONS: tuple[str, ...] = ("no evidence yet", "latched", *REASONS)

#: Default resolution: a direction is spared only if it is shown to move the task by
#: less than this fraction of σ₁ (a real direction at 0.02 σ₁ or more is kept).
RESOLUTION = 0.02
#: Default tilt: the spared span within asin(0.07) ≈ 4° of the truth (towards σ_r).
TILT = 0.07
#: Default keep_tilt: a latched span must stay within asin(0.087) ≈ 5° (right is ≤ 5°).
KEEP_TILT = 0.087


def _closest(T: np.ndarray, N: np.ndarray) -> np.ndarray:
    """The dim-N subspace of span(T) closest to span(N), as an orthonormal basis."""
    if N.shape[1] == 0 or N.shape[1] > T.shape[1]:
        return T[:, : N.shape[1]]
    a, _, bt = np.linalg.svd(T.T @ N, full_matrices=False)
    return T @ (a @ bt)


class CertifiedEstimator:
    """A task Jacobian estimate that spares only certified redundant directions.

    Args:
        J0: (m, n) initial control estimate, px/rad (e.g. zeros: an identification
            phase of the servo fills it; or the paper's 100·[I; I]).
        rho: forgetting factor of the control estimate (default 0.95).
        P0: (n, n) initial covariance of the control estimate, rad⁻² (default 1e4·I).
        covariance: ``"ud"`` or ``"plain"`` (the control estimate's).
        window: pairs kept as evidence (default max(512, 16 n)).
        refresh: check every this many pairs (default 5).
        resolution: count resolution, fraction of σ₁ (default RESOLUTION).
        tilt: direction resolution, fraction of the weakest kept σ (default TILT).
        keep_tilt: the looser tilt a latched redundancy must keep certifying at every
            check (with 1.5 times the resolution), or it is released (hysteresis; default
            KEEP_TILT).
        confidence: z of every bound (default 3).
        confirm: consecutive certifying checks before a detection (default 2).
        grow_confirm: the same to add directions to a latched redundancy (default 4).
        stale, stale_along: net joint motion (‖ΣΔθ‖ since the last renewal, rad | m),
            and its part along the latched N, after which a latched statement must be
            renewed, else it is released (defaults 0.15 and 0.05): the null space of a
            nonlinear plant turns as it moves (fastest when a lower task moves along
            it), so a statement is only as good as the configuration it was made at.
        budget: image cost of the designed excitation per direction, task units
            (default 0.3 px).
        amplitude: a_max, largest excitation amplitude per direction, rad | m
            (default 0.03).
        min_fraction: smallest amplitude as a fraction of a_max (default 0.1).
        identify: excite every joint direction at a_max until the shortest
            evidence window is full (an identification phase, as uncalibrated visual
            servoing does); None (default): when J0 is all zeros.
        maintain: keep exciting the latched directions (at the same amplitude rule):
            a right direction costs nothing, and it keeps the evidence that lets N
            follow the plant and that would release it (default True).
        d_max, dead_zone, noise_px: passed to the control estimate.

    Raises:
        ShapeError, NonFiniteError, ConfigurationError: on bad arguments.
    """

    def __init__(
        self,
        J0: Any,
        rho: float = 0.95,
        P0: Any = None,
        covariance: CovarianceKind = "ud",
        *,
        window: int | None = None,
        refresh: int = 5,
        resolution: float = RESOLUTION,
        tilt: float = TILT,
        keep_tilt: float = KEEP_TILT,
        confidence: float = 3.0,
        confirm: int = 2,
        grow_confirm: int = 4,
        stale: float = STALE_RAD,
        stale_along: float = STALE_ALONG_RAD,
        budget: float = 0.3,
        amplitude: float = 0.03,
        min_fraction: float = 0.1,
        identify: bool | None = None,
        maintain: bool = True,
        d_max: float | None = None,
        dead_zone: float = 1e-6,
        noise_px: float | None = None,
    ) -> None:
        J = np.array(J0, dtype=float)
        if J.ndim != 2:
            raise ShapeError("J0", "(m, n)", J.shape)
        m, n = J.shape
        if P0 is None:
            P0 = 1e4 * np.eye(max(n, 1))
        self._control = JacobianEstimator(
            J,
            rho=rho,
            P0=P0,
            covariance=covariance,
            dead_zone=dead_zone,
            d_max=d_max,
            noise_px=noise_px,
            # under noise, the pivots stop winding up where a detector's would: without
            # it the textbook RLS let Ĵ reach σ₁ = 10⁴ px/rad against the truth's 2·10³
            # while the task still tracked (robots/zoo/longshort6 at 0.3 px), then diverge
            noise_slope=NOISE_SLOPE,
        )
        self._m, self._n = m, n
        width = max(512, 16 * n) if window is None else positive("window", window, integer=True)
        if width < 6 * n + 8:
            raise ConfigurationError(f"window must be >= 6 n + 8 = {6 * n + 8} pairs, got {width}")
        self.window = width
        self.refresh = positive("refresh", refresh, integer=True)
        self.resolution = positive("resolution", resolution)
        self.tilt = positive("tilt", tilt)
        self.keep_tilt = positive("keep_tilt", keep_tilt)
        if not (self.resolution < 1.0 and self.tilt < 1.0):
            raise ConfigurationError(f"resolution and tilt must be < 1, got {resolution}, {tilt}")
        self.confidence = positive("confidence", confidence)
        self.confirm = positive("confirm", confirm, integer=True)
        self.grow_confirm = positive("grow_confirm", grow_confirm, integer=True)
        self.stale = positive("stale", stale)
        self.stale_along = positive("stale_along", stale_along)
        self.budget = positive("budget", budget)
        self.amplitude = positive("amplitude", amplitude)
        self.min_fraction = positive("min_fraction", min_fraction)
        shortest = max(6 * n + 8, 32)
        self._lengths = sorted({max(shortest, width >> s) for s in range(5)})
        self._H = np.zeros((width, n))
        self._Y = np.zeros((width, m))
        self._filled = 0
        self._next = 0
        self._pairs = 0
        self._N = np.zeros((n, 0))
        self._N.flags.writeable = False
        self._frozen = self._N  # released for want of evidence: not inverted (J)
        self._events: list[DetectionEvent] = []
        self._pending_k = 0
        self._pending = 0
        self._moved = 0.0
        self._drift_q = np.zeros(self._n)
        self._fresh = True
        self._margin = 1.0
        self._excursion = 0.0
        self._told = False  # whether the last update said what the excitation moved
        self._Jc: np.ndarray | None = None
        self._svc: np.ndarray | None = None
        self.maintain = bool(maintain)
        self.identify = bool(not J.any()) if identify is None else bool(identify)
        if self.identify:
            self._request = (np.eye(n), np.full(n, self.amplitude))
        else:
            self._request = (np.zeros((n, 0)), np.zeros(0))
        self._status: dict[str, Any] = {"reason": "no evidence yet", "k": 0}
        self._E = np.zeros((n, n))
        self.min_excitation = 2.0

    @property
    def identifying(self) -> bool:
        """Whether the identification phase is on: no prior, and the shortest window
        not yet full of complete pairs."""
        return self.identify and self._filled < self._lengths[0]

    @property
    def identification_pairs(self) -> int:
        """Pairs of the identification phase (0 without one): the shortest window."""
        return self._lengths[0] if self.identify else 0

    # ------------------------------------------------------------------ update
    def update(
        self, dtheta: Any, dx: Any, rows: Any = None, *, frames: int = 1, designed: Any = None
    ) -> bool:
        """Feed one consecutive pair: the control estimate (eq. 4) and the evidence.

        Args:
            dtheta: (n,) joint displacement over the step, rad | m.
            dx: (m,) sensor change over the same step, task units (px).
            rows: None, or (m,) bool: the rows of Δx with data (as
                :meth:`JacobianEstimator.update`). A pair without data on every row
                updates the control estimate's rows that have it and is no evidence:
                the window keeps complete pairs only (docs/notes/trackers.md). Its
                motion still counts against a latched statement (no row: only that).
            frames: sensor periods the pair spans (passed to the control estimate).
            designed: None, or (n,) the part of ``dtheta`` the designed excitation
                commanded, rad | m (the adaptive servo passes it). A latched
                statement's budgets then count the other motion exactly; without it
                they allow for the excitation's largest excursion, 2‖a‖.

        Returns:
            Whether the control estimate applied the update (see JacobianEstimator).

        Raises:
            ShapeError, NonFiniteError: bad input (nothing is changed).
        """
        # validates before any change
        excited = self._designed(designed)
        accepted = self._control.update(dtheta, dx, rows=rows, frames=frames)
        self._told = excited is not None
        h = np.asarray(dtheta, dtype=float)
        if rows is not None and not np.all(rows):
            # not every row has data: nothing for the window, but the plant moved
            self._moved_blind(h, excited)
            return accepted
        i = self._next
        self._H[i] = h
        self._Y[i] = np.asarray(dx, dtype=float)
        self._next = (i + 1) % self.window
        self._filled = min(self._filled + 1, self.window)
        self._pairs += 1
        s = float(h.dot(h))
        if s > 0.0:
            self._E += np.outer(h, h) / s
        if accepted:
            self._Jc = self._svc = None
        latched = self._N.shape[1] > 0
        if latched:
            self._add_motion(h, excited)
        # latched, a check as soon as the plant has moved ``stale`` rad since the
        # statement was last renewed (it is about the configuration it was made at)
        if not self._pairs % self.refresh or (latched and self._is_stale()):
            self._check()
        return accepted

    def _designed(self, designed: Any) -> np.ndarray | None:
        """The validated ``designed`` argument of :meth:`update` (None: not told)."""
        if designed is None:
            return None
        e = np.asarray(designed, dtype=float)
        if e.shape != (self._n,):
            raise ShapeError("designed", f"({self._n},)", e.shape)
        check_finite("designed", e)
        return e

    def _moved_blind(self, h: np.ndarray, excited: np.ndarray | None) -> None:
        """A step with no complete pair: the latched statement cannot be renewed from it,
        but the plant moved away from where the statement was made. It is no longer
        fresh (the levels below get only what is left of its budget, ``spared_step``),
        and it is released where a failed renewal would be (measured: ur3 at 0.3 px,
        its gate rejecting for 1.3 s while the posture moved the arm 0.11 rad along a
        span that had turned 87° off)."""
        if not self._N.shape[1]:
            return
        self._fresh = False
        self._add_motion(h, excited)
        if self._has_left() or self._is_stale():
            self._release(freeze=True)

    def _add_motion(self, h: np.ndarray, excited: np.ndarray | None) -> None:
        """Latched: the net joint motion since the last renewal grows by h, less the
        designed excitation's part when the caller says what it was (its ±a offsets
        are about the configuration the statement was made at, not away from it)."""
        self._drift_q += h if excited is None else h - excited
        self._moved = float(np.linalg.norm(self._drift_q))

    def _allowance(self) -> float:
        """What the budgets allow for the excitation, rad | m: nothing when the motion
        is counted without it (``designed`` given), else its largest excursion 2‖a‖
        (measured on robots/zoo/chain14: the whole 0.061 rad excursion let the net
        motion along N reach 0.065 rad against ``stale_along`` = 0.05, 10° off)."""
        return 0.0 if self._told else self._excursion

    def _has_left(self) -> bool:
        """Whether the plant has moved half the ``stale`` budget (beyond the excitation's
        excursion) since the last renewal: as far as a statement that could not be
        renewed holds (measured on robots/zoo/narrow7: 0.24 rad of servo motion after
        a failed renewal turned the null space by 11°)."""
        return self._moved - self._allowance() >= 0.5 * self.stale

    def _recent(self, L: int) -> tuple[np.ndarray, np.ndarray]:
        """The last L pairs, oldest first."""
        idx = (self._next - L + np.arange(L)) % self.window
        return self._H[idx], self._Y[idx]

    def fits(self) -> list[WindowFit]:
        """The fits of the nested recent windows that are full, shortest first: for
        each length, J drifting linearly along it (its J is the plant at the newest
        pair), then constant J."""
        out = []
        for length in self._lengths:
            if length <= self._filled:
                H, Y = self._recent(length)
                out.append(fit_window(H, Y, drift=True))
                out.append(fit_window(H, Y))
        return out

    # ------------------------------------------------------------------ the check
    def _check(self) -> None:
        if self._paused:  # pause_detection: no statement while a joint is held
            return
        fits = self.fits()
        if not fits:
            return
        n = self._n
        kw = {"resolution": self.resolution, "tilt": self.tilt, "confidence": self.confidence}
        k = self._N.shape[1]
        best: tuple[int, np.ndarray | None] = (0, None)
        for j in range(n - 1, 0, -1):  # most directions first
            N = self._certified(fits, j, kw)
            if N is not None:
                best = (j, N)
                break
        if k == 0:
            self._thaw(fits, kw)
            self._detect(*best)
        else:
            self._latched(best[0], best[1], fits, kw)
        self._plan(fits, kw)

    def _certified(
        self, fits: list[WindowFit], j: int, kw: dict[str, float], near: np.ndarray | None = None
    ) -> np.ndarray | None:
        """The freshest j-dim subspace two fits agree is redundant, or None.

        A fit proposes its j trailing directions (with ``near``: the extrapolated
        ones of a drifting fit, closest to ``near``) and certifies them; a second fit
        with a different bias must certify the same directions, to detect and to
        renew alike (for a drifting fit the next longer drifting one, or for the
        longest the constant fit of its window; for a constant fit the constant fit
        of the next length, or the previous one for the longest): a plant that
        changes faster than the windows follow fools one model, not two (a single
        renewing fit let the paper arm's spared span drift 5–9° off). The constant
        fit proposes only when its drifting twin saw no significant change. Sets
        ``_margin``, 1 − upper / threshold of the weaker of the two.
        """
        n = self._n
        drift = fits[0::2]
        const = fits[1::2]
        for i, (fd, fc) in enumerate(zip(drift, const, strict=True)):
            longer = drift[i + 1] if i + 1 < len(drift) else fc
            # a constant fit's partner: another length (its drifting twin saw no change)
            partner = const[i + 1] if i + 1 < len(const) else const[max(i - 1, 0)]
            for f, other in ((fd, longer), (fc, partner if partner is not fc else fd)):
                if f is fc and fd.moved(fc.V[:, n - j :], self.confidence) > 0.0:
                    continue
                T = f.V[:, n - j :] if near is None or f is fc else _ahead(f, self.refresh, j)
                if near is not None:
                    T = _closest(T, near)
                first = _verdict(f, j, directions=T, rule=kw)
                if not first.certified:
                    continue
                second = _verdict(other, j, directions=T, rule=kw)
                if second.certified and not _fresher_disagrees(fits, f, other, T, kw):
                    upper = max(first.upper, second.upper)
                    self._margin = 1.0 - upper / first.threshold
                    return T
        return None

    def _detect(self, kb: int, N: np.ndarray | None) -> None:
        if kb == 0 or N is None:
            self._pending = 0
            return
        self._pending = self._pending + 1 if kb == self._pending_k else 1
        self._pending_k = kb
        if self._pending >= self.confirm:
            self._renewed()
            self._set_N(N, "detect")
            self._pending = 0

    def _latched(
        self, kb: int, N: np.ndarray | None, fits: list[WindowFit], kw: dict[str, float]
    ) -> None:
        k = self._N.shape[1]
        if kb > k and N is not None:
            self._pending = self._pending + 1 if kb == self._pending_k else 1
            self._pending_k = kb
            if self._pending >= self.grow_confirm:
                self._renewed()
                self._set_N(N, "detect")
                self._pending = 0
                return
        else:
            self._pending = 0
        # follow the configuration: the freshest subspace two fits keep certifying (at
        # the looser keep_tilt and 1.5 times the resolution), closest to the latched one
        keep = dict(
            kw,
            tilt=self.keep_tilt,
            resolution=1.5 * self.resolution,
            guard_weak=0.0,  # the weak-direction guard is the detection's
        )
        T = self._certified(fits, k, keep, near=self._N)
        if T is not None:
            self._renewed()
            self._set_N(T, None)
            return
        self._fresh = False  # the spared span is held still until it is renewed

        # no pair of fits renews the statement: release on evidence that the spared
        # span moves the task (a drifting fit's lower bound of ‖J N‖ above the
        # threshold), or once the plant has moved ``stale`` rad since the last renewal
        # (two models must show it, as two must agree to detect: the freshest constant
        # fit, least biased by a plant that changes along the window, and a drifting one;
        # a drifting fit's end point alone was seen 20 px/rad off on the paper's arm)
        N = self._N
        against = _moves(fits[1], N, keep) and any(_moves(f, N, keep) for f in fits[0::2])
        # a statement that could not be renewed holds only near where it was made
        if against or self._has_left() or self._is_stale():
            self._release(freeze=not against)

    def _thaw(self, fits: list[WindowFit], kw: dict[str, float]) -> None:
        """A frozen span (released for want of evidence: stale, or moved unseen) rejoins
        the control estimate once a fit shows it moves the task by more than the
        threshold. Until then the servo does not invert it: just after a release its
        directions are what Ĵ knows least, and a damped inverse turned them into
        3-5 rad/s on the xarm7 noise-free (docs/notes/discovery.md)."""
        F = self._frozen
        if not F.shape[1]:
            return
        if any(_moves(f, F, kw) for f in fits):
            self._frozen = np.zeros((self._n, 0))
            self._Jc = self._svc = None

    def _is_stale(self) -> bool:
        """Whether the plant moved ``stale`` rad, or ``stale_along`` rad along the latched
        N (the motion that turns a null space fastest), since the last renewal, beyond
        the excursion of the designed excitation (its ±a offsets are about the
        configuration, not away from it)."""
        allowance = self._allowance()
        along = float(np.linalg.norm(self._N.T @ self._drift_q)) - allowance
        return self._moved - allowance >= self.stale or along >= self.stale_along

    def _renewed(self) -> None:
        """The statement was made (again) at this configuration."""
        self._fresh = True
        self._moved = 0.0
        self._excursion = 2.0 * float(np.linalg.norm(self._request[1]))
        self._drift_q = np.zeros(self._n)

    def _set_N(self, N: np.ndarray, kind: str | None) -> None:
        Q, _ = np.linalg.qr(N)
        Q = np.ascontiguousarray(Q)
        Q.flags.writeable = False
        self._N = Q
        self._Jc = self._svc = None
        if kind is not None:
            self._events.append(DetectionEvent(self._pairs, kind, Q, "certified"))
        self._frozen = np.zeros((self._n, 0))

    def release(self) -> None:
        """Drop the latched redundancy (records a release event)."""
        self._release(freeze=False)

    def _release(self, freeze: bool) -> None:
        """Drop the latched N; with ``freeze``, :attr:`J` keeps it truncated until the
        evidence shows it moves the task (:meth:`_thaw`) or a detection replaces it."""
        if self._N.shape[1] == 0:
            return
        N = np.zeros((self._n, 0))
        N.flags.writeable = False
        self._frozen = self._N if freeze else N
        self._N = N
        self._moved = 0.0
        self._drift_q = np.zeros(self._n)
        self._Jc = self._svc = None
        self._events.append(DetectionEvent(self._pairs, "release", N, "certified"))

    # ------------------------------------------------------------ designed excitation
    def _plan(self, fits: list[WindowFit], kw: dict[str, float]) -> None:
        """Which trailing directions to excite next, and how much (see the module doc)."""
        fit = fits[-1]
        n = self._n
        k = self._N.shape[1]
        top: Verdict | None = None
        for j in range(n - 1, k, -1):
            v = _verdict(fit, j, rule=kw)
            if v.reason != "candidate moves the task":
                top = v
                break
        # the status: the largest candidate not known to move the task
        first = top if top is not None else (_verdict(fit, k + 1, rule=kw) if k + 1 < n else None)
        self._status = {
            "reason": "latched" if first is None else first.reason,
            "k": k,
            "upper": None if first is None else first.upper,
            "threshold": None if first is None else first.threshold,
            "noise": fit.noise,
            "window": fit.samples,
        }
        D = np.zeros((n, 0))
        if top is not None:
            D = top.directions[:, : top.k - k]  # the undecided ones, beyond the latched
        # kept directions the window has not resolved (the weakest kept σ must be
        # known to be large): excited too, at the image cost ``budget``
        c = fit.margin(1, self.confidence)
        r = n - (top.k if top is not None else k)
        weak = [
            j
            for j in range(min(r, n))
            if c * fit.standard_error(fit.V[:, j : j + 1]) > 0.1 * fit.singular_values[j]
        ]
        if weak:
            D = np.hstack([fit.V[:, weak], D])
        if k:
            D = _drop(D, self._N)
        amps = self._amplitudes(fits, D)
        if k and self.maintain:  # keep the certificate fresh along what is spared
            D = np.hstack([D, self._N])
            amps = np.concatenate([amps, self._maintained(fits, kw)])
        # latched, the excitation's whole excursion 2‖a‖ spends at most half the stale
        # budget: a statement holds near where it was made, and the ±a offsets move the
        # plant around it (robots/zoo/narrow7: 4 latched directions at 0.03 rad each,
        # an excursion of 0.12 rad, turned its true null space 10° about the statement)
        total = float(np.linalg.norm(amps))
        if k and total > 0.25 * self.stale:
            amps = amps * (0.25 * self.stale / total)
        self._request = (D, amps)
        # the largest net excursion the excitation can add since the last renewal
        self._excursion = max(self._excursion, 2.0 * float(np.linalg.norm(amps)))

    def _amplitudes(self, fits: list[WindowFit], D: np.ndarray) -> np.ndarray:
        """The cost rule for each column d of D: min(a_max, budget / the expected image
        cost per rad of moving along d, the one-σ upper bound of ‖J d‖ from the fit
        that knows it best), at least a_max · min_fraction. A one-σ bound because this
        is a cost, not a statement: it lets the amplitude grow as soon as the data
        say d is cheap, and the excitation it buys is what a statement needs."""
        amps = np.empty(D.shape[1])
        m = self._m
        for i in range(D.shape[1]):
            d = D[:, i : i + 1]
            ub = min(
                norm_upper_bound(float(np.linalg.norm(f.J @ d)), f.standard_error(d), m, 1.0)
                for f in fits
            )
            a = self.budget / ub if ub > 0.0 else self.amplitude
            amps[i] = min(self.amplitude, max(self.min_fraction * self.amplitude, a))
        return amps

    def _maintained(self, fits: list[WindowFit], kw: dict[str, float]) -> np.ndarray:
        """Amplitudes along the latched N: the cost rule, and no more than the renewal
        needs, a with c₀ σ̂ / (a √W) = half the keep threshold on the longest fit (a ±a
        signal gives an increment variance 2a², the noise 2σ̂²), at least a_max ·
        min_fraction."""
        fit = fits[-1]
        k = self._N.shape[1]
        amps = self._amplitudes(fits, self._N)
        keep = dict(kw, tilt=self.keep_tilt, resolution=1.5 * self.resolution)
        thr = _verdict(fit, k, directions=self._N, rule=keep).threshold
        if thr <= 0.0:
            return amps
        c0 = null_bound_constant(self._m, k, self.confidence)
        need = 2.0 * c0 * fit.noise / (thr * np.sqrt(fit.samples))
        return np.minimum(amps, max(need, self.min_fraction * self.amplitude))

    def excitation_request(self) -> tuple[np.ndarray, np.ndarray]:
        """(D (n, j) orthonormal directions, (j,) amplitudes, rad | m) to excite now."""
        return self._request

    # ------------------------------------------------------------------ state
    @property
    def J(self) -> np.ndarray:
        """(m, n) control estimate truncated to the latched rank, Ĵ (I − N Nᵀ), read-only;
        after a release for want of evidence (stale, or moved unseen), truncated to the
        released span instead until a fit shows it moves the task: a direction is
        inverted by the servo only when the evidence says it matters."""
        c = self._Jc
        if c is None:
            Jr = self._control.J
            N = self._N
            if not N.shape[1]:
                N = self._frozen  # released for want of evidence: still not inverted
            c = Jr - (Jr @ N) @ N.T if N.shape[1] and not self._paused else np.array(Jr)
            c.flags.writeable = False
            self._Jc = c
        return c

    @property
    def singular_values(self) -> np.ndarray:
        """Singular values of :attr:`J`, descending."""
        if self._svc is None:
            s = np.linalg.svd(self.J, compute_uv=False)
            s.flags.writeable = False
            self._svc = s
        return self._svc

    @property
    def spared_step(self) -> float:
        """How far the levels below may move along the latched N per pair, rad | m
        (‖Nᵀ Δθ‖): half of ``stale_along`` per check interval while the statement is
        renewed at every check; from a check that could not renew it, only what is left
        of half of ``stale_along`` (beyond the excitation's excursion) until one does.
        The stack scales what the levels below command to this (``Task.spared_speed``),
        so the plant never leaves the configuration a statement was made at faster
        than the evidence follows."""
        # at full rate while the statement holds with half its threshold to spare, slower
        # as the margin of the last renewal shrinks (the plant then stays where the
        # evidence is, which lets the next renewal gather it)
        rate = 0.5 * self.stale_along / self.refresh * min(1.0, 2.0 * max(self._margin, 0.0))
        if self._fresh or not self._N.shape[1]:
            return rate
        along = float(np.linalg.norm(self._N.T @ self._drift_q)) - self._allowance()
        return min(rate, max(0.5 * self.stale_along - along, 0.0))

    @property
    def redundant_directions(self) -> np.ndarray:
        """(n, k) orthonormal basis of the certified, latched redundancy."""
        return self._N

    @property
    def unknown_directions(self) -> np.ndarray:
        """(n, j) directions still being excited (not yet decided)."""
        return self._request[0]

    @property
    def rank(self) -> int:
        """n − k."""
        return self._n - self._N.shape[1]

    @property
    def detections(self) -> list[DetectionEvent]:
        """Detection and release events, in order (a copy)."""
        return list(self._events)

    @property
    def status(self) -> dict[str, Any]:
        """Why nothing (more) is spared: ``reason`` (evidence.REASONS, or "latched",
        "no evidence yet"), ``k`` latched, ``upper`` and ``threshold`` of the next
        candidate (px/rad), ``noise`` σ̂ (px), ``window`` (pairs of the longest fit)."""
        return dict(self._status)

    @property
    def steps(self) -> int:
        """Pairs fed so far."""
        return self._pairs

    @property
    def noise(self) -> float:
        """σ̂ of the longest fit at the last check, px (0 before)."""
        return float(self._status.get("noise") or 0.0)

    @property
    def excitation(self) -> np.ndarray:
        """(n, n) Σ Δθ Δθᵀ / |Δθ|² over all pairs (step-equivalents)."""
        return np.array(self._E)

    @property
    def detector(self) -> CertifiedEstimator:
        """Itself: the detection is part of this estimator (``min_excitation`` for Probe)."""
        return self

    @property
    def control(self) -> JacobianEstimator:
        """The control estimate (read it, do not feed it)."""
        return self._control

    @property
    def d(self) -> np.ndarray:
        """The control estimate's UD pivots, rad⁻²."""
        return self._control.d

    @property
    def covariance(self) -> str:
        """The control estimate's covariance form."""
        return self._control.covariance

    @property
    def shape(self) -> tuple[int, int]:
        """(m, n)."""
        return self._m, self._n

    # ------------------------------------------------------------ joint faults
    _paused = False  # pause_detection's state (class defaults: never paused)
    _held_request: tuple[np.ndarray, np.ndarray] | None = None

    def pause_detection(self, paused: bool) -> None:
        """Pause (True) or resume (False) the detection; Ĵ and the evidence go on learning.

        The contract of :meth:`JacobianEstimator.pause_detection
        <sparedof.estimation.JacobianEstimator.pause_detection>`, for
        ``sparedof.tasks.JointGuard``: while a joint is held the motion lacks its
        direction, so no statement is made about the changed arm. Paused: no check
        runs (nothing is detected, renewed or released: the latched N stays, the
        stack keeps of it only what lies in the joints left), :attr:`J` is the
        untruncated control estimate (a direction near N may now be needed by the
        task), and no excitation is requested (it would ask for motion along the
        held joint). The pairs still enter the window. Resumed: the request made
        before the pause is restored, and the next check judges the latch as usual
        (at once if the plant moved ``stale`` rad meanwhile). docs/notes/joint-faults.md.
        """
        paused = bool(paused)
        if paused == self._paused:
            return
        self._paused = paused
        if paused:
            self._held_request = self._request
            self._request = (np.zeros((self._n, 0)), np.zeros(0))
        elif self._held_request is not None:
            self._request, self._held_request = self._held_request, None
        self._Jc = self._svc = None

    @property
    def detection_paused(self) -> bool:
        """True while :meth:`pause_detection` holds the detection."""
        return self._paused

    def copy(self) -> CertifiedEstimator:
        """An independent deep copy."""
        return copy.deepcopy(self)

    def restore(self, saved: CertifiedEstimator) -> None:
        """Take the whole state of ``saved`` (a :meth:`copy` of this estimator made
        earlier), in place: whoever holds this object sees the restored estimator.
        ``saved`` is not changed; a detection pause now in force stays in force.

        Raises:
            ConfigurationError: ``saved`` is not a CertifiedEstimator of this shape.
        """
        shape = (saved._m, saved._n) if isinstance(saved, CertifiedEstimator) else None
        if shape != (self._m, self._n):
            raise ConfigurationError(
                f"restore: needs a CertifiedEstimator of m={self._m}, n={self._n}, got {saved!r}"
            )
        paused = self._paused
        self.__dict__.update(copy.deepcopy(saved.__dict__))
        if self._paused != paused:
            self.pause_detection(paused)

    def __repr__(self) -> str:
        return (
            f"CertifiedEstimator(m={self._m}, n={self._n}, window={self.window}, "
            f"rank={self.rank}, status={self._status.get('reason')!r})"
        )


def _verdict(
    fit: WindowFit, k: int, directions: np.ndarray | None = None, *, rule: dict[str, float]
) -> Verdict:
    """certify() with a rule {resolution, tilt, confidence}."""
    return certify(
        fit,
        k,
        resolution=rule["resolution"],
        tilt=rule["tilt"],
        confidence=rule["confidence"],
        directions=directions,
        guard_weak=bool(rule.get("guard_weak", 1.0)),
    )


def _fresher_disagrees(
    fits: list[WindowFit], f: WindowFit, other: WindowFit, T: np.ndarray, rule: dict[str, float]
) -> bool:
    """Whether a constant fit of a shorter (fresher) window than both f and other shows
    that T moves the task: long windows remember a configuration the plant has left,
    and their agreement is no statement about now (paper arm at 0.1 px, seed 9: the
    512-pair fits renewed a span at ‖Ĵ T‖ ≈ 0.5 ± 1 px/rad while the 32–128-pair fits,
    and the truth, had 45 px/rad: 10° off). Constant fits only: a drifting fit's
    extrapolated end point is 4 times as noisy, and asking it too made the Panda at
    0.3 px fail renewals it should pass (12 detect/release events in 30 s)."""
    shortest = min(f.samples, other.samples)
    return any(_moves(g, T, rule) for g in fits if g.samples < shortest and not g.drift)


def _moves(fit: WindowFit, directions: np.ndarray, rule: dict[str, float]) -> bool:
    """Whether ``fit`` shows, with confidence, that ``directions`` move the task by more
    than the rule's threshold."""
    verdict = _verdict(fit, directions.shape[1], directions=directions, rule=rule)
    return verdict.reason == "candidate moves the task"


def _drop(D: np.ndarray, N: np.ndarray) -> np.ndarray:
    """D with span(N) projected out, re-orthonormalised (empty if nothing is left)."""
    R = D - N @ (N.T @ D)
    U, s, _ = np.linalg.svd(R, full_matrices=False)
    return U[:, s > 1e-6]


def _ahead(fit: WindowFit, pairs: int, k: int) -> np.ndarray:
    """The k trailing right singular vectors of the drifting fit's J extrapolated
    ``pairs`` past its newest pair (half way to the next check's), J_end + J′ h / W."""
    if fit.change is None:
        return fit.V[:, fit.shape[1] - k :]
    J = fit.J + fit.change * (0.5 * pairs / fit.samples)
    _, _, Vt = np.linalg.svd(J, full_matrices=True)
    return Vt[Vt.shape[0] - k :].T
