"""What the designed excitation moved is no motion away from a statement.

A latched statement is about the configuration it was made at; its budgets (``stale``,
``stale_along``) count the net joint motion since. The designed excitation's ±a
offsets are about that configuration, so they must not spend the budget, and the
rest of the motion must spend all of it. Without being told which part of Δθ was the
excitation, the certified estimator allows for its largest excursion 2‖a‖, which let
robots/zoo/chain14 (noise-free, seed 0) move 0.065 rad along N against 0.05 and latch
a span 10° off. The adaptive servo now says what its excitation commanded.
"""

from __future__ import annotations

import numpy as np
import pytest

from plants import plant
from sparedof.errors import NonFiniteError, ShapeError
from sparedof.estimation import CertifiedEstimator, JacobianEstimator
from sparedof.estimation.detectors import GapDetector
from sparedof.tasks import AdaptiveVisualServo
from sparedof.tasks.base import State


def _latched(seed: int = 1) -> tuple[CertifiedEstimator, np.ndarray]:
    """A certified estimator latched on the 2-dim null space of a linear plant."""
    J = plant(8, 5, [1400, 1100, 600, 0, 0], seed=5)
    est = CertifiedEstimator(np.zeros((8, 5)))
    rng = np.random.default_rng(seed)
    theta = np.zeros(5)
    for _ in range(500):
        D, a = est.excitation_request()
        step = 0.005 * rng.normal(size=5)
        if D.shape[1]:
            step += D @ (a * rng.choice((-1.0, 1.0), size=D.shape[1]))
        est.update(step, J @ step)
        theta += step
    if est.redundant_directions.shape[1] != 2:
        raise RuntimeError(f"the plant did not latch: {est.status}")
    return est, J


def _walk_along_n(est: CertifiedEstimator, step: float, told: bool) -> float:
    """Blind steps of ``step`` rad along the latched N until it is released: the
    distance walked (rad). ``told``: the caller says none of it was the excitation."""
    N = est.redundant_directions[:, 0].copy()
    blind = np.zeros(8, dtype=bool)
    kw = {"designed": np.zeros(5)} if told else {}
    walked = 0.0
    for _ in range(400):
        if not est.redundant_directions.shape[1]:
            return walked
        est.update(step * N, np.full(8, np.nan), rows=blind, **kw)
        walked += step
    raise AssertionError("never released")


def test_told_the_whole_budget_is_spent_by_the_other_motion() -> None:
    est, _ = _latched()
    walked = _walk_along_n(est, 0.002, told=True)
    # at half of stale (the rule after a statement could not be renewed) or at
    # stale_along, whichever first, within one step: no excursion allowed for
    assert walked <= min(est.stale_along, 0.5 * est.stale) + 0.002 + 1e-12


def test_not_told_the_excursion_is_allowed_for() -> None:
    told, _ = _latched()
    quiet, _ = _latched()
    assert _walk_along_n(quiet, 0.002, told=False) > _walk_along_n(told, 0.002, told=True)


def test_the_excitation_itself_spends_nothing() -> None:
    """Steps that are all designed excitation (±a along N, told) never make it stale."""
    est, J = _latched()
    N = est.redundant_directions[:, 0].copy()
    rng = np.random.default_rng(3)
    sign = 1.0
    for _ in range(300):
        new = rng.choice((-1.0, 1.0))
        h = 0.03 * (new - sign) * N  # a ±0.03 rad offset: 0.06 rad per flip
        sign = new
        est.update(h, J @ h, designed=h)
    assert est.redundant_directions.shape[1] == 2
    assert not any(d.kind == "release" for d in est.detections)


@pytest.mark.parametrize(
    ("designed", "error"),
    [(np.zeros(4), ShapeError), (np.array([0.0, np.nan, 0.0, 0.0, 0.0]), NonFiniteError)],
)
def test_bad_designed_motion_is_refused_and_changes_nothing(designed, error) -> None:
    est, J = _latched()
    before = (est.steps, est.redundant_directions.copy(), est.control.J.copy())
    h = 0.001 * np.ones(5)
    with pytest.raises(error):
        est.update(h, J @ h, designed=designed)
    assert est.steps == before[0]
    assert np.array_equal(est.redundant_directions, before[1])
    assert np.array_equal(est.control.J, before[2])


def test_the_servo_tells_the_estimator_what_its_excitation_moved() -> None:
    """Per step, the servo passes its excitation's designed displacement D a Δs. During
    the identification (D = I, every joint at ±a) each joint's part is a whole flip, 0
    or ±2a, and their sum telescopes to a (s_now − s_0), within ±2a per joint."""
    J = plant(4, 6, [900, 700, 500, 300], seed=8)
    seen: list[np.ndarray] = []

    class Recording(CertifiedEstimator):  # the real estimator; records one argument
        def update(self, dtheta, dx, rows=None, *, frames=1, designed=None):  # type: ignore[override]
            if designed is not None:
                seen.append(np.array(designed))
            return super().update(dtheta, dx, rows, frames=frames, designed=designed)

    est = Recording(np.zeros((4, 6)))
    steps = est.identification_pairs - 4  # within the identification
    servo = AdaptiveVisualServo(lambda s: J @ s.q, np.zeros(4), estimator=est, gain=5.0)
    q = np.zeros(6)
    dt = 0.02
    for i in range(steps):
        state = State(dt * i, q)
        servo.observe(state)
        # the servo's own command: its rows (task and excitation) solved by least squares
        v = np.linalg.lstsq(servo.jacobian(state), 5.0 * servo.error(state), rcond=None)[0]
        q = q + dt * v
    assert len(seen) == steps - 1
    a = est.amplitude
    parts = np.abs(np.concatenate(seen[1:])) / a  # the first: the plan before any motion
    assert np.all(np.isclose(parts, 0.0) | np.isclose(parts, 2.0))
    assert np.count_nonzero(parts) > len(parts) // 4  # random signs: about half flip
    assert np.all(np.abs(np.sum(seen, axis=0)) <= 2.0 * a + 1e-12)


def test_a_step_without_data_ages_the_gap_detectors_latch() -> None:
    """JacobianEstimator: a step with no row of data is no update, but its motion ages an
    unrenewed latch as a step with data does (it used to be dropped: the paper arm's
    occluded or rejected points could carry the plant along a latch that no check could
    renew). The real run that reaches an unrenewed latch is tests/test_stale_latch.py;
    here the flag a check sets (a public attribute) stands in for it."""
    J = plant(4, 5, [900, 700, 500, 300], seed=2)
    est = JacobianEstimator(np.zeros((4, 5)), rho=0.9, detector=GapDetector())
    rng = np.random.default_rng(2)
    for _ in range(300):
        h = 0.01 * rng.normal(size=5)
        est.update(h, J @ h)
    det = est.detector
    assert det is not None and est.redundant_directions.shape[1] == 1
    det.unrenewed = True  # as after a check that could neither renew nor release
    N = est.redundant_directions[:, 0].copy()
    steps = est.steps
    blind = np.zeros(4, dtype=bool)
    walked = 0.0
    while est.redundant_directions.shape[1] and walked < 1.0:
        est.update(0.002 * N, np.full(4, np.nan), rows=blind)
        walked += 0.002
    assert est.steps == steps  # no update ...
    assert est.detections[-1].kind == "release"  # ... but the motion released the latch
    assert walked <= det.stale_along + 0.002 + 1e-12
    with pytest.raises(NonFiniteError):  # the motion of a step without data is checked
        est.update(np.full(5, np.nan), np.zeros(4), rows=blind)
