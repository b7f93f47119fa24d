"""Outlier gate of a tracked point's prediction residual: a χ² test with a robust scale.

A tracker sometimes reports a wrong point (a mismatch, a reflection). The adaptive
servo predicts each point from where it last trusted it, x̂ = x_a + Ĵ (θ − θ_a), and
hands the residuals r = x − x̂ (one d-vector per point) to :class:`OutlierGate`,
with the joint motion |θ − θ_a| (rad) each prediction spans. A point passes when

    |r|² ≤ min(gate · (floor² + ŝ² |θ − θ_a|²),
               DOMINANCE · gate · floor² + slope_gate · ŝ² |θ − θ_a|²).

A residual is the estimate's error times the motion (plus the sensor's noise), so
its scale is a slope, ŝ (px/rad): the lower quartile of |r|² / |Δθ|² over the last
``window`` frames of every point tested one step after its anchor (accepted or
not, so that a lasting change of every residual raises it), divided by the lower
quartile of a χ²_d. Measured on the paper's wrong prior, the residuals
grow tenfold in 15 frames while the slope stays put (docs/notes/trackers.md).  A
lower quartile breaks down only when three quarters of its samples are outliers: a
point can be wrong in 40 % of the frames and the scale stays that of the good ones. ``floor`` is the
residual no tracker can be blamed for (sub-pixel jitter, noise).

A good frame fails the first form once in 10⁶ (``gate``). Where the slope part is
more than ``DOMINANCE`` times the floor's (in |r|²), the residual is the estimate's
own error, not the sensor's: Ĵ is still converging (the first second of a run, a
prior far off), and there the second form tests it at p = 10⁻² (``slope_gate``).
A good frame held back then costs one frame (the servo bridges it); a wrong one let
through corrupts Ĵ, which widens ŝ and lets the next wrong ones through. Near the
floor (sensor noise, a converged Ĵ) the first form holds: the tighter level there
would lock out the points of a noisy estimate's worst rows, the ones that need the
data (measured: docs/notes/trackers.md, "Two levels").

A rejected point is neither control error nor estimator data: one bad frame moves
neither Ĵ nor P nor the detector, and a burst (several bad frames in a row on one
point) is rejected frame after frame, since each is tested against the last trusted
value. Two rules keep a true change from being locked out:

- re-anchoring: a point rejected ``reanchor`` frames in a row whose consecutive
  measurements agree with each other (each one-step residual passes) is accepted
  again (a point that jumped for real, or came back after an occlusion with a
  prediction gone stale). Random wrong positions never agree with each other;
- escalation: when every point tested in a frame fails, the prediction is what is
  wrong (the plant changed: a joint fault; a motion the estimate has not seen), so
  the gate on |r|² grows by ``ESCALATION`` for the next frame (2× in px), up to
  ``ESCALATION**ESCALATION_CAP``, and goes back to 1 at the first frame that passes.

Pure numpy. The first frame of a point (no anchor) is accepted untested.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from sparedof.checks import positive
from sparedof.errors import ConfigurationError, ShapeError

__all__ = ["DOMINANCE", "GATE_2DOF", "SLOPE_GATE_2DOF", "OutlierGate", "chi2_quantile"]

#: χ²₂ quantile at p = 1 − 10⁻⁶ (−2 ln 1e-6): a good 2-D residual fails once in 10⁶ frames.
GATE_2DOF = 27.63
#: χ²₂ quantile at p = 1 − 10⁻² (−2 ln 1e-2): the level of the slope (estimate error) part.
SLOPE_GATE_2DOF = 9.21
#: The slope part is tested at ``slope_gate`` only beyond this many times the floor's
#: allowance (in |r|²): ŝ |θ − θ_a| above ~3.7 floors at the default levels.
DOMINANCE = 10.0
#: The scale is this quantile of the window's samples over the same quantile of a χ²_d:
#: it breaks down only when more than 1 − QUANTILE (75 %) of the samples are bad. An
#: accepted outlier spoils two samples (its own and the next one's anchor), so at 40 %
#: outliers up to ~64 % of them are bad: a median would not do.
QUANTILE = 0.25
#: The quantile of the scale is refreshed every this many frames (and on every frame
#: while the window holds fewer than 4 frames' samples).
REFRESH = 4
#: A step with less joint motion than this (rad) does not feed the slope scale.
MIN_MOTION = 1e-6
#: Escalation multiplies the gate (on |r|²) by this per frame in which every point failed.
ESCALATION = 4.0
#: ... at most this many times in a row.
ESCALATION_CAP = 10


def _normal_quantile(p: float) -> float:
    """Φ⁻¹(p), by bisection of erf (to ~1e-15)."""
    lo, hi = -40.0, 40.0
    for _ in range(120):
        z = 0.5 * (lo + hi)
        lo, hi = (z, hi) if 0.5 * (1.0 + math.erf(z / math.sqrt(2.0))) < p else (lo, z)
    return 0.5 * (lo + hi)


def chi2_quantile(d: int, p: float) -> float:
    """The p-quantile of a χ² with d degrees of freedom: exact for d = 1 (Φ⁻¹((1 + p)/2)²)
    and d = 2 (−2 ln(1 − p)); Wilson–Hilferty otherwise (a few % at the centre)."""
    if d == 1:
        return _normal_quantile(0.5 * (1.0 + p)) ** 2
    if d == 2:
        return -2.0 * math.log(1.0 - p)
    a = 2.0 / (9.0 * d)
    return d * (1.0 - a + _normal_quantile(p) * math.sqrt(a)) ** 3


class OutlierGate:
    """χ² gate with a median scale over P tracked points of dimension d.

    Args:
        points: P, the number of points.
        dim: d, values per point (2 for a pixel).
        window: frames in the robust scale (default 32).
        gate: χ²_d threshold on |r|² / (floor² + ŝ² |θ − θ_a|²) (default
            :data:`GATE_2DOF`).
        slope_gate: χ²_d threshold on the slope's part where it dominates
            (module doc; default :data:`SLOPE_GATE_2DOF`).
        floor_px: the scale never goes below this, px (default 1.0: a tracker's
            sub-pixel jitter is no outlier, and noise-free residuals of 10⁻³ px must
            not make a 2 px wobble one).
        reanchor: consecutive self-consistent rejected frames after which a point is
            accepted again (default 2).

    Attributes:
        rejected: (P,) int, frames in which each point was rejected so far.
        reanchored: (P,) int, times each point was re-anchored.
        escalated: frames in which every tested point failed (the gate grew).

    Raises:
        ConfigurationError: a non-positive size or threshold.
    """

    def __init__(
        self,
        points: int,
        dim: int = 2,
        *,
        window: int = 32,
        gate: float = GATE_2DOF,
        slope_gate: float = SLOPE_GATE_2DOF,
        floor_px: float = 1.0,
        reanchor: int = 2,
    ) -> None:
        self.points = positive("points", points, integer=True)
        self.dim = positive("dim", dim, integer=True)
        window = positive("window", window, integer=True)
        self.gate = positive("gate", gate)
        self.slope_gate = positive("slope_gate", slope_gate)
        self.floor2 = positive("floor_px", floor_px) ** 2
        self.reanchor = positive("reanchor", reanchor, integer=True)
        if self.reanchor < 2:
            raise ConfigurationError(f"reanchor must be >= 2 frames, got {reanchor!r}")
        self._ring = np.zeros(window * self.points)
        self._next = 0
        self._fill = 0
        self._slope2: float | None = None
        self._frames = 0
        self._chi_q = chi2_quantile(self.dim, QUANTILE)
        self._inflate = 1.0
        self._consistent = np.zeros(self.points, dtype=int)
        self._pending = False  # some point is counting consistent frames
        self.rejected = np.zeros(self.points, dtype=int)
        self.reanchored = np.zeros(self.points, dtype=int)
        self.escalated = 0

    @property
    def slope2(self) -> float:
        """ŝ², (px/rad)²: the robust variance per unit motion of a one-step residual
        (NaN before any; refreshed every ``REFRESH`` frames)."""
        if self._slope2 is None:
            k = self._fill
            if k == 0:
                return math.nan
            i = int(QUANTILE * (k - 1))
            low = float(np.partition(self._ring[:k], i)[i])
            self._slope2 = low / self._chi_q
        return self._slope2

    def all_pass(self, residual: list[float], step_motion: float) -> bool:
        """The usual frame, on plain floats: every point present and anchored at the
        previous frame (``residual``: the P·d one-step residuals, px; ``step_motion``:
        |Δθ|, rad). True: every point passes, and the frame is recorded as
        :meth:`screen` would. False: nothing was recorded; call :meth:`screen`."""
        slope2 = self.slope2
        if self._inflate != 1.0 or self._pending or not math.isfinite(slope2):
            return False
        mm = step_motion * step_motion
        limit = self._limit(slope2, mm)
        d = self.dim
        r2 = [sum(v * v for v in residual[i : i + d]) for i in range(0, len(residual), d)]
        if not all(v <= limit for v in r2):  # (NaN fails too)
            return False
        if step_motion > MIN_MOTION:
            self._remember(np.array(r2) * (1.0 / mm))
        return True

    def screen(
        self,
        residual: np.ndarray,
        motion: np.ndarray,
        fresh: np.ndarray,
        step: np.ndarray,
        step_motion: float,
    ) -> np.ndarray:
        """Which points to trust this frame.

        Args:
            residual: (P, d) x − x̂ against each point's anchor, px; a NaN row: no
                test (no data now, or no anchor yet).
            motion: (P,) |θ − θ_a|, the joint motion since each anchor, rad.
            fresh: (P,) bool, the anchor is the previous frame (the residual is a
                one-step one: it feeds the scale).
            step: (P, d) one-step residual against the previous frame's measurement
                (trusted or not), px; NaN rows where there is none. Feeds re-anchoring.
            step_motion: |Δθ| of the last step, rad.

        Returns:
            (P,) bool: True for a point that passes (rows with NaN residual: False;
            the caller decides about a point without an anchor).

        Raises:
            ShapeError: the arrays are not (P, d), (P,), (P,), (P, d).
        """
        P, d = self.points, self.dim
        r, s = np.asarray(residual, dtype=float), np.asarray(step, dtype=float)
        mo = np.asarray(motion, dtype=float)
        if r.shape != (P, d) or s.shape != (P, d) or mo.shape != (P,) or np.shape(fresh) != (P,):
            raise ShapeError("gate inputs", f"({P}, {d}), ({P},), ({P},), ({P}, {d})", r.shape)
        r2 = (r * r).sum(axis=1)
        tested = np.isfinite(r2)
        one_step = tested & np.asarray(fresh, dtype=bool)
        if step_motion > MIN_MOTION:
            self._remember(r2[one_step] * (1.0 / (step_motion * step_motion)))
        slope2 = self.slope2
        if not math.isfinite(slope2):  # no scale yet (no motion so far): no test
            self._consistent[:] = 0
            self._pending = False
            return tested
        inflate = self._inflate
        passed = tested & (r2 <= inflate * self._limit(slope2, mo * mo))
        failed = tested & ~passed
        if not failed.any():
            self._consistent[:] = 0
            self._pending = False
            self._inflate = 1.0
            return passed
        s2 = (s * s).sum(axis=1)
        limit = inflate * self._limit(slope2, step_motion * step_motion)
        agree = failed & np.isfinite(s2) & (s2 <= limit)
        self._consistent = np.where(agree, self._consistent + 1, 0)
        back = self._consistent >= self.reanchor
        if back.any():
            passed |= back
            failed &= ~back
            self.reanchored += back
            self._consistent[back] = 0
        if tested.any() and not passed.any():
            self.escalated += 1
            self._inflate = min(self._inflate * ESCALATION, ESCALATION**ESCALATION_CAP)
        elif passed.any():
            self._inflate = 1.0
        self.rejected += failed
        self._pending = bool(self._consistent.any())
        return passed

    def learn_scale(self, residual: np.ndarray, step_motion: float) -> None:
        """Feed the scale with one-step residuals another screen trusted (the servo's
        identification phase, ``sparedof.estimation.identification``), so that the gate
        has a scale when it takes over; nothing is tested or counted.

        Args:
            residual: (k, d) one-step residuals x − x_prev − Ĵ Δθ of trusted points, px.
            step_motion: |Δθ| of the step, rad.
        """
        r = np.asarray(residual, dtype=float).reshape(-1, self.dim)
        r2 = (r * r).sum(axis=1)
        r2 = r2[np.isfinite(r2)]
        if step_motion > MIN_MOTION and r2.size:
            self._remember(r2 * (1.0 / (step_motion * step_motion)))

    def _limit(self, slope2: float, motion2: Any) -> Any:
        """The allowance on |r|² for joint motions² ``motion2`` (rad², float or array)."""
        floor = self.gate * self.floor2
        return np.minimum(
            floor + self.gate * slope2 * motion2,
            DOMINANCE * floor + self.slope_gate * slope2 * motion2,
        )

    def _remember(self, z: np.ndarray) -> None:
        n = z.size
        if n == 0:
            return
        ring = self._ring
        i = self._next
        if i + n <= ring.size:
            ring[i : i + n] = z
        else:
            idx = (i + np.arange(n)) % ring.size
            ring[idx] = z
        self._next = (i + n) % ring.size
        self._fill = min(self._fill + n, ring.size)
        self._frames += 1
        if self._fill < 4 * self.points or not self._frames % REFRESH:
            self._slope2 = None
