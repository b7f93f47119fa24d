"""Redundancy detectors: which joint directions the task does not need.

A detector sees the estimator only through an
:class:`~sparedof.estimation.snapshot.EstimateSnapshot`, every ``refresh`` accepted
updates (:meth:`Detector.observe`). Each check runs four steps:

1. **track**: re-estimate a latched N within the trailing subspace of the SVD of Ĵ
   (the k directions closest to the latched ones), so that N follows a
   configuration-dependent null space;
2. **release**: drop the latch (event ``"release"``) after ``release_count``
   consecutive checks where ‖Ĵ N‖ exceeds ``release_ratio`` times the smallest kept
   singular value (the larger of now and at the latch) and ``release_growth``
   times its value at the latch: motion along N produced sensor change that the
   truncated Ĵ cannot explain. A latch a check can neither renew nor release
   (below) is released once the plant has moved ``stale`` rad (``stale_along``
   along N) since it was last renewed. Detection may start again ``min_steps`` later;
3. **propose**: :meth:`Detector.propose` gives candidate subspaces, most
   directions first; each is split by the excitation gate (:meth:`Detector.gate`)
   into a redundant part and an unknown part, and the first whose redundant part
   grows the latch and passes :meth:`Detector.still_small` wins (a
   :class:`Proposal`);
4. **confirm**: :meth:`Detector.confirm` latches a proposal after ``confirm``
   consecutive checks proposing as many directions (``grow_confirm`` to add
   directions to a latch); :meth:`Detector.latch` takes it.

A new detector subclasses :class:`Detector` and overrides :meth:`~Detector.propose`
(and :meth:`~Detector.needs_vectors`); it may override :meth:`~Detector.confirm` to
certify a proposal before it latches. Both read only the snapshot.

The two detectors:

- :class:`GapDetector` (``"gap"``, the default in sparedof): the singular-value gap
  of the estimate Ĵ. Candidates are the trailing right singular vectors below each
  boundary r with σ_{r+1}/σ_r < ``gap`` (σ descending). Ĵ learns J n ≈ 0 while the
  prior still drives every direction, and forgetting never erases it
  (docs/notes/paper-corrections.md).
- :class:`PivotDetector` (``"pivot"``, the paper's, corrected): the *information*
  pivots 1/d_j of P = U D Uᵀ collapse (the paper's "small d_j" is backwards). The
  pivots are split at their largest consecutive ratio; if it exceeds ``ratio`` the
  wound-up pivots are flagged and their columns u_j of U, orthonormalised, are the
  candidates. The paper's reference; in closed loop its u_j are far from the null
  space (docs/notes/estimation.md).

Unknown is not redundant. The excitation E = Σ Δθ Δθᵀ / |Δθ|² (no forgetting; vᵀ E v
counts the step-equivalents of excitation along a unit direction v) gates every
candidate: directions within ~6° of orthogonal to the eigenspace of E below
``min_excitation`` are *redundant* (excited, and the estimate learned they do
nothing); the rest are *unknown* (never excited, Ĵ there is still the prior). The
gap detector also asks that Ĵ N be small against every kept direction, unknown
ones included. Unknown directions are reported (``unknown_directions``) but never
spared: the task keeps them, and a scenario that wants them probes them.

While latched, the estimator exposes Ĵ (I − N Nᵀ); the RLS estimate itself is
left untruncated (docs/notes/estimation.md: why).

Sensor noise. When σ̂ > 0 every judgement is made against the snapshot's
uncertainty u(T) ≈ σ̂ (2 m λ_max(Tᵀ C T))^½ with ``confidence`` z:

- a gap at r is significant only if σ_{r+1} + z·u(T) ≤ ``resolution`` · σ_r (T the
  trailing directions) and σ_r ≥ 2 z·u(v_r) (v_r the last kept one);
- a release hit must also be significant, ‖Ĵ N‖ > z·u(N);
- tracking re-estimates N only while z·u(T) < ``release_ratio`` · σ_r.

Noise-free, u = 0 and all of this reduces to the rules above. Without enough
excitation along the null direction against the noise, nothing is detected rather
than something false.

A latch is a statement made with evidence, and it holds only near where the evidence
was. A check *renews* it when it re-estimates N (tracking) or, noise-free, tests Ĵ N
directly against the release rule. Under noise, a check that can neither track nor
release (z·u(N) above both thresholds: the data no longer say where the null space
is, nor that N moves the task) renews nothing; if the plant has moved ``stale`` rad,
or ``stale_along`` rad along N, since the last renewal (``EstimateSnapshot.motion``
summed over the checks since, including any the estimator skipped), the latch is
released. The certified estimator's rule for a statement whose renewal failed, with
its budget (docs/notes/trackers.md: measured on the paper arm, a latch frozen this
way while the posture swung turned 33° from the truth).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from sparedof.checks import positive
from sparedof.errors import ConfigurationError
from sparedof.estimation.snapshot import EstimateSnapshot

__all__ = [
    "DETECTORS",
    "STALE_ALONG_RAD",
    "STALE_RAD",
    "DetectionEvent",
    "Detector",
    "DetectorName",
    "GapDetector",
    "PivotDetector",
    "Proposal",
    "Spectrum",
    "make_detector",
]


#: Net joint motion since the last renewal after which a statement is stale, rad
#: (the certified estimator's ``stale``; a latch whose renewal failed gets half).
STALE_RAD = 0.15
#: The same along the latched directions (the motion that turns a null space fastest).
STALE_ALONG_RAD = 0.05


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


@dataclass(frozen=True)
class Spectrum:
    """The SVD of Ĵ at a check.

    Attributes:
        values: (n,) singular values of Ĵ, descending, px/rad (zeros past min(m, n)).
        right_vectors: (n, n) Vᵀ (rows: right singular vectors, unit joint
            directions), or None when the check needed no vectors
            (:meth:`Detector.needs_vectors`).
    """

    values: np.ndarray
    right_vectors: np.ndarray | None


@dataclass(frozen=True)
class Proposal:
    """A candidate redundancy, after the excitation gate.

    Attributes:
        directions: (n, k) orthonormal, excited: redundant if confirmed.
        unknown: (n, u) orthonormal, never excited enough (unknown, not spared).
    """

    directions: np.ndarray
    unknown: np.ndarray


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.flags.writeable = False
    return a


class Detector:
    """Base class: latch, tracking, growth and release; subclasses propose candidates.

    A check (:meth:`observe`, every ``refresh`` accepted updates) runs four steps:
    track (re-estimate a latched N), release (drop a latch the data contradict),
    propose (:meth:`propose`: candidate subspaces, gated by excitation into
    redundant and unknown parts, then :meth:`still_small`) and confirm
    (:meth:`confirm`: latch after ``confirm`` agreeing checks). A new detector
    overrides :meth:`propose` (and :meth:`needs_vectors`), and may override
    :meth:`confirm` to add its own certificate before latching.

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
            directions before they latch.
        grow_confirm: the same for adding directions to a latched redundancy.
        confidence: z, how many estimated noise levels (see module doc) a
            judgement must clear when the estimator has seen sensor noise.
        stale: net joint motion ‖ΣΔθ‖ since the last renewal after which a latch no
            check could renew is released, rad | m (module doc; default half of
            STALE_RAD, the certified estimator's budget after a failed renewal).
        stale_along: the same along the latched N, ‖Nᵀ ΣΔθ‖, rad | m.

    Attributes:
        unrenewed: True while latched after a check that could neither renew nor
            release the latch (module doc); the estimator then calls :meth:`age`
            after every update until the next check.

    Raises:
        ConfigurationError: an option that is not a positive number (integer
            where counted).
    """

    name = "detector"
    #: Whether candidates must be small against all that is kept (the pivot
    #: detector, the paper's, does not look at Ĵ).
    check_small = True
    _small_ratio = 0.2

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
        stale: float = 0.5 * STALE_RAD,
        stale_along: float = STALE_ALONG_RAD,
    ) -> None:
        self.refresh = positive("refresh", refresh, integer=True)
        self.min_steps = positive("min_steps", min_steps, integer=True)
        self.min_excitation = positive("min_excitation", min_excitation)
        self.release_ratio = positive("release_ratio", release_ratio)
        self.release_growth = positive("release_growth", release_growth)
        self.release_count = positive("release_count", release_count, integer=True)
        self.track = bool(track)
        self.track_gap = positive("track_gap", track_gap)
        self.confirm_count = positive("confirm", confirm, integer=True)
        self.grow_confirm = positive("grow_confirm", grow_confirm, integer=True)
        self.confidence = positive("confidence", confidence)
        self.stale = positive("stale", stale)
        self.stale_along = positive("stale_along", stale_along)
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
        self._vectors_needed = False  # at the last check
        self._tracked = False  # whether the last check re-estimated N
        self.unrenewed = False  # latched, and the last check could not renew it
        self._drift = np.zeros(n)  # net joint motion since the latch was last renewed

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
        self.unrenewed = False
        self._quiet_until = step + self.min_steps
        return DetectionEvent(step, "release", _frozen(self._N), self.name, _frozen(self._unknown))

    # the check ---------------------------------------------------------------
    def observe(self, snap: EstimateSnapshot) -> DetectionEvent | None:
        """One check: track, release, propose, confirm; updates :attr:`directions`.

        Returns:
            A detection or release event, or None.
        """
        step = snap.step
        if snap.motion is not None:  # the motion since the last call (estimator: check)
            self._drift += snap.motion
        if step % self.refresh or step < self._quiet_until:
            return None
        spectrum = self._spectrum(snap)
        if self.latched:
            along = self._track(snap, spectrum)
            if self._release_hit(snap, spectrum, along):
                self._hits += 1
                if self._hits >= self.release_count:
                    return self.release(step)
            else:
                self._hits = 0
            self.unrenewed = snap.noisy and not self._tracked  # module doc
            if not self.unrenewed:
                self._drift[:] = 0.0
            elif self._stale(None):
                return self.release(step)
        if step < self.min_steps:
            return None
        return self.confirm(snap, self._best_proposal(snap, spectrum))

    def age(self, motion: np.ndarray, step: int) -> DetectionEvent | None:
        """Between checks, after one that could not renew the latch (:attr:`unrenewed`):
        release it at once if the plant has moved the stale budget since its last
        renewal, ``motion`` (n,) being the net joint motion since that check, rad | m.

        Returns:
            The release event, or None.
        """
        if self.unrenewed and self.latched and self._stale(motion):
            return self.release(step)
        return None

    def _stale(self, motion: np.ndarray | None) -> bool:
        """Whether the net joint motion since the last renewal (plus ``motion``, since
        the last check) reached ``stale`` rad, or ``stale_along`` rad along N."""
        drift = self._drift if motion is None else self._drift + motion
        along = self._N.T.dot(drift)
        return (
            math.sqrt(float(drift.dot(drift))) >= self.stale
            or math.sqrt(float(along.dot(along))) >= self.stale_along
        )

    def _spectrum(self, snap: EstimateSnapshot) -> Spectrum:
        """The SVD of Ĵ, without the vectors when this check cannot need them."""
        J, n = snap.J, self._n
        noisy = snap.noisy
        sig = Vt = None
        # the singular values may be all this check needs (unless the last check
        # needed the vectors: a gap seen once tends to stay, and then the values
        # alone would be one SVD too many)
        if not (self.latched or noisy or self._vectors_needed):
            sig = _padded(np.linalg.svd(J, compute_uv=False), n)
            if self.needs_vectors(sig):
                sig = None
        if sig is None:
            # Vt (n, n) whole: the thin SVD has it when m >= n (and is cheaper)
            _, s, Vt = np.linalg.svd(J, full_matrices=J.shape[0] < n)
            sig = _padded(s, n)
        self._vectors_needed = bool(self.latched or noisy or self.needs_vectors(sig))
        return Spectrum(sig, Vt)

    def _kept_rank(self) -> int:
        """r: the directions the task uses (n − latched − unknown)."""
        return self._n - self._N.shape[1] - self._unknown.shape[1]

    def _track(self, snap: EstimateSnapshot, spectrum: Spectrum) -> float:
        """Re-estimate the latched N within the trailing subspace of Ĵ; returns ‖Ĵ N‖₂.

        Only while the estimate shows it clearly (σ_{r+1}/σ_r < track_gap) and, under
        noise, while the trailing vectors are not mostly noise.
        """
        sig, Vt = spectrum.values, spectrum.right_vectors
        if Vt is None:  # always computed when latched
            raise ConfigurationError("a latched check needs the singular vectors")
        u = self._unknown.shape[1]
        r = self._kept_rank()
        top = sig[r - 1] if r >= 1 else 0.0
        tracking = self.track and top > 0.0 and sig[r] < self.track_gap * top
        if tracking and snap.noisy:
            tracking = self.confidence * snap.uncertainty(Vt[r:].T) < self.release_ratio * top
        self._tracked = tracking
        if tracking:
            T = Vt[r:].T  # trailing subspace (n, k + u)
            if u:
                self._N = _closest(T, self._N)
                self._unknown = _closest(T, self._unknown)
            else:
                self._N = T  # the whole trailing subspace: any basis of it will do
        # ‖Ĵ N‖₂: the largest trailing σ when N is exactly the trailing subspace
        return float(sig[r]) if tracking and not u else _norm2(snap.J.dot(self._N))

    def _release_hit(self, snap: EstimateSnapshot, spectrum: Spectrum, along: float) -> bool:
        """Whether ‖Ĵ N‖ = ``along`` contradicts the latch at this check.

        The reference σ is the larger of now and at the latch, so that kept
        directions still converging towards zero (a redundancy about to grow) do
        not look like a release.
        """
        r = self._kept_rank()
        top = spectrum.values[r - 1] if r >= 1 else 0.0
        return (
            along > self.release_ratio * max(top, self._ref_sigma)
            and along > self.release_growth * self._ref_along
            and (not snap.noisy or along > self.confidence * snap.uncertainty(self._N))
        )

    def _best_proposal(self, snap: EstimateSnapshot, spectrum: Spectrum) -> Proposal | None:
        """The first candidate that grows the latch, is excited and is still small."""
        k = self._N.shape[1]
        for cand in self.propose(snap, spectrum):
            if cand.shape[1] <= k:
                break  # candidates come largest first
            gated = self.gate(cand, snap.excitation)
            if gated.directions.shape[1] > k and (
                not self.check_small or self.still_small(snap, gated.directions)
            ):
                return gated
            if not k:
                self._unknown = gated.unknown  # report what is unknown, even undetected
        return None

    def confirm(self, snap: EstimateSnapshot, proposal: Proposal | None) -> DetectionEvent | None:
        """Latch ``proposal`` once ``confirm`` (``grow_confirm`` when growing)
        consecutive checks propose as many directions; returns the detect event."""
        if proposal is None:
            self._pending = 0
            return None
        growing = self.latched
        kc = proposal.directions.shape[1]
        self._pending = self._pending + 1 if kc == self._pending_k else 1
        self._pending_k = kc
        if self._pending < (self.grow_confirm if growing else self.confirm_count):
            return None
        self._pending = 0
        return self.latch(snap, proposal)

    def latch(self, snap: EstimateSnapshot, proposal: Proposal) -> DetectionEvent:
        """Take ``proposal`` as the redundancy now; returns the detect event."""
        N, J = proposal.directions, snap.J
        self._N, self._unknown = N, proposal.unknown
        self._hits = 0
        self._drift[:] = 0.0
        self.unrenewed = False
        kept = _kept_singular_values(J, N)
        self._ref_sigma = float(kept.min()) if kept.size else 0.0
        self._ref_along = _norm2(J.dot(N))
        return DetectionEvent(snap.step, "detect", _frozen(N), self.name, _frozen(proposal.unknown))

    def gate(self, T: np.ndarray, E: np.ndarray) -> Proposal:
        """Split the candidate subspace T (n, c) into redundant (excited) and unknown parts.

        The unexcited subspace is spanned by the eigenvectors of E with less than
        ``min_excitation``; a direction of span(T) is redundant only if it is within
        ~6° of orthogonal to it (sine < 0.1), unknown otherwise.
        """
        w, V = np.linalg.eigh(E)
        unexcited = V[:, w < self.min_excitation]
        if unexcited.shape[1] == 0:
            return Proposal(T, T[:, :0])
        _, sv, Wt = np.linalg.svd(unexcited.T @ T, full_matrices=True)
        sines = np.zeros(T.shape[1])
        sines[: sv.size] = sv
        red = sines < 0.1
        return Proposal(T @ Wt[red].T, T @ Wt[~red].T)

    def propose(self, snap: EstimateSnapshot, spectrum: Spectrum) -> list[np.ndarray]:
        """Candidate subspaces (n, c), orthonormal, most directions first (extension point)."""
        raise NotImplementedError

    def needs_vectors(self, sig: np.ndarray) -> bool:
        """Whether a check of an unlatched, noise-free estimate with these singular
        values needs the singular vectors too (else one SVD without them)."""
        return True

    def still_small(self, snap: EstimateSnapshot, N: np.ndarray) -> bool:
        """Whether Ĵ N is small against every direction kept, unknown ones included.

        Directions with structurally zero gain (e.g. the unused joints of an
        m < n prior) are left out of the reference.
        """
        s_keep = _kept_singular_values(snap.J, N)
        if s_keep.size == 0:
            return True
        return _norm2(snap.J.dot(N)) < self._small_ratio * float(s_keep.min())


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
        gap: latch rank r when σ_{r+1}/σ_r < gap (σ of Ĵ, descending), in (0, 1).
            0.02 (docs/notes/estimation.md: why not 0.05).
        trigger_ratio: if set, wait until the pivots' max d / min d exceeds it
            once (the pivot trigger, docs/notes/paper-corrections.md) before
            looking at the gap.
        resolution: under sensor noise, a gap at r needs σ_{r+1} + z·u ≤
            resolution · σ_r (module doc), in (0, 1): the null directions are then
            known to within about resolution/z rad of tilt towards the kept ones.
        **kwargs: see :class:`Detector`.

    Raises:
        ConfigurationError: an option out of range.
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
        self.gap = positive("gap", gap)
        self.resolution = positive("resolution", resolution)
        if not self.resolution < 1.0:
            raise ConfigurationError(f"resolution must be in (0, 1), got {resolution!r}")
        self._small_ratio = self.gap
        if not self.gap < 1.0:
            raise ConfigurationError(f"gap must be in (0, 1), got {gap!r}")
        self.trigger_ratio = (
            None if trigger_ratio is None else positive("trigger_ratio", trigger_ratio)
        )
        self._triggered = trigger_ratio is None

    def needs_vectors(self, sig: np.ndarray) -> bool:
        sl = sig.tolist()  # the vectors only matter below a gap
        return any(sl[r] < self.gap * sl[r - 1] for r in range(1, len(sl)))

    def propose(self, snap: EstimateSnapshot, spectrum: Spectrum) -> list[np.ndarray]:
        """Every trailing subspace below a (significant) gap, most directions first.

        The caller takes the first whose excited part is small against all that is
        kept (unknown directions included): a weak but real σ next to a
        never-excited prior direction is not a rank boundary.
        """
        if not self._triggered:
            d = snap.pivots
            if float(d.max()) <= self.trigger_ratio * float(d.min()):  # type: ignore[operator]
                return []
            self._triggered = True
        sl = spectrum.values.tolist()
        Vt = spectrum.right_vectors
        if sl[0] <= 0.0 or Vt is None:  # Vt None: no gap (see needs_vectors)
            return []
        out: list[np.ndarray] = []
        for r in range(1, len(sl)):
            if sl[r] < self.gap * sl[r - 1] and (
                not snap.noisy
                or self._significant(snap, sl[r], sl[r - 1], Vt[r:].T, Vt[r - 1 : r].T)
            ):
                out.append(Vt[r:].T)
        return out

    def _significant(
        self, snap: EstimateSnapshot, small: float, kept: float, T: np.ndarray, v: np.ndarray
    ) -> bool:
        """Whether ‖Ĵ T‖ = ``small`` is a gap below the kept singular value ``kept``
        (v its direction): the ratio test, and under noise the confidence tests."""
        if not small < self.gap * kept:
            return False
        if not snap.noisy:
            return True
        z = self.confidence
        return small + z * snap.uncertainty(T) <= self.resolution * kept and (
            kept >= 2.0 * z * snap.uncertainty(v)
        )

    def still_small(self, snap: EstimateSnapshot, N: np.ndarray) -> bool:
        s_keep = _kept_singular_values(snap.J, N)
        if s_keep.size == 0:
            return True
        along = _norm2(snap.J.dot(N))
        small = along < self._small_ratio * float(s_keep.min())
        if not snap.noisy:
            return small
        return small and (
            along + self.confidence * snap.uncertainty(N) <= self.resolution * float(s_keep.min())
        )


class PivotDetector(Detector):
    """The paper's detector, corrected: collapsed information pivots 1/d_j, directions u_j.

    Args:
        ratio: flag when the wound-up pivots exceed the others by this factor
            (largest ratio between consecutive sorted d's).
        **kwargs: see :class:`Detector`. ``track`` defaults to False: the
            direction stays the flagged u_j, as in the paper.

    Raises:
        ConfigurationError: an option out of range.
    """

    name = "pivot"
    check_small = False

    def __init__(self, ratio: float = 1e3, **kwargs: Any):
        kwargs.setdefault("track", False)
        super().__init__(**kwargs)
        self.ratio = positive("ratio", ratio)

    def needs_vectors(self, sig: np.ndarray) -> bool:
        return False  # the candidates come from the pivots and U

    def propose(self, snap: EstimateSnapshot, spectrum: Spectrum) -> list[np.ndarray]:
        """The orthonormalised columns u_j of the wound-up pivots, if they stand out."""
        d = snap.pivots
        order = np.argsort(d)[::-1]  # most wound-up first
        ds = d[order]
        steps = ds[:-1] / ds[1:]
        i = int(np.argmax(steps))
        if steps[i] <= self.ratio:
            return []
        Q, _ = np.linalg.qr(snap.U[:, order[: i + 1]])
        return [Q]


DetectorName = Literal["gap", "pivot"]
DETECTORS: dict[str, type[Detector]] = {"gap": GapDetector, "pivot": PivotDetector}


def make_detector(spec: str | Detector, **options: Any) -> Detector:
    """A detector from its name (``"gap"``, ``"pivot"``) and options, or the object itself.

    Raises:
        ConfigurationError: unknown name or option, or options with an object.
    """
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
