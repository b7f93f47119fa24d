"""Redundancy detection under camera noise, on the paper's linear plant (issue 3 follow-up).

The loop is the one of test_estimation_detect (a DLS controller on the estimate,
tracking a target moving in the range of J; it sees only (Δθ, Δx)), with the
sensor x = J θ + noise, optionally rounded to a 1 px grid. Under noise a null
direction can only be known from motion along it: the controller alone hardly
moves there after the first second (its estimate says that direction does nothing),
so the runs that must detect add a slow joint-space excitation, a sum of 0.2 rad
sinusoids near 0.5 Hz (what a lower task or a probe does on a real robot). The
estimator is told the camera's noise (``noise_px``); the runs without excitation
use the defaults (noise estimated online) and must detect nothing false.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from sparedof.errors import ConfigurationError, ShapeError
from sparedof.estimation import JacobianEstimator
from test_estimation_detect import J0_PAPER, J_PAPER, max_angle_deg, null_space, random_plant

J_FULL = random_plant(8, 4, 4, seed=844)  # full rank, σ ≈ 1307, 959, 905, 325 px/rad

# (Gaussian noise std, quantisation step), px; and the x variance they give, px²
SENSORS = {"0.1px": (0.1, 0.0), "0.5px": (0.5, 0.0), "1px-grid": (0.0, 1.0)}


def sensor_variance(noise: float, quant: float) -> float:
    return noise**2 + quant**2 / 12.0


def noisy_loop(
    est: JacobianEstimator,
    J: np.ndarray,
    dt: float,
    duration: float,
    noise: float,
    quant: float,
    *,
    probe: float = 0.0,
    seed: int = 0,
) -> None:
    """Closed loop on Δx = J Δθ with a noisy, optionally quantised sensor."""
    n = J.shape[1]
    rng = np.random.default_rng(seed)
    w = rng.uniform(0.5, 1.5, size=n) * 2 * np.pi / 5.0
    ph = rng.uniform(0, 2 * np.pi, size=n)
    wp = 2 * np.pi * 0.5 * np.linspace(0.7, 1.3, n)  # the excitation's frequencies, rad/s
    php = rng.uniform(0, 2 * np.pi, size=n)
    noise_rng = np.random.default_rng(seed + 100)
    offset = 300.0  # px: the features sit inside the image, away from 0

    def measure(theta: np.ndarray) -> np.ndarray:
        x = J @ theta + offset + noise * noise_rng.normal(size=J.shape[0])
        return np.round(x / quant) * quant if quant else x

    theta = np.zeros(n)
    x = measure(theta)
    for k in range(round(duration / dt)):
        t = k * dt
        e = J @ (0.1 * np.sin(w * t + ph)) + offset - x
        Jh = est.J
        v = np.linalg.solve(Jh.T @ Jh + 400.0 * np.eye(n), Jh.T @ (10.0 * e))
        dtheta = v * dt + probe * wp * np.cos(wp * t + php) * dt
        theta = theta + dtheta
        x_new = measure(theta)
        est.update(dtheta, x_new - x)
        x = x_new


@pytest.mark.parametrize("dt", [0.01, 0.033])
@pytest.mark.parametrize("sensor", list(SENSORS))
def test_gap_finds_the_one_null_direction_under_noise(sensor, dt):
    noise, quant = SENSORS[sensor]
    sigma = math.sqrt(sensor_variance(noise, quant))
    est = JacobianEstimator(J0_PAPER, rho=0.8, P0=np.eye(4), detector="gap", noise_px=sigma)
    noisy_loop(est, J_PAPER, dt, 12.0, noise, quant, probe=0.2)
    detects = [ev for ev in est.detections if ev.kind == "detect"]
    assert est.rank == 3, est.detections
    assert all(ev.directions.shape[1] == 1 for ev in detects)
    # a detection is made within resolution/z ≈ 0.2/3 rad ≈ 4° of tilt (measured ≤ 7.5°
    # over seeds 0-3), and tracking then brings it to the estimate's own null direction
    first = max_angle_deg(detects[0].directions, null_space(J_PAPER))
    final = max_angle_deg(est.redundant_directions, null_space(J_PAPER))
    assert first < 10.0 and final < 3.0
    print(
        f"{sensor} dt={dt}: detected at {detects[0].step} updates, {first:.2f} deg, end {final:.2f}"
    )


@pytest.mark.parametrize("dt", [0.01, 0.033])
@pytest.mark.parametrize("sensor", list(SENSORS))
@pytest.mark.parametrize("told", [True, False], ids=["noise-given", "noise-estimated"])
def test_no_false_detection_on_a_full_rank_plant(sensor, dt, told):
    noise, quant = SENSORS[sensor]
    kw = {"noise_px": math.sqrt(sensor_variance(noise, quant))} if told else {}
    for probe in (0.0, 0.2):
        est = JacobianEstimator(J0_PAPER, rho=0.8, detector="gap", **kw)
        noisy_loop(est, J_FULL, dt, 8.0, noise, quant, probe=probe)
        assert est.detections == [] and est.rank == 4
        assert np.all(np.isfinite(est.J))


@pytest.mark.parametrize("dt", [0.01, 0.033])
@pytest.mark.parametrize("sensor", list(SENSORS))
def test_defaults_without_excitation_detect_nothing_wrong(sensor, dt):
    """The default estimator (noise estimated online) on the rank-3 plant, no excitation:
    before the confidence gate this latched 3 directions (σ₁ of Ĵ at 10⁵ px/rad)."""
    noise, quant = SENSORS[sensor]
    est = JacobianEstimator(J0_PAPER, rho=0.8, detector="gap")
    noisy_loop(est, J_PAPER, dt, 8.0, noise, quant)
    for ev in est.detections:
        assert ev.directions.shape[1] <= 1
    if est.rank < 4:  # if anything is latched it is the null direction
        assert max_angle_deg(est.redundant_directions, null_space(J_PAPER)) < 20.0


@pytest.mark.parametrize("sensor", list(SENSORS))
def test_online_noise_estimate(sensor):
    """The second-difference estimate of the sensor noise, against the truth."""
    noise, quant = SENSORS[sensor]
    est = JacobianEstimator(J0_PAPER, rho=0.8, detector="gap")
    noisy_loop(est, J_PAPER, 0.01, 6.0, noise, quant, probe=0.2)
    truth = math.sqrt(sensor_variance(noise, quant))
    assert 0.7 * truth < est.noise < 1.3 * truth, (est.noise, truth)


def test_noise_free_reads_zero_and_changes_nothing():
    """Noise-free the estimate is below the floor and every update is the paper's."""
    a = JacobianEstimator(J0_PAPER, rho=0.8, detector="gap")
    b = JacobianEstimator(J0_PAPER, rho=0.8, detector="gap", noise_px=0.0)
    noisy_loop(a, J_PAPER, 0.033, 6.0, 0.0, 0.0)
    noisy_loop(b, J_PAPER, 0.033, 6.0, 0.0, 0.0)
    assert a.noise == 0.0 and b.noise == 0.0
    np.testing.assert_array_equal(a.J, b.J)
    assert [(e.kind, e.step) for e in a.detections] == [(e.kind, e.step) for e in b.detections]
    assert a.rank == 3


def test_uncertainty_matches_its_formula_and_validates():
    rng = np.random.default_rng(2)
    est = JacobianEstimator(J0_PAPER, rho=0.8, noise_px=0.3)
    for _ in range(30):
        h = 1e-2 * rng.normal(size=4)
        est.update(h, J_PAPER @ h + 0.3 * rng.normal(size=8))
    T = np.linalg.qr(rng.normal(size=(4, 2)))[0]
    lam = np.linalg.eigvalsh(T.T @ est.P @ T).max()
    assert est.uncertainty(T) == pytest.approx(math.sqrt(2 * 0.09 * 8 * lam), rel=1e-9)
    assert est.uncertainty(T[:, 0]) <= est.uncertainty(T) * (1 + 1e-12)
    with pytest.raises(ShapeError):
        est.uncertainty(np.ones((3, 1)))
    assert JacobianEstimator(J0_PAPER).uncertainty(T) == 0.0  # nothing seen: no noise


def test_error_covariance_follows_its_recursion():
    """With a detector, u uses C: E ← E (I − Δθ Kᵀ) + ν Kᵀ gives, per row of Ĵ,
    C ← (I − K Δθᵀ) C (I − Δθ Kᵀ) + K Kᵀ; checked against that plain recursion and,
    for the noise it predicts, against the spread of Ĵ over noise realisations."""
    rng = np.random.default_rng(5)
    n, m, sigma = 4, 8, 0.3
    H = 1e-2 * rng.normal(size=(60, n))
    kw = dict(rho=0.8, detector="gap", noise_px=sigma, accumulate_slope=math.inf)
    runs = []
    for r in range(200):
        est = JacobianEstimator(J_PAPER, **kw)
        noise = np.random.default_rng(1000 + r).normal(size=(61, m)) * sigma
        for k, h in enumerate(H):  # Δx = J Δθ + n_{k+1} − n_k, from the true J
            est.update(h, J_PAPER @ h + noise[k + 1] - noise[k])
        runs.append(est.estimate.copy())
    C = np.zeros((n, n))
    ref = JacobianEstimator(J_PAPER, **kw)
    for h in H:
        ref.update(h, J_PAPER @ h)
        K = ref.gain
        A = np.eye(n) - np.outer(K, h)
        C = A @ C @ A.T + np.outer(K, K)
    np.testing.assert_allclose(ref.error_covariance, C, rtol=1e-9, atol=1e-12)
    # the spread of Ĵ v along the most and least certain directions, against 2σ² vᵀ C v
    # (white noise on x makes Δx's noise 2σ² and correlated from step to step, so
    # within a factor 2)
    E = np.array(runs) - J_PAPER
    _, V = np.linalg.eigh(C)
    for v in (V[:, 0], V[:, -1]):
        spread = float(np.mean((E @ v) ** 2))
        assert 0.5 < spread / (2 * sigma**2 * float(v @ C @ v)) < 2.0, spread


def test_accumulation_sums_to_endpoint_differences():
    """With a known noise, small steps are summed before an update: one update of the sum."""
    est = JacobianEstimator(J0_PAPER, rho=0.8, detector="gap", noise_px=0.5)
    ref = JacobianEstimator(J0_PAPER, rho=0.8, detector="gap")
    h = np.array([1e-3, 0.0, 2e-3, -1e-3])
    k = math.ceil(math.sqrt(2) * 0.5 / 50.0 / np.linalg.norm(h))  # |Σh| ≥ √2 σ / 50 px/rad
    assert k == 6
    applied = [est.update(h, J_PAPER @ h) for _ in range(k)]
    assert applied == [False] * (k - 1) + [True]
    ref.update(k * h, J_PAPER @ (k * h))
    np.testing.assert_allclose(est.J, ref.J, rtol=1e-12)
    assert est.steps == 1


@pytest.mark.parametrize(
    "kw",
    [
        {"noise_px": -0.1},
        {"noise_px": math.nan},
        {"noise_window": 4},
        {"noise_floor_px": -1.0},
        {"noise_slope": 0.0},
        {"accumulate_slope": -1.0},
        {"accumulate_max": 0},
        {"detector": "gap", "resolution": 1.5},
        {"detector": "gap", "confidence": 0.0},
    ],
)
def test_noise_options_are_validated(kw):
    with pytest.raises(ConfigurationError):
        JacobianEstimator(J0_PAPER, **kw)
