"""A wind-up stress schedule for an estimator configuration (numpy only).

:func:`long_run` feeds an estimator a long open-loop sequence that cycles through
the situations that wind a forgetting estimator up: rich excitation, excitation
confined to a 2-D subspace, rest (exact zeros, then encoder-noise-level Δθ), and
excitation along a single direction. It checks the state at the end of each
phase. Use it to choose ``dead_zone`` and ``d_max`` for a new robot; the tests and
the benchmark use it with 2·10⁵ and 10⁶ updates.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from sparedof.errors import ConfigurationError, check_shape


@dataclass
class WindupReport:
    """What :func:`long_run` saw.

    Attributes:
        updates: calls to ``update``.
        accepted: updates the estimator accepted (not skipped by its dead zone).
        all_finite: J, P's pivots and U finite at the end of every phase.
        d_max: largest pivot seen at a phase end, rad⁻².
        min_d: smallest pivot seen at a phase end, rad⁻².
        u_max: largest |U_ij| seen at a phase end.
        rich_errors: ‖Ĵ − J‖/‖J‖ at the end of each rich phase.
        subspace_errors: ‖(Ĵ − J) B‖/‖J B‖ at the end of each subspace phase (B its basis).
        rest_accepted: updates accepted during rest phases.
    """

    updates: int = 0
    accepted: int = 0
    all_finite: bool = True
    d_max: float = 0.0
    min_d: float = np.inf
    u_max: float = 0.0
    rich_errors: list[float] = field(default_factory=list)
    subspace_errors: list[float] = field(default_factory=list)
    rest_accepted: int = 0


def rank_deficient_plant(m: int, n: int, rank: int, seed: int = 0) -> np.ndarray:
    """A random (m, n) Jacobian of the given rank, singular values in [300, 1500] px/rad."""
    if not 0 <= rank <= min(m, n):
        raise ConfigurationError(f"rank must be in [0, {min(m, n)}], got {rank!r}")
    rng = np.random.default_rng(seed)
    U, _ = np.linalg.qr(rng.normal(size=(m, m)))
    V, _ = np.linalg.qr(rng.normal(size=(n, n)))
    s = np.zeros((m, n))
    s[np.arange(rank), np.arange(rank)] = rng.uniform(300.0, 1500.0, size=rank)
    return U @ s @ V.T


def long_run(
    est: object,
    J: np.ndarray,
    total: int = 1_000_000,
    *,
    seed: int = 0,
    step_rad: float = 1e-3,
    noise_px: float = 0.01,
    rest_noise_rad: float = 1e-8,
    rich: int = 2_000,
    subspace: int = 20_000,
    rest: int = 20_000,
    single: int = 10_000,
) -> WindupReport:
    """Run ``total`` updates of the wind-up schedule on ``est`` against the plant J.

    Args:
        est: a :class:`~sparedof.estimation.JacobianEstimator` of shape J.shape.
        J: (m, n) true Jacobian, px/rad; Δx = J Δθ + noise.
        total: number of updates.
        seed: random seed.
        step_rad: scale of Δθ when moving, rad.
        noise_px: standard deviation of the sensor noise, px.
        rest_noise_rad: scale of Δθ at rest (encoder noise), rad.
        rich, subspace, rest, single: phase lengths, updates.

    Returns:
        A :class:`WindupReport`.
    """
    m, n = J.shape
    check_shape("J", J, getattr(est, "shape", (None, None)))
    rng = np.random.default_rng(seed)
    rep = WindupReport()
    phases = [("rich", rich), ("subspace", subspace), ("rest", rest), ("single", single)]
    done = 0
    while done < total:
        for kind, length in phases:
            length = min(length, total - done)
            if length <= 0:
                break
            B = np.linalg.qr(rng.normal(size=(n, 2)))[0]
            if kind == "rich":
                H = step_rad * rng.normal(size=(length, n))
            elif kind == "subspace":
                H = step_rad * rng.normal(size=(length, 2)) @ B.T
            elif kind == "single":
                H = step_rad * rng.normal(size=(length, 1)) @ B[:, :1].T
            else:
                H = np.zeros((length, n))
                H[length // 2 :] = rest_noise_rad * rng.normal(size=(length - length // 2, n))
            X = H @ J.T + noise_px * rng.normal(size=(length, m))
            accepted = 0
            update = est.update  # type: ignore[attr-defined]
            for h, x in zip(H, X, strict=True):
                accepted += bool(update(h, x))
            rep.updates += length
            rep.accepted += accepted
            done += length
            _phase_end(est, J, kind, B, accepted, rep)
    return rep


def _phase_end(
    est: object, J: np.ndarray, kind: str, B: np.ndarray, accepted: int, rep: WindupReport
) -> None:
    Jh = np.asarray(est.J)  # type: ignore[attr-defined]
    d = np.asarray(est.d if est.covariance == "ud" else np.diag(est.P))  # type: ignore[attr-defined]
    U = np.asarray(est.U) if est.covariance == "ud" else np.eye(1)  # type: ignore[attr-defined]
    finite = bool(np.all(np.isfinite(Jh)) and np.all(np.isfinite(d)) and np.all(np.isfinite(U)))
    rep.all_finite = rep.all_finite and finite
    if finite:
        rep.d_max = max(rep.d_max, float(d.max()))
        rep.min_d = min(rep.min_d, float(d.min()))
        rep.u_max = max(rep.u_max, float(np.abs(U).max()))
    if kind == "rich":
        rep.rich_errors.append(float(np.linalg.norm(Jh - J) / np.linalg.norm(J)))
    elif kind == "subspace":
        rep.subspace_errors.append(
            float(np.linalg.norm((Jh - J) @ B)) / max(float(np.linalg.norm(J @ B)), 1e-300)
        )
    elif kind == "rest":
        rep.rest_accepted += accepted
