"""The certified estimator's control estimate does not wind up under sensor noise.

Its control estimate Ĵ (eq. 4, ρ = 0.95) drives the servo. Built without a detector it
was the textbook RLS: no noise clamp of the pivots, so along directions the motion
leaves unexcited P grew to d_max (10¹⁴ rad⁻²) and each noisy step moved Ĵ by the noise
over a tiny Δθ. On robots/zoo/longshort6 at 0.3 px (seed 1) that made ‖Ĵ − J‖/‖J‖ 4–9
(σ₁ 10⁴ px/rad against the truth's 2·10³) while the task still tracked, and then the
servo diverged to 338 px. It now has the clamp an estimator with a detector has
(``noise_slope``, on the online σ̂).
"""

from __future__ import annotations

import numpy as np

from plants import plant
from sparedof.estimation import CertifiedEstimator, JacobianEstimator


def _run(update, J: np.ndarray, seed: int = 4) -> list[float]:
    """Rich steps, then a servo-like crawl: 1e-4 rad steps in a 2-D subspace with 0.3 px
    noise on x. Returns ‖Ĵ − J‖/‖J‖ every 100 steps of the crawl (Ĵ read by the caller)."""
    rng = np.random.default_rng(seed)
    x_prev = J @ np.zeros(6) + 0.3 * rng.normal(size=4)
    theta = np.zeros(6)
    B = np.linalg.qr(rng.normal(size=(6, 2)))[0]
    errors = []
    for i in range(2300):
        if i < 300:
            step = 0.02 * rng.choice((-1.0, 1.0), size=6)
        else:
            step = B @ (1e-4 * rng.normal(size=2))
        theta = theta + step
        x = J @ theta + 0.3 * rng.normal(size=4)
        Jhat = update(step, x - x_prev)
        x_prev = x
        if i >= 300 and not (i - 300) % 100:
            errors.append(float(np.linalg.norm(Jhat - J) / np.linalg.norm(J)))
    return errors


def test_the_control_estimate_stays_near_the_plant_under_noise() -> None:
    J = plant(4, 6, [2100.0, 760.0, 500.0], seed=3)
    est = CertifiedEstimator(np.zeros((4, 6)))

    def certified(h, y):
        est.update(h, y)
        return np.asarray(est.control.J)

    textbook = JacobianEstimator(np.zeros((4, 6)), rho=0.95, P0=1e4 * np.eye(6))

    def plain(h, y):
        textbook.update(h, y)
        return np.asarray(textbook.J)

    ours, theirs = _run(certified, J), _run(plain, J)
    assert max(ours) < 1.0, ours  # bounded: the clamp stops the wind-up
    assert max(theirs) > 3.0 * max(ours), (theirs, ours)  # the textbook RLS winds up
    assert est.control.noise > 0.1  # the online σ̂ the clamp is computed from, px


def test_noise_free_the_control_estimate_is_the_textbook_one() -> None:
    """Without sensor noise σ̂ stays below its floor and the clamp never acts: the control
    estimate is the textbook RLS, bit for bit."""
    J = plant(4, 6, [2100.0, 760.0, 500.0], seed=3)
    est = CertifiedEstimator(np.zeros((4, 6)))
    textbook = JacobianEstimator(np.zeros((4, 6)), rho=0.95, P0=1e4 * np.eye(6))
    rng = np.random.default_rng(1)
    for _ in range(400):
        h = 0.01 * rng.normal(size=6)
        est.update(h, J @ h)
        textbook.update(h, J @ h)
    assert est.control.noise == 0.0
    assert np.array_equal(np.asarray(est.control.J), np.asarray(textbook.J))
