"""The adaptive Jacobian estimator of Hosoda & Asada, eq. (4), with redundancy detection.

Ĵ ← Ĵ + (Δx − Ĵ Δθ) Kᵀ,  K = P Δθ / (ρ + Δθᵀ P Δθ), with P kept as U diag(d) Uᵀ
(Bierman) or plainly (eq. 5, the reference). See :mod:`sparedof.estimation.ud`.

No wind-up, by two documented mechanisms:

- dead zone: an update with |Δθ| ≤ ``dead_zone`` (rad) is skipped and leaves the
  state untouched (``update`` returns False). A robot at rest (Δθ = 0 or encoder
  noise below the dead zone) then neither forgets nor learns noise slopes. Set it a
  few times above the encoder noise;
- pivot clamp: each pivot d_j is clamped to ``d_max`` (rad⁻²) after forgetting, so a
  direction that is not excited stops forgetting once saturated. P stays bounded
  and positive definite however long the excitation stays in a subspace.

Bad input (wrong shape, NaN or inf, values so large that their squares overflow)
raises a :class:`~sparedof.errors.SparedofError` before anything is modified.

With a detector (:mod:`sparedof.estimation.detectors`), :attr:`J` is the estimate
truncated to the latched rank, Ĵ (I − N Nᵀ), and :attr:`redundant_directions` is N:
what a task spares to the tasks below it. Directions never excited are reported as
:attr:`unknown_directions` and are neither spared nor used (the estimate there is
still the prior). Noise-free, the gap detector finds the one direction of the
paper's plant within 0.5°.

Sensor noise (benchmarks/RESULTS.md, "estimator under noise"). Why the detectors
failed: at ρ = 0.8 the estimator remembers ~5 samples, and a direction not excited
in them winds up (d → ρ⁻ᵏ, to d_max = 10¹⁰); a step with a small component along
it then gets a gain that turns the innovation's noise into slopes of about
σ (2d)^½ px/rad, so σ₁ of Ĵ spiked to 10⁴–10⁵ px/rad (true 1.4·10³) and singular-
value ratios of such an estimate (σ₂/σ₁ < 0.02: "three redundant directions")
meant nothing. Noise-free the same wind-up is harmless, and is what lets the
paper's estimator learn weak directions from 10⁻⁵ rad of motion. What is done:

1. a noise estimate σ̂ of x (px, :attr:`noise`), or the caller's ``noise_px``. It
   is what does not repeat from one step to the next: with e_k = Δx_k − Ĵ_{k−1} Δθ_k
   the innovation and c = K_{k−1}ᵀ Δθ_k, d_k = e_{k−1} (1 − c) − e_k is the second
   difference of the measurements minus one estimate's prediction, whose noise is
   2 n_{k−1} − n_{k−2} − n_k (variance 6 σ²), while a model error that persists
   over two steps (the estimate still wrong, the plant's J turning) cancels.
   σ̂² is the median of |d_k|² / (6 m) over the last ``noise_window`` updates,
   corrected for the median of a χ²_m; below ``noise_floor_px`` it is taken as 0
   (noise-free: ~10⁻³ px on the paper's arm once converged, ≤ 0.04 px at the
   paper's detection time; during the first ~2 s of a wrong prior it reads
   5–16 px, so nothing that feeds back into the update may use it unbounded);
2. a confidence for Ĵ. With a detector the estimator keeps C, the covariance of
   the noise-induced error of a row of Ĵ per unit noise variance of Δx: the error
   E = Ĵ − J obeys E ← E (I − Δθ Kᵀ) + ν Kᵀ, so C ← (I − K Δθᵀ) C (I − Δθ Kᵀ) + K Kᵀ
   (C(0) = 0: the prior's error is a bias, which the singular values show). P is
   no measure of it: a wound-up direction has a huge P but an error that has not
   grown since it was last excited. ‖(Ĵ − J) T‖ for an (n, k) orthonormal T is then
   about σ̂ (2 m λ_max(Tᵀ C T))^½ (:meth:`uncertainty`; with P for C without a
   detector). The gap detector calls, tracks and releases a gap only when it is
   significant against that (:mod:`sparedof.estimation.detectors`). This is what
   removes the false detections;
3. a noise clamp of the pivots, d ≤ ``noise_slope``² / (2σ²): a direction stops
   winding up once the noise slopes it could learn reach ``noise_slope``. With a
   given ``noise_px``; with the online σ̂ it never goes below
   ESTIMATED_NOISE_D_FLOOR (the transient above would otherwise stall the
   learning, which keeps σ̂ high: measured, detection moved from 2.7 to 5.8 s);
4. with a given ``noise_px``, summing small steps (``accumulate_slope``): the
   noise of ΣΔx stays that of two measurements while ΣΔθ grows.

Noise-free (σ̂ below the floor, or ``noise_px=0``) the update and the detector are
the paper's, unchanged. Under noise, detection needs motion along the null
direction: ~5·10⁻³ rad² within the estimator's memory on the arm at 0.1 px, where
the closed loop gives a median of 4·10⁻⁴ before anything is spared; the detector
then detects nothing rather than something false. With a slow joint excitation it
finds the paper plant's null direction within 3° at 0.1 and 0.5 px and on a 1 px grid.

Per-step cost (benchmarks/RESULTS.md, estimator section). Up to ``python_max_n``
(10) joints the UD update is the kernel :func:`~sparedof.estimation.ud.unrolled_bierman`
generates for n, on plain floats; beyond, the loop-free numpy form. Ĵ and the
stored C share one array W = [Ĵ; Cᵀ], so one product W Δθ gives Ĵ Δθ and C Δθ and
one rank-1 product updates both. The gain, the two innovations, C's work vector and
the excitation's rows live in preallocated buffers (no array is allocated per step,
but the J snapshot a reader asks for); the excitation is summed when read. The
detector runs on its refresh steps only, with one SVD (without the vectors when it
does not need them). :attr:`J` (truncated through a projector cached with N) and
:attr:`singular_values` are built when read after a change.
"""

from __future__ import annotations

import copy
import math
from typing import Any

import numpy as np

from sparedof.errors import ConfigurationError, NonFiniteError, ShapeError, check_finite
from sparedof.estimation.detectors import DetectionEvent, Detector, make_detector
from sparedof.estimation.ud import (
    UNROLL_MAX_N,
    BiermanWork,
    PlainWork,
    bierman_update_array,
    bierman_update_lists,
    cols_from_flat,
    flat_from_cols,
    plain_update,
    ud_compose,
    ud_factor,
    unrolled_bierman,
)

COVARIANCES = ("ud", "plain")
#: Up to this many joints, the UD update runs as a plain-Python loop (faster there).
PYTHON_MAX_N = 10
#: Default ``noise_slope`` with a detector, px/rad (see JacobianEstimator).
NOISE_SLOPE = 10.0
#: With an estimated (not given) noise, the noise clamp of the pivots stays above this, rad⁻².
ESTIMATED_NOISE_D_FLOOR = 1e5
#: Default ``accumulate_slope`` with a detector, px/rad.
ACCUMULATE_SLOPE = 50.0
#: Accepted updates whose Δθ/|Δθ| wait before they are added to the excitation E.
EXCITATION_BUFFER = 16


def _as_vector(name: str, value: Any, size: int) -> np.ndarray:
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ShapeError(
            name, f"({size},) floats", f"{type(value).__name__} {value!r:.60}"
        ) from None


def _ro(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False
    return a


class JacobianEstimator:
    """Recursive least-squares estimate of a task Jacobian from (Δθ, Δx) pairs.

    Args:
        J0: (m, n) initial estimate, task units per rad (e.g. px/rad).
        rho: forgetting factor in (0, 1] (the paper: 0.8).
        P0: (n, n) initial covariance, symmetric positive definite, rad⁻²
            (default identity).
        covariance: ``"ud"`` (Bierman, default) or ``"plain"`` (eq. 5 as printed,
            corrected; the reference).
        detector: None, ``"gap"``, ``"pivot"`` or a
            :class:`~sparedof.estimation.detectors.Detector` object (copied: read
            the estimator's own through :attr:`detector`).
        dead_zone: skip updates with |Δθ| ≤ dead_zone, rad (default 1e-6).
        d_max: clamp of each pivot (diagonal element for "plain") after
            forgetting, rad⁻² (default 1e10 · max diag P0; ``inf`` disables it).
        python_max_n: largest n for the pure-Python UD loop (default 10).
        noise_px: standard deviation of the sensor noise on x, px, if known (a
            quantised sensor: add step²/12 to its variance); None (default):
            estimated online from the innovations (:attr:`noise`).
        noise_window: accepted updates in the median of the online noise
            estimate (default 32).
        noise_floor_px: an online estimate below this is taken as no noise, px
            (default 0.05; 0 disables). Given ``noise_px`` is used as it is.
        noise_slope: under sensor noise, clamp the pivots to noise_slope² / (2σ̂²),
            px/rad: a direction that is not excited stops winding up once the
            noise slopes it would learn reach about noise_slope (a wound-up
            direction turns innovation noise into slopes of σ̂ (2d)^½, 10⁴ px/rad on
            the paper's arm at 0.1 px). Uses ``noise_px`` only (see below). None
            (default): NOISE_SLOPE with a detector, none without (the textbook
            RLS); ``inf`` disables it.
        accumulate_slope: under sensor noise, sum consecutive (Δθ, Δx) and update
            once |ΣΔθ| ≥ √2 σ / accumulate_slope, px/rad: the noise of ΣΔx stays
            that of two measurements while the motion grows, so each update's
            slope noise is at most about accumulate_slope. Uses ``noise_px`` only.
            None (default): ACCUMULATE_SLOPE with a detector, none without;
            ``inf`` disables it.
        accumulate_max: update after at most this many summed steps (default 10).

    The pivot clamp and the summing use the caller's ``noise_px``, never the online
    estimate: measured on the paper's arm noise-free, the transient of the wrong
    prior reads as 5–16 px of "noise" for ~2 s; clamping on it stalls the learning,
    which keeps the reading high. Noise-free (``noise_px`` None or 0) the update is
    the paper's, unchanged.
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
        covariance: str = "ud",
        detector: str | Detector | None = None,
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
        J = np.array(J0, dtype=float)
        if J.ndim != 2 or J.shape[0] < 1 or J.shape[1] < 1:
            raise ShapeError("J0", "(m, n) with m, n >= 1", J.shape)
        check_finite("J0", J)
        m, n = J.shape
        if not (isinstance(rho, (int, float, np.floating)) and 0.0 < rho <= 1.0):
            raise ConfigurationError(f"rho must be in (0, 1], got {rho!r}")
        if covariance not in COVARIANCES:
            raise ConfigurationError(f"unknown covariance {covariance!r}; valid: {COVARIANCES}")
        if P0 is None:
            P = np.eye(n)
        else:
            P = np.array(P0, dtype=float)
            if P.shape != (n, n):
                raise ShapeError("P0", f"({n}, {n})", P.shape)
            check_finite("P0", P)
        U, d = ud_factor(P)  # also validates symmetry and definiteness
        if not (dead_zone >= 0.0 and math.isfinite(dead_zone)):
            raise ConfigurationError(
                f"dead_zone must be a finite number >= 0 rad, got {dead_zone!r}"
            )
        if d_max is None:
            d_max = 1e10 * float(np.max(np.diag(P)))
        if not d_max > 0.0:
            raise ConfigurationError(f"d_max must be > 0 rad⁻², got {d_max!r}")
        if noise_px is not None and not (
            isinstance(noise_px, (int, float, np.floating))
            and math.isfinite(noise_px)
            and noise_px >= 0.0
        ):
            raise ConfigurationError(
                f"noise_px must be None or a finite number >= 0 px, got {noise_px!r}"
            )
        if not (isinstance(noise_window, (int, np.integer)) and noise_window >= 8):
            raise ConfigurationError(
                f"noise_window must be an integer >= 8 updates, got {noise_window!r}"
            )
        if not (
            isinstance(noise_floor_px, (int, float, np.floating))
            and math.isfinite(noise_floor_px)
            and noise_floor_px >= 0.0
        ):
            raise ConfigurationError(
                f"noise_floor_px must be a finite number >= 0 px, got {noise_floor_px!r}"
            )
        if detector is None:
            if detector_options:
                raise ConfigurationError(
                    f"unknown options {sorted(detector_options)} (detector options need a detector)"
                )
            det = None
        else:
            det = make_detector(detector, **detector_options)
            if det is detector:  # a caller's object: never share its state between estimators
                det = copy.deepcopy(det)
            det.bind(n)

        if noise_slope is None:
            noise_slope = NOISE_SLOPE if det is not None else math.inf
        if not (isinstance(noise_slope, (int, float, np.floating)) and noise_slope > 0.0):
            raise ConfigurationError(f"noise_slope must be > 0 px/rad or None, got {noise_slope!r}")
        if accumulate_slope is None:
            accumulate_slope = ACCUMULATE_SLOPE if det is not None else math.inf
        if not (isinstance(accumulate_slope, (int, float, np.floating)) and accumulate_slope > 0.0):
            raise ConfigurationError(
                f"accumulate_slope must be > 0 px/rad or None, got {accumulate_slope!r}"
            )
        if not (isinstance(accumulate_max, (int, np.integer)) and accumulate_max >= 1):
            raise ConfigurationError(
                f"accumulate_max must be an integer >= 1 step, got {accumulate_max!r}"
            )
        given = 0.0 if noise_px is None else float(noise_px) ** 2
        # |ΣΔθ|² needed before an update, rad² (0: update every step)
        self._acc_need = (
            0.0 if math.isinf(accumulate_slope) else 2.0 * given / float(accumulate_slope) ** 2
        )
        self._acc_max = int(accumulate_max)
        self._acc_h = np.zeros(n)
        self._acc_y = np.zeros(m)
        self._acc_k = 0
        self._noise_slope = None if math.isinf(noise_slope) else float(noise_slope)
        # with an estimated noise the clamp never goes below this, rad⁻² (see above)
        self._slope_floor = 0.0 if noise_px is not None else ESTIMATED_NOISE_D_FLOOR
        self._noise_slope2 = 0.0 if self._noise_slope is None else self._noise_slope**2
        self._m, self._n = m, n
        self._rho = float(rho)
        self._covariance = covariance
        self._dead2 = float(dead_zone) ** 2
        self._d_max = float(d_max)
        # the gain of the last accepted update: one buffer for all forms, written in
        # place by the covariance update (so K_{k-1} is read before it is overwritten)
        self._K = np.zeros(n)
        self._py = covariance == "ud" and n <= python_max_n
        self._unrolled = False
        if covariance == "plain":
            self._Pm = P
            self._pwork = PlainWork(n)
            self._pwork.K = self._K
        elif self._py:
            self._Ucols = [[float(U[i, j]) for i in range(j)] for j in range(n)]
            self._dl = [float(x) for x in d]
            # up to UNROLL_MAX_N joints, the kernel generated for n, on a flat U
            self._unrolled = n <= UNROLL_MAX_N
            if self._unrolled:
                self._Ul = flat_from_cols(self._Ucols)
                del self._Ucols
        else:
            self._Um, self._dm = U, d
            self._work = BiermanWork(n)
            self._work.K = self._K
        self._detector = det
        # every check of the base Detector runs only every ``refresh`` updates: the
        # estimator calls it then only (a subclass overriding observe is called always)
        self._observe_always = det is not None and type(det).observe is not Detector.observe
        # excitation E = Σ Δθ Δθᵀ / |Δθ|², accumulated lazily: the rows Δθ/|Δθ| wait in
        # a small buffer and are added as one product when E is read (or the buffer fills)
        self._E = np.zeros((n, n))
        self._Hbuf = np.empty((EXCITATION_BUFFER, n))
        self._Hk = 0
        self._N_none = _ro(np.zeros((n, 0)))
        self._I = np.eye(n)
        self._N = self._N_none  # the latched N (a read-only copy), and its source
        self._N_src: np.ndarray | None = None
        self._Pr: np.ndarray | None = None  # I − N Nᵀ while latched
        self._events: list[DetectionEvent] = []
        self._steps = 0
        self._Jc: np.ndarray | None = None  # J as read (truncated), None: stale
        self._svc: np.ndarray | None = None  # its singular values, None: stale
        # noise-induced error covariance C of a row of Ĵ, in units of the noise of Δx
        # (with a detector: its confidence gate reads it). Stored unsymmetrised and
        # transposed, D (only its symmetric part is C), below Ĵ in one array W = [Ĵ; D]:
        # both take a rank-1 update with the same right factor K, so one product does
        # both, and one product W Δθ gives both Ĵ Δθ and D Δθ.
        self._track_C = det is not None
        nc = n if self._track_C else 0
        self._W = np.zeros((m + nc, n))
        self._W[:m] = J
        self._dW = np.empty((m + nc, n))
        self._Ct = np.empty(n)  # Dᵀ Δθ, then a K
        # online noise estimate: a ring of |d_k|² / (6 m), px² (see the module doc)
        self._noise_given = None if noise_px is None else float(noise_px) ** 2
        self._noise_floor2 = float(noise_floor_px) ** 2
        # [e; g] of the rank-1 update of W (e = Δx − Ĵ Δθ the innovation, px;
        # g = a K − 2 C Δθ): two buffers swapped at each update, so e_{k-1} is kept
        self._vbuf = np.zeros((2, m + nc))
        self._ei = 0
        self._nt = np.empty(m)
        self._cv = (np.array([-1.0, 0.0]), np.array([0.0, -1.0]))  # by the row of e
        self._have_prev = False
        # only a detector reads the online estimate (and only when not given)
        self._est_noise = det is not None and noise_px is None
        self._nbuf = [0.0] * int(noise_window)
        self._nfill = 0
        self._nnext = 0
        self._nvar: float | None = None  # cached median, None: stale
        self._make_views()

    # views of the buffers above (rebuilt after a copy: deepcopy does not keep views)
    _VIEWS = ("_J", "_C", "_Krow", "_v", "_ve", "_vg", "_vcol", "_e2", "_Hrows", "_kernel")

    def _make_views(self) -> None:
        m = self._m
        self._J = self._W[:m]  # the untruncated RLS estimate Ĵ
        self._C = self._W[m:]  # D (see __init__)
        self._Krow = self._K.reshape(1, self._n)
        self._v = list(self._vbuf)
        self._ve = [v[:m] for v in self._v]
        self._vg = [v[m:] for v in self._v]
        self._vcol = [v.reshape(-1, 1) for v in self._v]
        self._e2 = self._vbuf[:, :m]  # (2, m): both innovations
        self._Hrows = list(self._Hbuf)
        # generated code does not pickle: looked up again (cached) after a copy
        self._kernel = unrolled_bierman(self._n) if self._py and self._unrolled else None

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        for name in self._VIEWS:
            state.pop(name, None)
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._make_views()

    # ---------------------------------------------------------------- update
    def update(self, dtheta: Any, dx: Any) -> bool:
        """One step of eq. (4) and of the covariance update (and the detector).

        Args:
            dtheta: (n,) joint displacement over the step, rad | m.
            dx: (m,) sensor change over the step, task units (e.g. px).

        Returns:
            True if the update was applied, False if skipped by the dead zone or
            held to be summed with the next steps (``accumulate_slope``).

        Raises:
            ShapeError: wrong shape. NonFiniteError: NaN/inf, or values whose
            squares overflow. The state is unchanged in every case.
        """
        h = dtheta if type(dtheta) is np.ndarray and dtheta.dtype == np.float64 else None
        if h is None:
            h = _as_vector("dtheta", dtheta, self._n)
        y = dx if type(dx) is np.ndarray and dx.dtype == np.float64 else None
        if y is None:
            y = _as_vector("dx", dx, self._m)
        if h.shape != (self._n,):
            raise ShapeError("dtheta", f"({self._n},)", h.shape)
        if y.shape != (self._m,):
            raise ShapeError("dx", f"({self._m},)", y.shape)
        s = float(h.dot(h))
        sy = float(y.dot(y))
        if not (math.isfinite(s) and math.isfinite(sy)):
            check_finite("dtheta", h)
            check_finite("dx", y)
            raise NonFiniteError(f"dtheta or dx too large (|dtheta|² = {s}, |dx|² = {sy} overflow)")
        if s <= self._dead2:
            if self._acc_k:  # keep ΣΔx the difference of two measurements
                self._acc_h += h
                self._acc_y += y
            return False

        if self._acc_need > 0.0:  # sum the steps until the motion is large against the noise
            self._acc_h += h
            self._acc_y += y
            self._acc_k += 1
            s = float(self._acc_h.dot(self._acc_h))
            if s < self._acc_need and self._acc_k < self._acc_max:
                return False
            h = self._acc_h.copy()
            y = self._acc_y.copy()
            self._acc_h[:] = 0.0
            self._acc_y[:] = 0.0
            self._acc_k = 0
        d_max = self._d_max
        if self._noise_slope is not None:
            var = self._noise_var()
            if var > 0.0:  # no pivot beyond the one whose noise slopes reach noise_slope
                d_max = min(d_max, max(self._noise_slope2 / (2.0 * var), self._slope_floor))
        sample = self._est_noise and self._have_prev
        K = self._K  # written in place by each form
        if sample:  # c = K_{k−1}ᵀ Δθ_k, read before the update overwrites K
            c1 = 1.0 - float(K.dot(h))
        if self._py:
            hl = h.tolist()
            if self._kernel is not None:
                K[:] = self._kernel(self._Ul, self._dl, hl, self._rho, d_max)
            else:
                K[:] = bierman_update_lists(self._Ucols, self._dl, hl, self._rho, d_max)
        else:
            if self._covariance == "plain":
                plain_update(self._Pm, h, self._rho, d_max, self._pwork)
            else:
                bierman_update_array(self._Um, self._dm, h, self._rho, d_max, self._work)
        # Ĵ ← Ĵ + e Kᵀ, e = Δx − Ĵ Δθ; with C: D ← D + g Kᵀ (see __init__). The outer
        # product as an (r,1)·(1,n) product: the same v_i K_j, without ufunc.outer overhead
        W = self._W
        ei = self._ei
        e = self._ve[ei]
        W.dot(h, out=self._v[ei])  # [Ĵ Δθ; D Δθ]
        np.subtract(y, e, out=e)
        if self._track_C:
            # E ← E (I − Δθ Kᵀ) + ν Kᵀ for the error E = Ĵ − J: per row,
            # C ← (I − K Δθᵀ) C (I − Δθ Kᵀ) + K Kᵀ, a rank-2 update; with only the
            # symmetric part of D meaning C, one rank-1 term g Kᵀ does it:
            # g = a K − 2 C Δθ, a = Δθᵀ C Δθ + 1
            g, t = self._vg[ei], self._Ct
            h.dot(self._C, out=t)
            np.add(g, t, out=g)  # 2 C Δθ = (D + Dᵀ) Δθ
            a = 0.5 * float(h.dot(g)) + 1.0
            np.multiply(K, a, out=t)
            np.subtract(t, g, out=g)
        self._vcol[ei].dot(self._Krow, out=self._dW)
        np.add(W, self._dW, out=W)
        if self._est_noise:
            if sample:
                # second difference against one estimate: d = e_prev (1 − c) − e, as
                # one product (−1, 1 − c)·[e; e_prev] of the two innovation buffers
                t, cv = self._nt, self._cv[ei]
                cv[1 - ei] = c1
                cv.dot(self._e2, out=t)
                buf = self._nbuf
                i = self._nnext
                buf[i] = float(t.dot(t)) / (6.0 * self._m)
                self._nnext = i + 1 if i + 1 < len(buf) else 0
                if self._nfill < len(buf):
                    self._nfill += 1
                if self._nfill < 16 or not i % 8:  # the median is refreshed every 8 updates
                    self._nvar = None
            self._ei = 1 - ei  # e becomes e_prev
            self._have_prev = True
        self._steps += 1
        self._Jc = self._svc = None

        det = self._detector
        if det is not None:
            k = self._Hk
            np.multiply(h, 1.0 / math.sqrt(s), out=self._Hrows[k])
            self._Hk = k + 1
            if k + 1 == EXCITATION_BUFFER:
                self._flush_excitation()
            if self._observe_always or not self._steps % det.refresh:
                event = det.observe(self)
                if det.directions is not self._N_src:
                    self._set_N(det.directions)
                if event is not None:
                    self._events.append(event)
        return True

    def _flush_excitation(self) -> None:
        """Add the buffered rows Δθ/|Δθ| to E (as Σ r rᵀ, one product)."""
        k = self._Hk
        if k:
            H = self._Hbuf[:k]
            self._E += H.T.dot(H)
            self._Hk = 0

    def _set_N(self, N: np.ndarray | None) -> None:
        """Take the detector's latched N (a read-only copy, and its projector)."""
        self._N_src = N
        if N is None or N.shape[1] == 0:
            self._N = self._N_none
            self._Pr = None
        else:
            self._N = _ro(np.array(N, dtype=float))
            Pr = self._N.dot(self._N.T)
            self._Pr = np.subtract(self._I, Pr, out=Pr)
        self._Jc = self._svc = None

    def release(self) -> None:
        """Drop the latched redundancy (e.g. after a joint fault); records a release event."""
        if self._detector is None:
            return
        event = self._detector.release(self._steps)
        if event is not None:
            self._events.append(event)
        self._set_N(self._detector.directions)

    def copy(self) -> JacobianEstimator:
        """An independent deep copy (state, detector and history)."""
        return copy.deepcopy(self)

    # ---------------------------------------------------------------- state
    @property
    def J(self) -> np.ndarray:
        """(m, n) current estimate, read-only; truncated to the latched rank: Ĵ (I − N Nᵀ).

        Built when first read after a change (a new array each time, so an earlier
        read is a snapshot that stays as it was)."""
        c = self._Jc
        if c is None:
            c = self._J.copy() if self._Pr is None else self._J.dot(self._Pr)
            c.flags.writeable = False
            self._Jc = c
        return c

    @property
    def P(self) -> np.ndarray:
        """(n, n) covariance, rad⁻² (composed from U, d for "ud")."""
        if self._covariance == "plain":
            return _ro(self._Pm.copy())
        return _ro(ud_compose(self._U_matrix(), self._pivots()))

    @property
    def U(self) -> np.ndarray:
        """(n, n) unit upper-triangular factor of P ("ud" only)."""
        self._need_ud("U")
        return _ro(self._U_matrix())

    @property
    def d(self) -> np.ndarray:
        """(n,) pivots of P = U diag(d) Uᵀ, rad⁻² ("ud" only)."""
        self._need_ud("d")
        return _ro(self._pivots())

    @property
    def gain(self) -> np.ndarray:
        """(n,) gain K of the last accepted update, rad⁻¹ (zeros before the first)."""
        return _ro(np.array(self._K))

    @property
    def information_pivots(self) -> np.ndarray:
        """(n,) 1/d, rad²: the LDLᵀ pivots of the information matrix P⁻¹ ("ud" only)."""
        self._need_ud("information_pivots")
        return _ro(1.0 / self._pivots())

    @property
    def singular_values(self) -> np.ndarray:
        """Singular values of :attr:`J`, descending (cached until the next update)."""
        c = self._svc
        if c is None:
            c = self._svc = _ro(np.linalg.svd(self.J, compute_uv=False))
        return c

    @property
    def noise(self) -> float:
        """Standard deviation of the sensor noise on x, px: ``noise_px`` if given, else
        the online estimate (kept with a detector only; 0 below ``noise_floor_px``,
        before 8 updates, and without a detector)."""
        return math.sqrt(self._noise_var())

    def uncertainty(self, T: Any) -> float:
        """About how far ‖Ĵ T‖₂ may be from ‖J T‖₂ by sensor noise alone, px/rad.

        σ̂ (2 m λ_max(Tᵀ C T))^½ for an (n, k) orthonormal T (unit joint
        directions), C the noise-induced error covariance of a row of Ĵ per unit
        noise variance of Δx (2σ̂²), kept with a detector (module doc); P, its
        bound under steady excitation, without one. Zero when the noise is zero
        (or not yet estimated).

        Raises:
            ShapeError: T is not (n, k).
        """
        T = np.asarray(T, dtype=float)
        if T.ndim == 1:
            T = T[:, None]
        if T.ndim != 2 or T.shape[0] != self._n:
            raise ShapeError("T", f"({self._n}, k)", T.shape)
        return self._uncertainty(T, self._error_matrix())

    @property
    def redundant_directions(self) -> np.ndarray:
        """(n, k) orthonormal joint-space basis of the latched redundancy, k >= 0
        (read-only; a new array whenever it changes)."""
        return self._N

    @property
    def unknown_directions(self) -> np.ndarray:
        """(n, u) directions a detector found never excited (unknown, not spared)."""
        if self._detector is None:
            return _ro(np.zeros((self._n, 0)))
        return _ro(np.array(self._detector.unknown_directions))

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
        return self._steps

    @property
    def detector(self) -> Detector | None:
        """The detector object, or None."""
        return self._detector

    @property
    def excitation(self) -> np.ndarray:
        """(n, n) Σ Δθ Δθᵀ / |Δθ|² over accepted updates (accumulated with a detector only)."""
        self._flush_excitation()
        return _ro(self._E.copy())

    @property
    def rho(self) -> float:
        """Forgetting factor."""
        return self._rho

    @property
    def covariance(self) -> str:
        """``"ud"`` or ``"plain"``."""
        return self._covariance

    @property
    def shape(self) -> tuple[int, int]:
        """(m, n)."""
        return self._m, self._n

    # ----------------------------------------------- detector hooks (internal)
    def _internal_J(self) -> np.ndarray:
        return self._J

    def _excitation(self) -> np.ndarray:
        self._flush_excitation()
        return self._E

    def _noise_var(self) -> float:
        """σ̂², the variance of the sensor noise on x per coordinate, px² (0: none/unknown)."""
        if self._noise_given is not None:
            return self._noise_given
        if self._nvar is None:
            k = self._nfill
            if k < 8:
                self._nvar = 0.0
            else:
                # median of a (1/m)·χ²_m sample, corrected to its mean
                srt = sorted(self._nbuf[:k])
                med = 0.5 * (srt[(k - 1) // 2] + srt[k // 2])
                var = med / (1.0 - 2.0 / (9.0 * self._m)) ** 3
                self._nvar = var if var > self._noise_floor2 else 0.0
        return self._nvar

    def _P_matrix(self) -> np.ndarray:
        if self._covariance == "plain":
            return 0.5 * (self._Pm + self._Pm.T)
        return ud_compose(self._U_matrix(), self._pivots())

    def _error_matrix(self) -> np.ndarray:
        """C, the noise-induced error covariance of a row of Ĵ per unit noise variance of
        Δx (rad⁻²), with a detector; else P, its upper bound at steady excitation."""
        if self._track_C:
            return 0.5 * (self._C + self._C.T)
        return self._P_matrix()

    def _uncertainty(self, T: np.ndarray, P: np.ndarray) -> float:
        var = self._noise_var()
        if var == 0.0 or T.shape[1] == 0:
            return 0.0
        lam = float(np.linalg.eigvalsh(T.T @ P @ T)[-1])
        return math.sqrt(2.0 * var * self._m * max(lam, 0.0))

    def _plain_factor(self) -> tuple[np.ndarray, np.ndarray]:
        # The plain P may have lost definiteness (the reason for UD): a detector on it
        # then sees its diagonal, rather than an exception in the middle of update().
        try:
            return ud_factor(0.5 * (self._Pm + self._Pm.T))
        except ConfigurationError:
            return np.eye(self._n), np.maximum(np.abs(np.diag(self._Pm)), 1e-300)

    def _pivots(self) -> np.ndarray:
        if self._covariance == "plain":
            return self._plain_factor()[1]
        if self._py:
            return np.array(self._dl)
        return self._dm.copy()

    def _U_matrix(self) -> np.ndarray:
        if self._covariance == "plain":
            return self._plain_factor()[0]
        if self._py:
            U = np.eye(self._n)
            cols = cols_from_flat(self._Ul, self._n) if self._unrolled else self._Ucols
            for j, col in enumerate(cols):
                U[:j, j] = col
            return U
        return self._Um.copy()

    def _need_ud(self, name: str) -> None:
        if self._covariance != "ud":
            raise ConfigurationError(
                f"{name} exists only for covariance='ud' (this estimator is {self._covariance!r})"
            )

    def __repr__(self) -> str:
        det = self._detector.name if self._detector else None
        return (
            f"JacobianEstimator(m={self._m}, n={self._n}, rho={self._rho}, "
            f"covariance={self._covariance!r}, detector={det!r}, steps={self._steps}, "
            f"rank={self.rank})"
        )
