"""The identification phase's robust screen (estimation/identification.py) and the
servo's use of it: a replay of the phase on its verdicts when the gate let a wrong
point in, nothing changed when it did not.

References: exact least squares on the frames known to be good; the truth's
Jacobian (Pinocchio) and the fault injector's record of which points it replaced."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from plants import plant
from sparedof.errors import ConfigurationError, ShapeError
from sparedof.estimation import CertifiedEstimator
from sparedof.estimation.identification import IdentificationScreen, trimmed_affine_fit
from sparedof.scenario import load_scenario

SWAP = Path(__file__).resolve().parents[1] / "tasks" / "urdf_swap.py"


def _phase(seed: int, frames: int, n: int = 7, P: int = 2, wrong: float = 0.4, px=300.0):
    """Frames of an identification: ±a per joint about θ0, x = c + J θ + 0.3 px noise;
    a fraction ``wrong`` of the points replaced (at ``px`` from the truth; 0: anywhere
    in a 640 × 480 image). Returns (Q, X, bad (F, P))."""
    rng = np.random.default_rng(seed)
    J = plant(2 * P, n, [1500.0, 900.0, 400.0, 150.0][: min(2 * P, n)], seed=seed)
    c = rng.uniform(100.0, 500.0, 2 * P)
    Q = 0.03 * rng.choice((-1.0, 1.0), size=(frames, n)) + 0.3
    X = c + (Q - 0.3) @ J.T + rng.normal(0.0, 0.3, (frames, 2 * P))
    bad = rng.random((frames, P)) < wrong
    X = X.reshape(frames, P, 2)
    if px > 0.0:
        angle = rng.uniform(0.0, 2 * np.pi, (frames, P))
        jump = px * np.stack([np.cos(angle), np.sin(angle)], axis=-1)
        X = np.where(bad[..., None], X + jump, X)
    else:
        anywhere = rng.uniform((0.0, 0.0), (640.0, 480.0), (frames, P, 2))
        X = np.where(bad[..., None], anywhere, X)
    return Q, X.reshape(frames, 2 * P), bad


def test_trimmed_fit_is_least_squares_on_the_good_frames() -> None:
    Q, X, bad = _phase(0, 80, P=1)
    A = np.hstack([np.ones((80, 1)), Q - Q[0]])
    B, r2, keep = trimmed_affine_fit(A, X, floor2=27.6)
    good = ~bad[:, 0]
    exact = np.linalg.lstsq(A[good], X[good], rcond=None)[0]
    assert not np.any(keep & bad[:, 0])  # no wrong frame in the fit
    assert np.allclose(B, exact, atol=2.0)  # px, px/rad: the same fit up to a few frames
    assert r2.shape == (80,)


def test_noise_free_frames_are_all_kept_whatever_the_trimming() -> None:
    """Round-off residuals are not trimmed (found: keeping an arbitrary half of 45 exact
    frames left a joint unexcited and rejected 20 good frames)."""
    Q, _, _ = _phase(1, 45, n=6, wrong=0.0)
    A = np.hstack([np.ones((45, 1)), Q - Q[0]])
    J = plant(4, 6, [900.0, 700.0, 500.0, 300.0], seed=8)
    exact = 100.0 + (Q - Q[0]) @ J.T
    _, r2, keep = trimmed_affine_fit(A, exact, floor2=27.6)
    assert keep.all() and np.all(r2 < 1e-12)
    screen = IdentificationScreen(2, 2, 6)
    for q, x in zip(Q, exact, strict=True):
        screen.add(q, x, np.ones(2, bool))
    assert screen.ready and screen.verdicts().all() and not screen.rejected.any()


@pytest.mark.parametrize("px", [300.0, 0.0], ids=["300 px", "anywhere"])
def test_forty_percent_wrong_points_never_pass(px: float) -> None:
    for seed in range(6):
        Q, X, bad = _phase(seed, 60, px=px)
        screen = IdentificationScreen(2, 2, 7)
        assert screen.min_frames == 6 * 7 + 8
        for q, x in zip(Q, X, strict=True):
            screen.add(q, x, np.ones(2, bool))
        V = screen.verdicts()
        assert not np.any(V & bad), seed
        assert np.sum(~V & ~bad) <= 2, seed  # good frames lost: at most a couple
        assert np.array_equal(screen.rejected, (~V).sum(axis=0))


def test_missing_points_get_no_verdict_and_bad_frames_raise() -> None:
    Q, X, _ = _phase(2, 60, wrong=0.0)
    screen = IdentificationScreen(2, 2, 7)
    for i, (q, x) in enumerate(zip(Q, X, strict=True)):
        screen.add(q, x, np.array([True, i % 2 == 0]))
    V = screen.verdicts()
    assert not V[1::2, 1].any()  # never a verdict for a point without a value
    assert V[:, 0].all()
    frames = screen.frames
    with pytest.raises(ShapeError):
        screen.add(Q[0][:3], X[0], np.ones(2, bool))
    assert screen.frames == frames  # nothing stored


@pytest.fixture(scope="module")
def swap():
    return load_scenario(SWAP)


def test_restore_takes_a_copys_state_in_place() -> None:
    """restore(saved): the same object, with the saved state (Ĵ, pivots, window,
    steps) and the same updates after it as the saved copy; saved is not touched."""
    J = plant(4, 6, [900.0, 700.0, 500.0, 300.0], seed=3)
    rng = np.random.default_rng(0)
    steps = [rng.normal(scale=0.02, size=6) for _ in range(60)]
    est = CertifiedEstimator(np.zeros((4, 6)))
    for dq in steps[:10]:
        est.update(dq, J @ dq)
    saved = est.copy()
    for dq in steps[10:40]:
        est.update(dq, J @ dq + rng.normal(scale=50.0, size=4))  # a spoilt stretch
    holder = est
    est.restore(saved)
    assert holder is est
    assert np.array_equal(est.J, saved.J) and np.array_equal(est.d, saved.d)
    assert est.steps == saved.steps
    twin = saved.copy()
    for dq in steps[40:]:
        est.update(dq, J @ dq)
        twin.update(dq, J @ dq)
    assert np.array_equal(est.J, twin.J) and est.status == twin.status
    assert saved.steps == 10  # untouched by what est did after
    with pytest.raises(ConfigurationError):
        est.restore(CertifiedEstimator(np.zeros((4, 5))))


def _identification(swap, seed: int, **params) -> tuple[list[int], list[float], int, Any]:
    """The Panda swap-in at 40 % outliers of 300 px (4 s): per screened frame of the
    identification, the wrong points the servo trusted; the relative error of Ĵ when
    the identification ended; the servo's replays of the phase; the servo."""
    from benchmarks.bench_faults import _servo

    params = {"outliers": 0.4, "outlier_px": 300.0, **params}
    run = swap.build({**params, "seed": seed, "duration": 4.0})
    run = run.runs[0]
    servo = _servo(run.simulation.stack)
    faulty = servo.sensor  # the fault injector: its record of what it replaced
    truth = run.simulation.truth["servo"].features
    trusted_wrong: list[int] = []
    end: list[float] = []
    observe = servo.observe

    def watched(state):
        was = servo.estimator.identifying
        observe(state)
        screen = servo.identification_screen
        if was and screen is not None and screen.ready:
            used = servo.metrics()["used"] > 0.5
            trusted_wrong.append(int(np.sum(used & faulty.last_outliers)))
        if was and not servo.estimator.identifying and not end:
            J = truth.jacobian(state.q)
            end.append(float(np.linalg.norm(servo.estimator.J - J) / np.linalg.norm(J)))

    servo.observe = watched
    run.execute(progress=False)
    return trusted_wrong, end, servo.identification_replays, servo


@pytest.mark.parametrize("seed", [0, 1])
def test_panda_identification_trusts_no_wrong_point_at_forty_percent(swap, seed: int) -> None:
    """The Panda swap-in with 40 % of its points 300 px off from the first frame: the
    identification phase trusts no wrong point, and its Ĵ ends within 20 % of the
    truth (before the screen: 37 wrong points in the first second, ‖Ĵ − J‖/‖J‖ = 7)."""
    trusted_wrong, end, replays, servo = _identification(swap, seed)
    assert end, "the identification did not end in 4 s"
    assert replays >= 1  # the gate had let wrong points in
    assert len(trusted_wrong) >= 20  # frames judged by the screen
    assert sum(trusted_wrong) == 0
    assert end[0] < 0.2
    # each frame counts once in "rejected": close to the fault injector's own count of
    # wrong points (200 frames; the gate and the screen added: 44-61 more a point)
    rejected, injected = servo.metrics()["rejected"], servo.sensor.outlier_count
    assert np.all(np.abs(rejected - injected) <= 10), (rejected, injected)


def test_a_clean_identification_is_the_gates_own(swap) -> None:
    """The Panda at 0.3 px camera noise, no outliers: the screen judges the phase's last
    frames, agrees with what the gate let in, and replays nothing (the run is the gate's
    alone)."""
    trusted_wrong, end, replays, _ = _identification(swap, 0, outliers=0.0, noise_px=0.3)
    assert end, "the identification did not end in 4 s"
    assert trusted_wrong and sum(trusted_wrong) == 0  # the screen judged frames
    assert replays == 0
