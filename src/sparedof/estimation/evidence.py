"""Evidence for a redundancy: a least-squares fit of recent (Δθ, Δx) pairs (numpy only).

A direction is spared only when the data show that moving along it changes the task
by less than a resolution (docs/notes/discovery.md). This module makes that
statement from a window of recent pairs, with its own memory (not the control
estimator's ρ):

- :func:`fit_window` regresses the increments Δx_i on Δθ_i over the window,
  Ĵ_W = (Σ Δx Δθᵀ)(Σ Δθ Δθᵀ)⁻¹, and gives the standard error of Ĵ_W T for any
  orthonormal T (n, k). The measurement noise of x enters the increments twice
  (Δx_i = J Δθ_i + ν_i − ν_{i−1}), so the covariance of a row of Ĵ_W is the
  sandwich σ² S⁻¹ G S⁻¹, G = Hᵀ Ω H with Ω the tridiagonal (2, −1) of consecutive
  increments; and, because the plant's J drifts along the window and the estimate
  may not fit it, also s² S⁻¹ with s² the robust scale of the window's own residuals
  (white-noise form). The larger of the two is used: the first is right for pure
  sensor noise, the second covers model error (drift, nonlinearity) that does not
  repeat from step to step. σ² = s² / 2 (an increment carries two measurements).
- :func:`certify` tests the k trailing right singular vectors N of Ĵ_W: the upper
  confidence bound of ‖J N‖₂ ≤ ‖J N‖_F is the noncentral-χ² bound of the m k entries
  of Ĵ_W N, each with standard deviation ≤ se(N) (``estimation.noncentral``: about
  5 se for pure noise at m k = 8, z = 3, where the triangle inequality
  ‖Ĵ_W N‖ + (√m + √k + z) se gives about 10 se), and it must be below the *threshold*
  min(resolution · lb(σ₁), tilt · lb(σ_r)), lb the lower confidence bounds of the
  largest and the weakest kept singular value, to first order: σ_j − z·se(v_j)
  (σ_j(Ĵ) − σ_j(J) ≈ u_jᵀ E v_j). And, to detect, not significantly nonzero (its
  lower confidence bound 0): a weak real direction is kept however small.
  The first term decides the count
  (a real direction down to ``resolution`` of σ₁ is never spared); the second the
  direction (N within asin(tilt) of the true null space, towards the weakest kept
  direction, less towards the others).

Unknown is not redundant: a direction the window never moved has S⁻¹ huge along it,
so its bound is huge and it is never certified; the verdict says so
(``"insufficient excitation"``) and names what motion would settle it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sparedof.errors import ConfigurationError, ShapeError
from sparedof.estimation.noncentral import norm_lower_bound, norm_upper_bound

#: Directions whose window excitation is below this fraction of the largest are
#: treated as not excited (their estimate is set to 0 and their variance is huge). At
#: 1e-10 a joint held on its limit for a window (1e-8 relative) got 2.3e6 px/rad from
#: 0.3 px of misfit, and that σ₁ made the count threshold certify 5 of 6 directions.
EXCITED_RTOL = 1e-6

#: Default horizon of a statement, pairs (twice the default check interval).
HORIZON = 10.0

REASONS = (
    "certified",
    "insufficient excitation",
    "candidate moves the task",
    "kept directions not resolved",
    "not resolved yet",
    "weak real direction",
)


@dataclass(frozen=True)
class WindowFit:
    """The least-squares fit of one window of (Δθ, Δx) pairs.

    Attributes:
        J: (m, n) estimate Ĵ_W, task units per rad (px/rad).
        singular_values: (n,) of Ĵ_W, descending (zeros beyond min(m, n)).
        V: (n, n) right singular vectors of Ĵ_W, columns in the same order.
        noise: σ̂, the robust scale of the measurement noise, task units (px).
        samples: pairs in the window.
        cov_sandwich: (n, n) S⁻¹ G S⁻¹ (per unit σ², rad⁻²).
        cov_white: (n, n) S⁻¹ (per unit variance of an increment, rad⁻²).
        residual_var: s², the robust variance of the residual increments, px².
        drift: whether J was fitted as drifting along the window (J is J_end).
        change: (m, n) J′, the change of J fitted over the window (drift only), px/rad.
        cov_change: (sandwich, white) covariances of a row of J′, as for J.
    """

    J: np.ndarray
    singular_values: np.ndarray
    V: np.ndarray
    noise: float
    samples: int
    cov_sandwich: np.ndarray
    cov_white: np.ndarray
    residual_var: float
    drift: bool = False
    change: np.ndarray | None = None
    cov_change: tuple[np.ndarray, np.ndarray] | None = None

    @property
    def shape(self) -> tuple[int, int]:
        """(m, n)."""
        return self.J.shape[0], self.J.shape[1]

    def standard_error(self, T: np.ndarray) -> float:
        """se(T): the standard deviation scale of the error of Ĵ_W T, px/rad.

        √max(σ̂² λ_max(Tᵀ S⁻¹GS⁻¹ T), s² λ_max(Tᵀ S⁻¹ T)) for an (n, k) orthonormal T.
        """
        if T.shape[1] == 0:
            return 0.0
        a = float(np.linalg.eigvalsh(T.T @ self.cov_sandwich @ T)[-1]) * self.noise**2
        b = float(np.linalg.eigvalsh(T.T @ self.cov_white @ T)[-1]) * self.residual_var
        return math.sqrt(max(a, b, 0.0))

    def moved(self, T: np.ndarray, confidence: float) -> float:
        """The significant change of J T along the window, px/rad: ‖J′ T‖ less its
        confidence margin (0 for a constant fit, or when J′ T is within its noise)."""
        if self.change is None or self.cov_change is None or T.shape[1] == 0:
            return 0.0
        sw, wh = self.cov_change
        a = float(np.linalg.eigvalsh(T.T @ sw @ T)[-1]) * self.noise**2
        b = float(np.linalg.eigvalsh(T.T @ wh @ T)[-1]) * self.residual_var
        se = math.sqrt(max(a, b, 0.0))
        return max(_norm2(self.change @ T) - self.margin(T.shape[1], confidence) * se, 0.0)

    def margin(self, k: int, confidence: float) -> float:
        """c = √m + √k + z, the multiple of se that bounds the error of an (m, k) block."""
        return math.sqrt(self.shape[0]) + math.sqrt(k) + confidence


@dataclass(frozen=True)
class Verdict:
    """The test of k candidate directions on one window.

    Attributes:
        k: number of candidate directions (the k trailing right singular vectors).
        certified: the data show ‖J N‖ below the threshold at the stated confidence.
        reason: one of REASONS.
        directions: (n, k) the candidate N.
        upper: upper confidence bound of ‖J N‖₂, px/rad.
        lower: lower confidence bound of ‖J N‖₂ (0 if not positive), px/rad.
        threshold: what ``upper`` must stay below, px/rad.
        estimate: ‖Ĵ_W N‖₂, px/rad.
        standard_error: se(N), px/rad.
    """

    k: int
    certified: bool
    reason: str
    directions: np.ndarray
    upper: float
    lower: float
    threshold: float
    estimate: float
    standard_error: float


def _robust_variance(R: np.ndarray) -> float:
    """Mean variance per coordinate of the rows of R (W, m), from their median squared norm."""
    m = R.shape[1]
    q = np.einsum("ij,ij->i", R, R) / m
    med = float(np.median(q))
    # the median of a χ²_m / m sample, corrected to its mean (Wilson–Hilferty)
    return med / (1.0 - 2.0 / (9.0 * m)) ** 3


def fit_window(H: np.ndarray, Y: np.ndarray, drift: bool = False) -> WindowFit:
    """Fit Ĵ_W to consecutive pairs (rows of H: Δθ_i, rad; rows of Y: Δx_i, px).

    With ``drift``, J may change linearly along the window, J_i = J_end + τ_i J′
    (τ_i from −1 at the oldest pair to 0 at the newest): the fit's J is J_end, the
    plant at the newest pair, and its covariance that of J_end (the J′ part is
    profiled out). This follows a plant whose null space turns (a lower task moving
    along it) at the price of a larger variance.

    Raises:
        ShapeError: H is not (W, n) and Y (W, m) with W > n (2 n with ``drift``).
    """
    H = np.asarray(H, dtype=float)
    Y = np.asarray(Y, dtype=float)
    if H.ndim != 2 or Y.ndim != 2 or H.shape[0] != Y.shape[0]:
        raise ShapeError("H, Y", "(W, n) and (W, m)", (H.shape, Y.shape))
    W, n = H.shape
    X = H
    if drift:
        tau = np.linspace(-1.0, 0.0, W)[:, None]
        X = np.hstack([H, tau * H])
    p = X.shape[1]
    if H.shape[0] <= p:
        raise ShapeError("H", f"(W, {n}) with W > {p} pairs", H.shape)
    S = X.T @ X
    lam, Q = np.linalg.eigh(S)
    top = float(lam[-1]) if lam.size else 0.0
    excited = lam > EXCITED_RTOL * top if top > 0.0 else np.zeros(p, dtype=bool)
    inv = np.where(excited, 1.0 / np.where(excited, lam, 1.0), 0.0)
    # not excited: no estimate, a variance that no threshold passes
    huge = 1e30 / top if top > 1e-30 else 1e60  # finite: 0 · huge must stay 0
    Sinv = (Q * inv) @ Q.T
    Sinv_cov = (Q * np.where(excited, inv, huge)) @ Q.T
    B = (Y.T @ X) @ Sinv
    D = np.diff(X, axis=0)
    G = D.T @ D + np.outer(X[0], X[0]) + np.outer(X[-1], X[-1])
    full = Sinv_cov @ G @ Sinv_cov
    sandwich = full[:n, :n]
    R = Y - X @ B.T
    dof = W / max(W - int(excited.sum()), 1)
    # the robust scale of the whole window, or the plain one of its newest quarter if
    # larger: a plant that has just started to change (a lower task moving along the
    # null space) shows as model error at the end, which a median would ignore
    tail = R[-max(W // 4, 4) :]
    s2 = max(_robust_variance(R), float(np.mean(tail * tail))) * dof
    # a floor at rounding level: an exact fit (a linear plant, no noise) must not make a
    # never-excited direction look known (its huge S⁻¹ times a zero scale)
    s2 = max(s2, (1e-12 * max(1.0, float(np.abs(Y).max(initial=0.0)))) ** 2)
    J = B[:, :n]
    white = Sinv_cov[:n, :n]
    _, sv, Vt = np.linalg.svd(J, full_matrices=True)
    sig = np.zeros(n)
    sig[: sv.size] = sv
    return WindowFit(
        J=J,
        singular_values=sig,
        V=Vt.T,
        noise=math.sqrt(max(s2, 0.0) / 2.0),
        samples=W,
        cov_sandwich=0.5 * (sandwich + sandwich.T),
        cov_white=0.5 * (white + white.T),
        residual_var=s2,
        drift=drift,
        change=B[:, n:] if drift else None,
        cov_change=(full[n:, n:], Sinv_cov[n:, n:]) if drift else None,
    )


def certify(
    fit: WindowFit,
    k: int,
    *,
    resolution: float,
    tilt: float,
    confidence: float,
    directions: np.ndarray | None = None,
    horizon: float = HORIZON,
    guard_weak: bool = True,
) -> Verdict:
    """Test whether the k trailing directions of ``fit`` (or ``directions``) are redundant.

    Args:
        fit: a :func:`fit_window` result.
        k: number of candidate directions, 1 <= k < n.
        resolution: a direction is redundant when ‖J v‖ < resolution · σ₁ (count).
        tilt: and ‖J N‖ < tilt · σ_r, σ_r the weakest kept (direction accuracy).
        confidence: z of the bound (module doc).
        directions: (n, k) orthonormal candidates instead of the trailing vectors.
        guard_weak: also refuse candidates whose effect is significantly nonzero
            (lower bound > 0), however small: a weak real direction near a singular
            pose (robots/zoo/narrow7: σ = 1606, 208, 5.4 px/rad, the 5.4 one spared
            as a 5th direction without it). Detections use it; renewals of a latched
            span do not (its effect is never exactly 0 on a nonlinear plant).
        horizon: pairs ahead the statement must hold (the plant's significant change
            along the window, at its rate, for this many pairs is added).

    Raises:
        ConfigurationError: k out of range.
    """
    n = fit.shape[1]
    if not 1 <= k < n:
        raise ConfigurationError(f"k must be in [1, {n - 1}], got {k!r}")
    N = fit.V[:, n - k :] if directions is None else directions
    R = fit.V[:, : n - k]
    JN = fit.J @ N
    est = _norm2(JN)
    se = fit.standard_error(N)
    c = fit.margin(k, confidence)
    # a plant that changed along the window goes on changing until the statement is
    # renewed: the change of J N at the rate seen over the window, for ``horizon``
    # pairs, is added to the bound
    moved = fit.moved(N, confidence) * min(1.0, horizon / fit.samples)
    # ‖J N‖₂ ≤ ‖J N‖_F, bounded from ‖Ĵ N‖_F by the noncentral χ² of its m k entries
    # (each of standard deviation ≤ se); ‖J N‖₂ ≥ ‖J N‖_F / √k and ≥ ‖Ĵ N‖₂ − c se
    dof = fit.shape[0] * k
    frob = float(np.linalg.norm(JN))
    upper = moved + norm_upper_bound(frob, se, dof, confidence)
    lower_f = norm_lower_bound(frob, se, dof, confidence) / math.sqrt(k)
    lower = max(max(est - c * se, lower_f) - moved, 0.0)
    # first order, σ_j(Ĵ) − σ_j(J) ≈ u_jᵀ E v_j: one direction's standard error
    s1 = fit.singular_values[0] - confidence * fit.standard_error(fit.V[:, :1])
    vr = R[:, n - k - 1 :]
    sr = fit.singular_values[n - k - 1] - confidence * fit.standard_error(vr)
    threshold = max(min(resolution * s1, tilt * sr), 0.0)
    if threshold <= 0.0:
        reason = "kept directions not resolved"
    elif upper < threshold and guard_weak and lower > 0.0:
        reason = "weak real direction"
    elif upper < threshold:
        reason = "certified"
    elif lower > threshold:
        reason = "candidate moves the task"
    elif norm_upper_bound(0.0, se, dof, confidence) >= threshold:
        reason = "insufficient excitation"  # not even Ĵ N = 0 would certify
    else:
        reason = "not resolved yet"
    return Verdict(
        k=k,
        certified=reason == "certified",
        reason=reason,
        directions=N,
        upper=upper,
        lower=lower,
        threshold=threshold,
        estimate=est,
        standard_error=se,
    )


def _norm2(M: np.ndarray) -> float:
    if M.shape[1] == 1:
        return float(np.linalg.norm(M[:, 0]))
    return float(np.linalg.norm(M, 2))


def null_bound_constant(m: int, k: int, confidence: float) -> float:
    """c₀: the upper bound :func:`certify` gives for a null N is about c₀ · se (the
    noncentral χ² bound at ‖Ĵ N‖_F = √(m k) se, the typical size of pure noise)."""
    dof = m * k
    return norm_upper_bound(math.sqrt(dof), 1.0, dof, confidence)


def information_needed(noise: float, threshold: float, m: int, k: int, confidence: float) -> float:
    """Σ (vᵀΔθ)² (rad², alternating excitation) a window needs to certify a null v.

    With Ĵ_W v pure noise the bound is c₀·σ/√I (I the excitation along v, rad², for
    an alternating ±a excitation I = W a²): certification needs I > (c₀ σ / threshold)².
    The (σ/τ)² law of the issue with the constant of :func:`certify`.
    """
    return (null_bound_constant(m, k, confidence) * noise / threshold) ** 2
