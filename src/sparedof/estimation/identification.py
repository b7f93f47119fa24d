"""Robust screening of an identification phase: one fit of where each point is.

An adaptive servo without a prior identifies its Jacobian by small exploratory motions
about one configuration while its target holds still (``CertifiedEstimator``'s
identification). There a one-step test cannot tell a wrong point from a good one: the
prediction is Ĵ Δθ with Ĵ = 0 at first, so a good point's residual is the whole step
J Δθ (on the Panda ~50–150 px per step at a_max = 0.03 rad per joint), the size of a
tracker's glitch. Measured on the Panda swap-in at 40 % outliers of 300 px, the
one-step gate let 37 wrong points through in the first second, Ĵ reached 7× the
truth's error, and the run tracked at 22–45 px for the rest of it.

About one configuration every frame of the phase obeys one affine model per point,

    x_p(t) ≈ c_p + J_p (θ(t) − θ(0)),

so each frame can be tested against a fit of all the others, not only against the
frame before. The first verdicts wait for ``min_frames`` frames (6 n + 8, the
identification's own length: at 24 frames and 8 parameters, 4 of 24 wrong points
passed). :class:`IdentificationScreen` keeps the phase's frames and fits that
model per point by least trimmed squares (concentration steps from the least-squares
fit: refit on the h best frames until the set is stable, h half the frames). A frame
is an inlier when its residual passes the χ² gate ``gate · (floor² + ŝ²)``, ŝ² the
trimmed residuals' scale (their lower quartile over the χ²_d lower quartile, as
:class:`~sparedof.estimation.robust.OutlierGate`'s).

What it assumes: the wrong positions are not an affine function of the exploration
(a tracker's mismatch or reflection is not; a marker rigidly on another link would
be). The least-squares start has no breakdown guarantee; with wrong positions
uncorrelated with the joints it is their mean, and the trimming separates them when
they are a few times the good points' spread (tests/test_identification_screen.py:
40 % of the frames wrong, at 300 px and anywhere in the image).

Pure numpy. The servo (``sparedof.tasks.adaptive_servo``) feeds its estimator as
usual; from :attr:`IdentificationScreen.ready` on, once a verdict finds a point the
estimator was fed wrong, it puts the estimator back to its state before the phase and
replays the phase on the verdicts, which then judge the rest of it.
"""

from __future__ import annotations

import numpy as np

from sparedof.checks import positive
from sparedof.errors import ShapeError
from sparedof.estimation.robust import GATE_2DOF, QUANTILE, chi2_quantile

__all__ = ["IdentificationScreen", "trimmed_affine_fit"]

#: Concentration steps at most per fit (they converge in 2–4 from least squares).
MAX_STEPS = 20


def trimmed_affine_fit(
    A: np.ndarray, Y: np.ndarray, keep: np.ndarray | None = None, floor2: float = 0.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Least trimmed squares of Y ≈ A B by concentration steps.

    Args:
        A: (F, p) regressors (a column of ones for the offset), F > p.
        Y: (F, d) observations.
        keep: (F,) bool, the frames to start from (default: all, least squares).
        floor2: squared residuals at or below this are never trimmed. Noise-free, every
            residual is round-off: trimming to the h smallest would keep an arbitrary
            half, which need not excite every joint.

    Returns:
        (B (p, d), r2 (F,) squared residual norms |Y_f − A_f B|², keep (F,) bool: the
        frames of the final fit: the h = max(⌈F / 2⌉, p + 2) best, and every one at or
        below ``floor2``; half the frames may be wrong).
    """
    F, p = A.shape
    h = min(F, max((F + 1) // 2, p + 2))
    keep = np.ones(F, dtype=bool) if keep is None else keep.copy()
    B = np.zeros((p, Y.shape[1]))
    r2 = np.zeros(F)
    for _ in range(MAX_STEPS):
        B = np.linalg.lstsq(A[keep], Y[keep], rcond=None)[0]
        r2 = ((Y - A @ B) ** 2).sum(axis=1)
        new = r2 <= max(float(np.partition(r2, h - 1)[h - 1]), floor2)
        if np.array_equal(new, keep):
            break
        keep = new
    return B, r2, keep


class IdentificationScreen:
    """The frames of an identification phase, screened by a trimmed affine fit per point.

    Args:
        points: P tracked points.
        dim: d values per point (2 for a pixel).
        n: joints.
        gate: χ²_d threshold on |r|² / (floor² + ŝ²) (default the outlier gate's 10⁻⁶).
        floor_px: the scale never goes below this, px (default 1.0, as the gate's).
        min_frames: frames before the first verdict (default 3 (n + 1): the trimmed
            fit keeps half of them, half again as many as the affine model has
            parameters per coordinate).

    Attributes:
        rejected: (P,) int, frames each point was found wrong in (each frame counted
            once, at its first verdict).
    """

    def __init__(
        self,
        points: int,
        dim: int,
        n: int,
        *,
        gate: float = GATE_2DOF,
        floor_px: float = 1.0,
        min_frames: int | None = None,
    ) -> None:
        self.points = positive("points", points, integer=True)
        self.dim = positive("dim", dim, integer=True)
        self.n = positive("n", n, integer=True)
        self.gate = positive("gate", gate)
        self.floor2 = positive("floor_px", floor_px) ** 2
        frames = 6 * self.n + 8 if min_frames is None else min_frames
        self.min_frames = positive("min_frames", frames, integer=True)
        self._chi_q = chi2_quantile(self.dim, QUANTILE)
        self._q: list[np.ndarray] = []
        self._x: list[np.ndarray] = []
        self._present: list[np.ndarray] = []
        self._keep: list[np.ndarray | None] = [None] * self.points
        self.rejected = np.zeros(self.points, dtype=int)
        self._decided = 0  # frames that have had a verdict

    @property
    def frames(self) -> int:
        """Frames added so far."""
        return len(self._q)

    @property
    def ready(self) -> bool:
        """Whether enough frames are in for a verdict (``min_frames``)."""
        return len(self._q) >= self.min_frames

    def add(self, q: np.ndarray, x: np.ndarray, present: np.ndarray) -> None:
        """One frame: joints (n,), rad | m; features (P·d,), px; (P,) bool, the points
        with a value.

        Raises:
            ShapeError: the shapes are not (n,), (P·d,), (P,).
        """
        P, d = self.points, self.dim
        q, x, present = np.asarray(q, float), np.asarray(x, float), np.asarray(present, bool)
        if q.shape != (self.n,) or x.shape != (P * d,) or present.shape != (P,):
            raise ShapeError("identification frame", f"({self.n},), ({P * d},), ({P},)", x.shape)
        self._q.append(q.copy())
        self._x.append(x.copy())
        self._present.append(present.copy())

    def verdicts(self) -> np.ndarray:
        """(F, P) bool: each frame's points that fit the phase's model (False where a
        point had no value, or has too few frames for a fit). Every call refits."""
        F, P, d = len(self._q), self.points, self.dim
        out = np.zeros((F, P), dtype=bool)
        if F == 0:
            return out
        Q = np.array(self._q)
        A = np.hstack([np.ones((F, 1)), Q - Q[0]])
        X = np.array(self._x).reshape(F, P, d)
        present = np.array(self._present)
        for p in range(P):
            rows = np.flatnonzero(present[:, p])
            if rows.size < self.min_frames // 2 + A.shape[1]:
                continue  # too few frames of this point for a trimmed fit
            start = self._keep[p]
            keep0 = None
            if start is not None and start.size <= rows.size:
                keep0 = np.concatenate([start, np.ones(rows.size - start.size, dtype=bool)])
            floor2 = self.gate * self.floor2
            _, r2, keep = trimmed_affine_fit(A[rows], X[rows, p], keep0, floor2)
            self._keep[p] = keep
            scale2 = float(np.quantile(r2[keep], QUANTILE)) / self._chi_q
            out[rows, p] = r2 <= self.gate * (self.floor2 + scale2)
        new = slice(self._decided, F)
        self.rejected += (present[new] & ~out[new]).sum(axis=0)
        self._decided = F
        return out
