"""Certified redundancy detection: the evidence fit, the test, the estimator, the excitation.

References: exact least squares (numpy.linalg.lstsq), Monte Carlo for the standard
error, and linear plants whose null space is known exactly.
"""

from __future__ import annotations

import numpy as np
import pytest

from plants import plant
from sparedof.errors import ConfigurationError, ShapeError
from sparedof.estimation import CertifiedEstimator
from sparedof.estimation.evidence import (
    certify,
    fit_window,
    information_needed,
    null_bound_constant,
)
from sparedof.subspace import largest_angle_deg, null_space
from sparedof.tasks import AdaptiveVisualServo
from sparedof.tasks.base import State

RULE = {"resolution": 0.01, "tilt": 0.07, "confidence": 3.0}


def _pairs(J: np.ndarray, W: int, noise: float, seed: int, scale: float = 0.01):
    """W consecutive increments of a plant x = J θ + ν, θ a random walk of Rademacher steps."""
    rng = np.random.default_rng(seed)
    n = J.shape[1]
    theta = np.cumsum(scale * rng.choice((-1.0, 1.0), size=(W + 1, n)), axis=0)
    x = theta @ J.T + noise * rng.normal(size=(W + 1, J.shape[0]))
    return np.diff(theta, axis=0), np.diff(x, axis=0)


def test_fit_is_exact_least_squares() -> None:
    J = plant(8, 4, [1400, 1100, 80, 0])
    H, Y = _pairs(J, 100, 0.3, 1)
    fit = fit_window(H, Y)
    ref = np.linalg.lstsq(H, Y, rcond=None)[0].T
    np.testing.assert_allclose(fit.J, ref, rtol=1e-9, atol=1e-9)
    drift = fit_window(H, Y, drift=True)
    tau = np.linspace(-1.0, 0.0, len(H))[:, None]
    ref2 = np.linalg.lstsq(np.hstack([H, tau * H]), Y, rcond=None)[0].T
    np.testing.assert_allclose(drift.J, ref2[:, :4], rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(drift.change, ref2[:, 4:], rtol=1e-9, atol=1e-9)


def test_standard_error_matches_monte_carlo() -> None:
    """se(v) of increments of a noisy sensor (the sandwich of the MA(1) noise)."""
    J = plant(8, 4, [1400, 1100, 80, 0])
    v = null_space(J)
    rng = np.random.default_rng(3)
    n = 4
    theta = np.cumsum(0.01 * rng.choice((-1.0, 1.0), size=(121, n)), axis=0)
    H = np.diff(theta, axis=0)
    errs, ses = [], []
    for _ in range(300):
        x = theta @ J.T + 0.3 * rng.normal(size=(121, 8))
        fit = fit_window(H, np.diff(x, axis=0))
        errs.append((fit.J - J) @ v[:, 0])
        ses.append(fit.standard_error(v))
    sd = float(np.sqrt(np.mean(np.square(errs))))  # per component
    assert 0.8 < float(np.median(ses)) / sd < 1.6  # the bound errs on the safe side


def test_certify_null_direction_and_keep_weak_one() -> None:
    # a weak real direction at 0.02 σ₁ and one null direction, noise-free
    J = plant(8, 4, [1000, 800, 20, 0])
    H, Y = _pairs(J, 64, 0.0, 2)
    Y = Y + 1e-4 * np.random.default_rng(0).normal(size=Y.shape)  # a floor of model error
    fit = fit_window(H, Y)
    one = certify(fit, 1, **RULE)
    assert one.certified and largest_angle_deg(one.directions, null_space(J)) < 1.0
    two = certify(fit, 2, **RULE)
    assert not two.certified and two.reason == "candidate moves the task"


def test_unexcited_direction_is_unknown_not_redundant() -> None:
    J = plant(8, 4, [1000, 800, 300, 200])
    H, Y = _pairs(J, 64, 0.1, 4)
    H[:, 3] = 0.0  # joint 4 never moves
    Y = np.diff(np.cumsum(H, axis=0) @ J.T, axis=0, prepend=0.0)
    v = certify(fit_window(H, Y), 1, **RULE)
    assert not v.certified
    assert v.reason in ("insufficient excitation", "kept directions not resolved")


def test_unexcited_direction_is_unknown_even_on_an_exact_linearplant() -> None:
    # no noise and a perfect fit: the residual scale is 0, yet a joint that never moved
    # must not be certified (nor a window with no motion at all)
    J = plant(8, 4, [1000, 800, 300, 200])
    rng = np.random.default_rng(5)
    H = 0.01 * rng.normal(size=(64, 4))
    H[:, 3] = 0.0
    v = certify(fit_window(H, H @ J.T), 1, **RULE)
    assert not v.certified and v.upper > 1e3
    still = certify(fit_window(np.zeros((40, 4)), np.zeros((40, 8))), 1, **RULE)
    assert not still.certified


def test_a_barely_moved_joint_is_not_excited() -> None:
    # a joint held near its limit: 1e-4 of the others' motion (1e-8 of the excitation)
    # with 0.3 px noise; its estimate must not blow up σ₁ (and with it the thresholds)
    J = plant(8, 6, [1000, 800, 300, 200, 100, 50])
    rng = np.random.default_rng(11)
    H = 0.01 * rng.normal(size=(64, 6))
    H[:, 5] *= 1e-4
    Y = H @ J.T + np.diff(0.3 * rng.normal(size=(65, 8)), axis=0)
    fit = fit_window(H, Y)
    assert fit.singular_values[0] < 2.0 * 1000.0
    v = certify(fit, 1, directions=np.eye(6)[:, 5:], **RULE)
    assert not v.certified and v.upper > 1e3


def test_information_law() -> None:
    assert information_needed(0.3, 4.0, 8, 1, 3.0) == pytest.approx(
        (null_bound_constant(8, 1, 3.0) * 0.3 / 4.0) ** 2
    )
    # (σ/τ)²: twice the noise needs four times the excitation
    a = information_needed(0.1, 4.0, 8, 1, 3.0)
    b = information_needed(0.2, 4.0, 8, 1, 3.0)
    assert b == pytest.approx(4 * a)


def _feed(est: CertifiedEstimator, J: np.ndarray, steps: int, noise: float, seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = J.shape[1]
    theta = np.zeros(n)
    x_prev = J @ theta
    for _ in range(steps):
        D, a = est.excitation_request()
        step = 0.005 * rng.normal(size=n)
        if D.shape[1]:
            step += D @ (a * rng.choice((-1.0, 1.0), size=D.shape[1]))
        theta = theta + step
        x = J @ theta + noise * rng.normal(size=J.shape[0])
        est.update(step, x - x_prev)
        x_prev = x


@pytest.mark.parametrize("noise", [0.0, 0.1])
def test_estimator_finds_the_null_space_of_a_linearplant(noise: float) -> None:
    J = plant(8, 5, [1400, 1100, 600, 0, 0], seed=5)
    est = CertifiedEstimator(np.zeros((8, 5)))
    _feed(est, J, 500, noise, 1)
    N = est.redundant_directions
    assert N.shape[1] == 2, est.status
    assert largest_angle_deg(N, null_space(J)) < 4.0
    assert np.allclose(est.J @ N, 0.0)
    assert est.detections[0].kind == "detect"


def test_estimator_keeps_a_weak_real_direction() -> None:
    J = plant(8, 4, [1000, 700, 25, 0], seed=6)  # σ₃/σ₁ = 0.025
    est = CertifiedEstimator(np.zeros((8, 4)))
    _feed(est, J, 400, 0.0, 2)
    assert est.redundant_directions.shape[1] <= 1
    if est.redundant_directions.shape[1]:
        assert largest_angle_deg(est.redundant_directions, null_space(J)) < 4.0


def test_release_when_the_spared_direction_starts_moving_the_task() -> None:
    J = plant(8, 4, [1400, 1100, 600, 0], seed=7)
    est = CertifiedEstimator(np.zeros((8, 4)))
    _feed(est, J, 300, 0.0, 3)
    assert est.rank == 3
    n = est.redundant_directions[:, 0]
    J2 = J + 300.0 * np.outer(np.random.default_rng(0).normal(size=8) / 3, n)  # rank 4 now
    _feed(est, J2, 300, 0.0, 4)
    kinds = [e.kind for e in est.detections]
    assert "release" in kinds
    assert est.rank == 4 or largest_angle_deg(est.redundant_directions, null_space(J2)) < 4.0


def test_motion_without_data_ages_the_statement_and_releases_it() -> None:
    """Pairs with rows missing are no evidence, but the plant moved: the latched statement
    is no longer fresh (the levels below get only what is left of its budget) and is
    released at half the stale budget, never renewed from a window that did not see
    the new configuration (ur3 at 0.3 px: 1.3 s of rejected frames, 87° off)."""
    J = plant(8, 5, [1400, 1100, 600, 0, 0], seed=5)
    est = CertifiedEstimator(np.zeros((8, 5)))
    _feed(est, J, 500, 0.0, 1)
    N = est.redundant_directions
    assert N.shape[1] == 2 and est.spared_step > 0.0
    window = est.fits()[-1].samples
    blind = np.zeros(8, dtype=bool)
    step = 0.004 * N[:, 0]  # along N, below the stale_along budget per step
    moved = 0.0
    for _ in range(200):
        if not est.redundant_directions.shape[1]:
            break
        est.update(step, np.full(8, np.nan), rows=blind)
        moved += 0.004
    assert est.redundant_directions.shape[1] == 0
    assert moved <= est.stale_along + 2.0 * est.amplitude * np.sqrt(5)  # budget + excursion
    assert est.detections[-1].kind == "release"
    assert est.fits()[-1].samples == window  # nothing entered the window


def test_identification_request_and_bad_input() -> None:
    est = CertifiedEstimator(np.zeros((4, 3)))
    D, a = est.excitation_request()
    assert D.shape == (3, 3) and np.all(a == est.amplitude)
    assert est.identification_pairs >= 32
    with pytest.raises(ShapeError):
        est.update(np.zeros(2), np.zeros(4))
    assert est.steps == 0
    with pytest.raises(ConfigurationError):
        CertifiedEstimator(np.zeros((4, 3)), resolution=2.0)
    with pytest.raises(ConfigurationError):
        CertifiedEstimator(np.zeros((4, 3)), window=10)


def test_servo_without_prior_identifies_and_excites() -> None:
    J = plant(4, 5, [900, 700, 500, 0], seed=8)
    q = np.zeros(5)
    servo = AdaptiveVisualServo(lambda s: J @ s.q, np.zeros(4), gain=5.0)
    servo.observe(State(0.0, q))
    assert isinstance(servo.estimator, CertifiedEstimator)
    servo.observe(State(0.02, q + 1e-3))
    Jt = servo.jacobian(State(0.02, q + 1e-3))
    assert Jt.shape == (4 + 5, 5)  # the identification rows: every joint direction
    assert servo.error(State(0.02, q + 1e-3)).shape == (9,)
    assert servo.metrics()["error"].shape == (4,)


def test_servo_tells_the_estimator_the_joints_moved_while_it_saw_nothing() -> None:
    """Every point missing (or rejected) for longer than the bridge: the servo still hands
    the motion to the estimator (rows all False), and a latched span it cannot renew is
    released once the plant has moved from where it was certified."""
    J = plant(8, 5, [1400, 1100, 600, 0, 0], seed=5)
    est = CertifiedEstimator(np.zeros((8, 5)))
    _feed(est, J, 500, 0.0, 1)
    N = est.redundant_directions.copy()
    assert N.shape[1] == 2
    blind = {"on": False}

    def sensor(s: State) -> np.ndarray:
        return np.full(8, np.nan) if blind["on"] else J @ s.q

    servo = AdaptiveVisualServo(sensor, np.zeros(8), estimator=est, gain=5.0)
    q = np.zeros(5)
    for i in range(3):
        servo.observe(State(0.02 * i, q))
    blind["on"] = True
    for i in range(3, 40):
        q = q + 0.004 * N[:, 0]
        servo.observe(State(0.02 * i, q))
        if not est.redundant_directions.shape[1]:
            break
    assert est.redundant_directions.shape[1] == 0, "a statement held 0.15 rad away, unseen"
    assert servo.metrics()["idle"] == 1


def test_a_span_released_unseen_stays_out_of_the_control_estimate_until_shown_to_matter() -> None:
    """Released for want of evidence (the plant moved unseen), the span is not inverted
    by the servo (J keeps it truncated) and not spared either; once a fit shows it moves
    the task, it rejoins J (the xarm7 noise-free: a damped inverse of the just released
    directions commanded 3-5 rad/s)."""
    J = plant(8, 5, [1400, 1100, 600, 0, 0], seed=5)
    est = CertifiedEstimator(np.zeros((8, 5)))
    _feed(est, J, 500, 0.1, 1)  # under noise: the control estimate is noise along N
    N = est.redundant_directions.copy()
    assert N.shape[1] == 2
    blind = np.zeros(8, dtype=bool)
    for _ in range(200):
        if not est.redundant_directions.shape[1]:
            break
        est.update(0.004 * N[:, 0], np.full(8, np.nan), rows=blind)
    assert est.rank == 5  # nothing spared ...
    assert np.allclose(est.J @ N, 0.0)  # ... and nothing of the released span inverted
    assert np.linalg.norm(est.control.J @ N) > 1.0  # (the control estimate's noise there)
    J2 = J + 400.0 * np.outer(np.random.default_rng(1).normal(size=8) / 3, N[:, 0])
    _feed(est, J2, 200, 0.0, 6)  # now the span moves the task: shown, it rejoins J
    assert np.linalg.norm(est.J @ N[:, 0]) > 100.0


def test_long_windows_do_not_renew_what_a_fresher_one_shows_moves_the_task() -> None:
    """Two long fits that agree remember a configuration the plant has left: a renewal
    (or detection) is refused when a shorter window shows the span moves the task (the
    paper arm at 0.1 px, seed 9: 512-pair fits renewed a span 10° off)."""
    J = plant(8, 5, [1400, 1100, 600, 0, 0], seed=5)
    est = CertifiedEstimator(np.zeros((8, 5)), stale=10.0, stale_along=10.0)  # no stale release
    _feed(est, J, 600, 0.1, 1)
    N = est.redundant_directions.copy()
    assert N.shape[1] == 2
    J2 = J + 80.0 * np.outer(np.random.default_rng(2).normal(size=8) / 3, N[:, 0])
    _feed(est, J2, 40, 0.1, 7)  # a fresh 32-pair window sees it, the 512-pair ones hardly
    held = est.redundant_directions
    # (before: still held, ‖J N‖ = 87 px/rad against a tilt threshold of 0.07 · 600)
    assert held.shape[1] == 0 or np.linalg.norm(J2 @ held) < 0.07 * 600
