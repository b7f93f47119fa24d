"""Redundancy detectors: which joint directions the task does not need.

Two detectors share one latch (hysteresis) and release logic (:class:`Detector`):

- :class:`GapDetector` (``"gap"``, the default in sparedof): the singular-value gap
  of the estimate Ĵ. Candidates are the trailing right singular vectors below each
  boundary r with σ_{r+1}/σ_r < ``gap`` (σ descending), most directions first; the
  first whose excited part is small against all that is kept wins. ERRATA.md: Ĵ
  learns J n ≈ 0 while the prior still drives every direction, and forgetting
  never erases it.
- :class:`PivotDetector` (``"pivot"``, the paper's, corrected): the *information*
  pivots 1/d_j of P = U D Uᵀ collapse (the paper's "small d_j" is backwards). The
  pivots are split at their largest consecutive ratio; if it exceeds ``ratio`` the
  wound-up pivots are flagged and their columns u_j of U, orthonormalised, are the
  candidates. In closed loop several pivots wind up together and the u_j are far
  from the null space (benchmarks/RESULTS.md): use it as the paper's reference.

Unknown is not redundant. Both detectors gate their candidates on excitation: the
estimator accumulates E = Σ Δθ Δθᵀ / |Δθ|² over accepted updates (no forgetting;
each update adds one unit of trace, so vᵀ E v counts "step-equivalents" of
excitation along a unit direction v). Directions of the candidate subspace within
~6° of orthogonal to the unexcited eigenspace of E (eigenvalues < ``min_excitation``)
are *redundant*: excited, and the estimate learned they do nothing. The rest are
*unknown*: never excited, Ĵ there is still the prior. The gap detector also asks
that Ĵ N be small against every kept direction, unknown ones included (a
never-excited prior direction keeps its prior gain, 100·√2 px/rad for the paper's
Ĵ(0), and a not-yet-converged direction below it is no redundancy). Unknown
directions are reported (``unknown_directions``) but never spared: the task keeps
them, so a lower task cannot move them, and the primary does not use them either
(its Ĵ there is the prior, zero for an m < n prior's extra joints). A scenario that
wants them probes them (moves them on purpose) until they are known.

Latch and release (hysteresis). Checks run every ``refresh`` accepted updates
(one SVD of the (m, n) estimate; nothing in between). A detection needs
``confirm`` consecutive agreeing checks. Once latched:

- the estimator exposes Ĵ (I − N Nᵀ), so the task's J never refills to full
  rank. The RLS estimate itself is left untruncated: truncating it behind P's
  back injects an error along N that P then spreads into weakly excited
  directions (measured: ‖Ĵ − J‖ grew from 0.005 to 10³ px/rad once a lower task
  moved along N);
- at each check, N is re-estimated (``track=True``): within the trailing subspace
  of the SVD of Ĵ, the k directions closest to the latched ones. So N follows a
  configuration-dependent null space;
- growth: more directions are added after ``grow_confirm`` agreeing checks
  (null directions of a plant converge one by one);
- release rule: if at ``release_count`` consecutive checks ‖Ĵ N‖ exceeds
  ``release_ratio`` times the smallest kept singular value (the larger of now
  and at the latch) and ``release_growth`` times its value at the latch, the
  latch drops (event ``"release"``): motion along N produced sensor change that
  the truncated Ĵ cannot explain, so the task's rank grew. Detection may start
  again ``min_steps`` later. ``release_ratio`` (0.2) sits ten times above ``gap``
  (0.02); with the count this is the hysteresis. ``JacobianEstimator.release()``
  drops it explicitly (e.g. after a joint fault). Without motion along N nothing
  can be learned there, so nothing is released.

Sensor noise. The estimator gives a confidence for Ĵ (``JacobianEstimator.uncertainty``:
u(T) ≈ σ̂ (2 m λ_max(Tᵀ C T))^½, σ̂ the noise of x, C the noise-induced error
covariance of a row of Ĵ). With noise, a weakly excited direction's P winds up and
Ĵ there learns noise slopes; a ratio of singular values then means nothing. So,
when σ̂ > 0, every judgement is made against u with ``confidence`` z (default 3):

- a gap at r (σ_{r+1} < ``gap`` · σ_r, as noise-free) is significant only if the
  trailing directions T are known to be small, σ_{r+1} + z·u(T) ≤ ``resolution`` ·
  σ_r, and the last kept one is known not to be, σ_r ≥ 2 z·u(v_r). (Accepting
  σ_{r+1} merely within z·u of 0 was tried: on the arm it called the weak real
  σ₃ ≈ 0.07 σ₂ null, two directions instead of one);
- a release hit must also be significant, ‖Ĵ N‖ > z·u(N): a direction whose P
  wound up while nothing moved along it shows noise there, not a rank change;
- tracking re-estimates N only while z·u(T) < ``release_ratio`` · σ_r (a latched N
  that stops following drifts, and a 1° tilt towards σ₁ = 4700 px/rad already
  reads as ‖Ĵ N‖ ≈ 0.2 σ_r on the paper's plant: a false release).

Noise-free, u = 0 and all of this reduces to the rules above. The price is
information: the resolution bound needs λ_max(Tᵀ C T) ≤ (resolution·σ_r / (z σ̂))² / 2m,
i.e. enough excitation along the null direction and the weakest kept one, against
the noise. Without it nothing is detected, rather than something false.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Protocol, cast

import numpy as np

from sparedof.errors import ConfigurationError


@dataclass(frozen=True)
class DetectionEvent:
    """One change of the detected redundancy.

    Attributes:
        step: the estimator's accepted-update count when it happened.
        kind: ``"detect"`` or ``"release"``.
        directions: (n, k) orthonormal joint-space basis after the event (k = 0 on release).
        detector: name of the detector (``"gap"``, ``"pivot"`` ...).
        unknown: (n, u) directions judged unexcited (unknown, not redundant) at the event.
    """

    step: int
    kind: str
    directions: np.ndarray
    detector: str
    unknown: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))


class EstimatorView(Protocol):
    """What a detector reads from the estimator (duck-typed; see JacobianEstimator)."""

    @property
    def steps(self) -> int: ...
    def _internal_J(self) -> np.ndarray: ...
    def _pivots(self) -> np.ndarray: ...
    def _U_matrix(self) -> np.ndarray: ...
    def _excitation(self) -> np.ndarray: ...
    def _noise_var(self) -> float: ...
    def _P_matrix(self) -> np.ndarray: ...
    def _uncertainty(self, T: np.ndarray, P: np.ndarray) -> float: ...


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.flags.writeable = False
    return a


def _positive(name: str, value: Any, integer: bool = False) -> Any:
    ok = isinstance(value, (int, float, np.integer, np.floating)) and value > 0
    if integer:
        ok = ok and float(value) == int(value)
    if not ok or not np.isfinite(value):
        kind = "a positive integer" if integer else "a positive finite number"
        raise ConfigurationError(f"{name} must be {kind}, got {value!r}")
    return int(value) if integer else float(value)


class Detector:
    """Base class: latch, tracking, growth and release; subclasses propose candidates.

    Args:
        refresh: run the check (and its one SVD) every this many accepted updates.
        min_steps: no detection before this many accepted updates (and for this
            many after a release).
        min_excitation: excitation (step-equivalents, see module doc) a direction
            needs to be called redundant rather than unknown.
        release_ratio: a check is a release hit when ‖Ĵ N‖ > release_ratio · σ_r
            (Ĵ the untruncated estimate; σ_r the smallest singular value kept, the
            larger of now and at the latch): motion along N produced sensor change
            that the truncated Ĵ cannot explain.
        release_growth: a hit also needs ‖Ĵ N‖ above this many times its value at
            the latch (matters for a direction latched while not small, as the
            pivot detector's can be).
        release_count: consecutive hits that release the latch.
        track: re-estimate the latched directions at each check (while the
            estimate's gap below them is under ``track_gap``).
        track_gap: σ_{r+1}/σ_r below which the latched directions are re-estimated.
        confirm: consecutive checks that must propose the same number of
            directions before they latch (the estimate converges abruptly: the
            first check past the threshold can still be a few degrees off).
        grow_confirm: the same for adding directions to a latched redundancy.
            Longer: a weak but real direction of a nonlinear plant can dip for a
            check or two while a lower task sweeps the configuration (seen on the
            paper's arm at 10 ms, σ₃ ≈ 80 px/rad dipping to 7); a true extra null
            direction stays null.
        confidence: z, how many estimated noise levels (see module doc) a
            judgement must clear when the estimator has seen sensor noise.
    """

    name = "detector"

    def __init__(
        self,
        *,
        refresh: int = 5,
        min_steps: int = 20,
        min_excitation: float = 2.0,
        release_ratio: float = 0.2,
        release_growth: float = 2.0,
        release_count: int = 3,
        track: bool = True,
        track_gap: float = 0.1,
        confirm: int = 2,
        grow_confirm: int = 6,
        confidence: float = 3.0,
    ) -> None:
        self.refresh = _positive("refresh", refresh, integer=True)
        self.min_steps = _positive("min_steps", min_steps, integer=True)
        self.min_excitation = _positive("min_excitation", min_excitation)
        self.release_ratio = _positive("release_ratio", release_ratio)
        self.release_growth = _positive("release_growth", release_growth)
        self.release_count = _positive("release_count", release_count, integer=True)
        self.track = bool(track)
        self.track_gap = _positive("track_gap", track_gap)
        self.confirm = _positive("confirm", confirm, integer=True)
        self.grow_confirm = _positive("grow_confirm", grow_confirm, integer=True)
        self.confidence = _positive("confidence", confidence)
        self.bind(0)

    # state -----------------------------------------------------------------
    def bind(self, n: int) -> None:
        """Reset the detector for an n-joint estimator."""
        self._n = n
        self._N = np.zeros((n, 0))
        self._unknown = np.zeros((n, 0))
        self._hits = 0
        self._ref_sigma = 0.0
        self._ref_along = 0.0
        self._quiet_until = 0
        self._pending = 0
        self._pending_k = -1
        self._P: np.ndarray | None = None  # P at the current check (noisy estimators)
        self._noisy = False
        self._vectors_needed = False  # at the last check
        self._est: Any = None

    @property
    def directions(self) -> np.ndarray:
        """(n, k) latched redundant directions, orthonormal."""
        return self._N

    @property
    def unknown_directions(self) -> np.ndarray:
        """(n, u) directions found unexcited at the last check (not spared)."""
        return self._unknown

    @property
    def latched(self) -> bool:
        """Whether a redundancy is latched."""
        return self._N.shape[1] > 0

    def release(self, step: int) -> DetectionEvent | None:
        """Drop the latch; returns the release event, or None if nothing was latched."""
        if not self.latched:
            return None
        self._N = np.zeros((self._n, 0))
        self._hits = 0
        self._pending = 0
        self._quiet_until = step + self.min_steps
        return DetectionEvent(
            step, "release", _readonly(self._N), self.name, _readonly(self._unknown)
        )

    # the check ---------------------------------------------------------------
    def observe(self, est: EstimatorView) -> DetectionEvent | None:
        """Called after every accepted update; updates :attr:`directions`.

        Returns:
            A detection or release event, or None.
        """
        step = est.steps
        if step % self.refresh or step < self._quiet_until:
            return None
        J = est._internal_J()
        n = self._n
        noise = getattr(est, "_noise_var", None)
        self._noisy = bool(noise is not None and noise() > 0.0)
        self._est = est
        self._P = None
        if self._noisy:  # the noise-induced error covariance of a row of Ĵ (P if not kept)
            err = getattr(est, "_error_matrix", None) or est._P_matrix
            self._P = err()
        k = self._N.shape[1]
        sig = Vt = None
        # the singular values may be all this check needs (unless the last check
        # needed the vectors: a gap seen once tends to stay, and then the values
        # alone would be one SVD too many)
        if not (k or self._noisy or self._vectors_needed):
            sig = _padded(np.linalg.svd(J, compute_uv=False), n)
            if self._needs_vectors(sig):
                sig = None
        if sig is None:
            # Vt (n, n) whole: the thin SVD has it when m >= n (and is cheaper)
            _, s, Vt = np.linalg.svd(J, full_matrices=J.shape[0] < n)
            sig = _padded(s, n)
        self._vectors_needed = bool(k or self._noisy or self._needs_vectors(sig))
        if k:
            u = self._unknown.shape[1]
            r = n - k - u  # directions the task uses
            top = sig[r - 1] if r >= 1 else 0.0
            # First follow the configuration, then judge the latch. Only re-estimate N
            # while the estimate shows it clearly (σ_{r+1}/σ_r < track_gap); under
            # sensor noise the trailing vectors of a noise-floor estimate wander.
            tracking = self.track and top > 0.0 and sig[r] < self.track_gap * top
            Vt = cast(np.ndarray, Vt)  # always computed when latched (k > 0)
            if tracking and self._noisy:  # and the trailing vectors are not mostly noise
                tracking = self.confidence * self._unc(Vt[r:].T) < self.release_ratio * top
            if tracking:
                T = Vt[r:].T  # trailing subspace (n, k + u)
                if u:
                    self._N = _closest(T, self._N)
                    self._unknown = _closest(T, self._unknown)
                else:
                    self._N = T  # the whole trailing subspace: any basis of it will do
            # ‖Ĵ N‖₂: the largest trailing σ when N is exactly the trailing subspace
            along = float(sig[r]) if tracking and not u else _norm2(J.dot(self._N))

            # The reference σ is the larger of now and at the latch, so that kept
            # directions still converging towards zero (a redundancy about to grow)
            # do not look like a release.
            if (
                along > self.release_ratio * max(top, self._ref_sigma)
                and along > self.release_growth * self._ref_along
                and (not self._noisy or along > self.confidence * self._unc(self._N))
            ):
                self._hits += 1
                if self._hits >= self.release_count:
                    return self.release(step)
            else:
                self._hits = 0
        if step < self.min_steps:
            return None
        # detection, or growth of a latched redundancy (never shrinking but by release)
        N = unknown = None
        for cand in self._propose(est, sig, Vt):
            if cand.shape[1] <= k:
                break  # candidates come largest first
            N_c, unk_c = self._gate(cand, est._excitation())
            if N_c.shape[1] > k and (not self.check_small or self._still_small(J, N_c)):
                N, unknown = N_c, unk_c
                break
            if unknown is None and not k:
                self._unknown = unk_c  # report what is unknown, even without a detection
        if N is None or unknown is None:
            self._pending = 0
            return None
        kc = N.shape[1]
        self._pending = self._pending + 1 if kc == self._pending_k else 1
        self._pending_k = kc
        if self._pending < (self.grow_confirm if k else self.confirm):
            return None
        self._pending = 0
        self._N, self._unknown = N, unknown
        self._hits = 0
        kept = _kept_singular_values(J, N)
        self._ref_sigma = float(kept.min()) if kept.size else 0.0
        self._ref_along = _norm2(J.dot(N))
        return DetectionEvent(step, "detect", _readonly(N), self.name, _readonly(unknown))

    def _unc(self, T: np.ndarray) -> float:
        """u(T) at this check, px/rad (0 when the estimator has seen no noise)."""
        if not self._noisy or self._P is None:
            return 0.0
        return float(self._est._uncertainty(T, self._P))

    def _gate(self, T: np.ndarray, E: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Split the candidate subspace T into redundant (excited) and unknown parts.

        The unexcited subspace is spanned by the eigenvectors of E with less than
        ``min_excitation``; a direction of span(T) is redundant only if it is within
        ~6° of orthogonal to it (sine < 0.1), unknown otherwise.
        """
        w, V = np.linalg.eigh(E)
        unexcited = V[:, w < self.min_excitation]
        if unexcited.shape[1] == 0:
            return T, T[:, :0]
        _, sv, Wt = np.linalg.svd(unexcited.T @ T, full_matrices=True)
        sines = np.zeros(T.shape[1])
        sines[: sv.size] = sv
        red = sines < 0.1
        return T @ Wt[red].T, T @ Wt[~red].T

    def _propose(
        self, est: EstimatorView, sig: np.ndarray, Vt: np.ndarray | None
    ) -> list[np.ndarray]:
        """Candidate subspaces (n, c), most directions first; ``sig``, ``Vt``: SVD of Ĵ
        (``Vt`` None when :meth:`_needs_vectors` said no)."""
        raise NotImplementedError

    def _needs_vectors(self, sig: np.ndarray) -> bool:
        """Whether a check of an unlatched, noise-free estimate with these singular
        values needs the singular vectors too (else one SVD without them, ~5 µs less)."""
        return True

    def _still_small(self, J: np.ndarray, N: np.ndarray) -> bool:
        """Whether Ĵ N is small against every direction kept, unknown ones included.

        Directions with structurally zero gain (e.g. the unused joints of an
        m < n prior) are left out of the reference.
        """
        s_keep = _kept_singular_values(J, N)
        if s_keep.size == 0:
            return True
        return _norm2(J.dot(N)) < self._small_ratio * float(s_keep.min())

    _small_ratio = 0.2
    #: Whether candidates must be small against all that is kept (the pivot detector,
    #: the paper's, does not look at Ĵ).
    check_small = True


def _padded(s: np.ndarray, n: int) -> np.ndarray:
    """The singular values s of an (m, n) matrix as n values (zeros after min(m, n))."""
    if s.size == n:
        return s
    sig = np.zeros(n)
    sig[: s.size] = s
    return sig


def _norm2(M: np.ndarray) -> float:
    """‖M‖₂, the largest singular value (a vector norm for one column: no SVD)."""
    if M.shape[1] == 1:
        c = M[:, 0]
        return math.sqrt(float(c.dot(c)))
    return float(np.linalg.norm(M, 2))


def _kept_singular_values(J: np.ndarray, N: np.ndarray) -> np.ndarray:
    """The nonzero singular values of Ĵ on the complement of span(N) (orthonormal N).

    Those of Ĵ (I − N Nᵀ): the same as of Ĵ Q for an orthonormal basis Q of the
    complement, plus k zeros, which the relative cut drops with any structurally
    zero ones (e.g. the unused joints of an m < n prior). No QR needed.
    """
    s = np.linalg.svd(J - J.dot(N).dot(N.T), compute_uv=False)
    return s[s > 1e-9 * max(float(s.max(initial=0.0)), 1e-300)]


def _closest(T: np.ndarray, N: np.ndarray) -> np.ndarray:
    """The k-dim subspace of span(T) closest to span(N), as an orthonormal basis."""
    if N.shape[1] == 0:
        return N
    a, _, bt = np.linalg.svd(T.T @ N, full_matrices=False)
    return T @ (a @ bt)


class GapDetector(Detector):
    """Singular-value gap of the estimate Ĵ, gated by excitation.

    Args:
        gap: latch rank r when σ_{r+1}/σ_r < gap (σ of Ĵ, descending). 0.02, not
            ERRATA's 0.05: the paper's arm has σ₃/σ₂ ≈ 0.07 (82 vs 1165 px/rad), and
            a transient underestimate of σ₃ crossed 0.05; a converged null direction
            falls to ~1e-4 of σ_r noise-free.
        trigger_ratio: if set, wait until the pivots' max d / min d exceeds it
            once (the pivot trigger of ERRATA.md) before looking at the gap.
        resolution: under sensor noise, a gap at r needs σ_{r+1} + z·u ≤
            resolution · σ_r (module doc): the null directions are then known to
            within about resolution/z rad of tilt towards the kept ones. 0.2.
        **kwargs: see :class:`Detector`.
    """

    name = "gap"

    def __init__(
        self,
        gap: float = 0.02,
        trigger_ratio: float | None = None,
        resolution: float = 0.2,
        **kwargs: Any,
    ):
        super().__init__(**kwargs)
        self.gap = _positive("gap", gap)
        self.resolution = _positive("resolution", resolution)
        if not self.resolution < 1.0:
            raise ConfigurationError(f"resolution must be in (0, 1), got {resolution!r}")
        self._small_ratio = self.gap
        if not self.gap < 1.0:
            raise ConfigurationError(f"gap must be in (0, 1), got {gap!r}")
        self.trigger_ratio = (
            None if trigger_ratio is None else _positive("trigger_ratio", trigger_ratio)
        )
        self._triggered = trigger_ratio is None

    def _needs_vectors(self, sig: np.ndarray) -> bool:
        sl = sig.tolist()  # the vectors only matter below a gap
        return any(sl[r] < self.gap * sl[r - 1] for r in range(1, len(sl)))

    def _propose(
        self, est: EstimatorView, sig: np.ndarray, Vt: np.ndarray | None
    ) -> list[np.ndarray]:
        if not self._triggered:
            d = est._pivots()
            if float(d.max()) <= self.trigger_ratio * float(d.min()):  # type: ignore[operator]
                return []
            self._triggered = True
        sl = sig.tolist()
        if sl[0] <= 0.0:
            return []
        # Every boundary with a gap, most directions first. The caller takes the
        # first whose excited part is small against all that is kept (unknown
        # directions included): a weak but real σ (σ₃ of the paper's J is 0.13 σ₂)
        # next to a never-excited prior direction is not a rank boundary.
        out: list[np.ndarray] = []
        gap = self.gap
        if Vt is None:  # no gap (see _needs_vectors)
            return out
        for r in range(1, len(sl)):
            if sl[r] < gap * sl[r - 1] and (
                not self._noisy or self._significant(sl[r], sl[r - 1], Vt[r:].T, Vt[r - 1 : r].T)
            ):
                out.append(Vt[r:].T)
        return out

    def _significant(self, small: float, kept: float, T: np.ndarray, v: np.ndarray) -> bool:
        """Whether ‖Ĵ T‖ = ``small`` is a gap below the kept singular value ``kept``
        (v its direction): the ratio test, and under noise the confidence tests."""
        if not small < self.gap * kept:
            return False
        if not self._noisy:
            return True
        z = self.confidence
        return small + z * self._unc(T) <= self.resolution * kept and kept >= 2.0 * z * self._unc(v)

    def _still_small(self, J: np.ndarray, N: np.ndarray) -> bool:
        s_keep = _kept_singular_values(J, N)
        if s_keep.size == 0:
            return True
        along = _norm2(J.dot(N))
        if not self._noisy:
            return along < self._small_ratio * float(s_keep.min())
        return along < self._small_ratio * float(s_keep.min()) and (
            along + self.confidence * self._unc(N) <= self.resolution * float(s_keep.min())
        )


class PivotDetector(Detector):
    """The paper's detector, corrected: collapsed information pivots 1/d_j, directions u_j.

    Args:
        ratio: flag when the wound-up pivots exceed the others by this factor
            (largest ratio between consecutive sorted d's).
        **kwargs: see :class:`Detector`. ``track`` defaults to False: the
            direction stays the flagged u_j, as in the paper.
    """

    name = "pivot"
    check_small = False

    def __init__(self, ratio: float = 1e3, **kwargs: Any):
        kwargs.setdefault("track", False)
        super().__init__(**kwargs)
        self.ratio = _positive("ratio", ratio)

    def _needs_vectors(self, sig: np.ndarray) -> bool:
        return False  # the candidates come from the pivots and U

    def _propose(
        self, est: EstimatorView, sig: np.ndarray, Vt: np.ndarray | None
    ) -> list[np.ndarray]:
        d = est._pivots()
        order = np.argsort(d)[::-1]  # most wound-up first
        ds = d[order]
        steps = ds[:-1] / ds[1:]
        i = int(np.argmax(steps))
        if steps[i] <= self.ratio:
            return []
        Q, _ = np.linalg.qr(est._U_matrix()[:, order[: i + 1]])
        return [Q]


DETECTORS: dict[str, type[Detector]] = {"gap": GapDetector, "pivot": PivotDetector}


def make_detector(spec: str | Detector, **options: Any) -> Detector:
    """A detector from its name (``"gap"``, ``"pivot"``) and options, or the object itself."""
    if isinstance(spec, Detector):
        if options:
            raise ConfigurationError(
                f"detector options {sorted(options)} given with a detector object; "
                "set them on the object instead"
            )
        return spec
    if isinstance(spec, str) and spec in DETECTORS:
        try:
            return DETECTORS[spec](**options)
        except TypeError as exc:
            raise ConfigurationError(f"bad option for detector {spec!r}: {exc}") from None
    raise ConfigurationError(
        f"unknown detector {spec!r}; valid: None, {sorted(DETECTORS)} or a Detector object"
    )
