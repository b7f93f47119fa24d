"""The Panda cascade (shortened): on the library's defaults it spares nothing wrong; with the
tuned gap detector 7 → 4 → 2 → 0, both resolutions; unknown is not redundant."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from sparedof import errors
from sparedof.estimation import JacobianEstimator
from sparedof.scenario import load_scenario
from sparedof.tasks.base import State
from sparedof.tasks.probe import Probe

ROOT = Path(__file__).resolve().parents[1]
DURATION = 7.0  # s: 1 s probe, detection at ~2.1 s, then a turn of the circle


@pytest.fixture(scope="module")
def cascade():
    return load_scenario(ROOT / "tasks" / "panda_cascade.py")


@pytest.fixture(scope="module")
def logs(cascade):
    """The tuned gap detector (GAP_TUNED), both resolutions."""
    scenario = cascade.build({"duration": DURATION, **cascade.module.GAP_TUNED})
    out = {}
    for run in scenario.runs:
        log = run.execute(progress=False)
        log.meta["_robot"] = run.simulation.robot
        out[run.name] = log
    return out


@pytest.mark.parametrize("solver", ["pinv", "qp"])
def test_cascade_of_dimensions(cascade, logs, solver: str) -> None:
    log = logs[solver]
    rep = cascade.module.cascade_report(log)
    assert rep["dims"] == [7, 4, 2, 0]
    hand, hand2, posture = rep["levels"]
    # level 1 found 4 directions by itself, within 5° of Pinocchio's null space
    assert (hand["given"], hand["count"], hand["true_count"]) == (7, 4, 4)
    assert hand["angle_deg"] < 5.0
    assert hand["first_detection_s"] == pytest.approx(2.1, abs=0.5)
    assert hand["releases"] == 0
    # level 2 acts in those 4 and finds its own 2 within them
    assert (hand2["given"], hand2["count"], hand2["true_count"]) == (4, 2, 2)
    assert hand2["angle_deg"] < 5.0
    assert posture["given"] == 2 and posture["count"] == 0


@pytest.mark.parametrize("solver", ["pinv", "qp"])
def test_every_level_converges_and_limits_hold(cascade, logs, solver: str) -> None:
    log = logs[solver]
    t = log.t
    on = log.meta["probe_time_s"]
    for name in ("hand", "hand2"):
        e = np.linalg.norm(log.tasks[name]["error"], axis=1)
        # after the transient the error stays at the tracking lag of a P loop (‖e‖, px;
        # about 2·|ẋ_d|/K for the circle), with no growth
        late = e[t > on + 2.0]
        assert late.max() < 35.0, name
        assert np.sqrt(np.mean(late**2)) < 25.0, name
        last = e[t > t[-1] - 1.0]
        assert last.max() < 1.3 * np.median(late), name
    # the posture error shrinks once it has room; it acts only in the 2 directions
    # left, so it cannot reach its goal, only get closer (rad)
    start = np.linalg.norm(np.subtract(cascade.module.POSTURE_GOAL, cascade.module.Q0))
    p = np.linalg.norm(log.tasks["posture"]["error"], axis=1)[t > on + 2.0]
    assert np.median(p) < 0.9 * start and p.max() < start
    robot = log.meta["_robot"]
    assert np.all(log.q >= robot.q_min - 1e-9) and np.all(log.q <= robot.q_max + 1e-9)


def test_pinv_and_qp_agree_when_no_limit_binds(logs) -> None:
    # the same commands up to the detections (no limit binds); after them, the
    # closed loops may part by solver tolerances, but reach the same cascade
    pinv, qp = logs["pinv"], logs["qp"]
    first = min(d.t for d in pinv.detections)
    before = pinv.t < first
    np.testing.assert_allclose(pinv.q[before], qp.q[before], atol=1e-6)
    np.testing.assert_array_equal(
        pinv.tasks["cascade"]["dims"][-1], qp.tasks["cascade"]["dims"][-1]
    )


def test_without_probe_unknown_directions_are_kept(cascade) -> None:
    """A 4×7 prior cannot drive 3 directions; the gate keeps them: level 1 spares only 1."""
    params = {"duration": 4.0, "probe": False, "solver": "pinv", **cascade.module.GAP_TUNED}
    (run,) = cascade.build(params).runs
    log = run.execute(progress=False)
    rep = cascade.module.cascade_report(log)
    hand = rep["levels"][0]
    assert 0 < hand["count"] < 4
    est = run.simulation.stack.task("hand").estimator
    assert est.unknown_directions.shape[1] + hand["count"] >= 4
    assert hand["angle_deg"] < 10.0  # what it does spare is truly redundant


def test_on_the_library_defaults_nothing_wrong_is_spared(cascade) -> None:
    """detector=certified (the default; tests/test_defaults.py checks the estimators are the
    library's): the hand level finds its 4 directions, and what is spared is never more
    than the truth nor 10° from it (the issue's "wrong")."""
    (run,) = cascade.build({"duration": 4.0, "solver": "pinv"}).runs
    log = run.execute(progress=False)
    rec = log.tasks["cascade"]
    latched = rec["count"][:, :2] > 0
    assert rec["count"][:, 0].max() == rec["true_count"][:, 0].max() == 4
    assert np.all(rec["count"][:, :2] <= rec["true_count"][:, :2])
    assert np.all(rec["angle"][:, :2][latched] < 10.0)
    assert np.median(rec["angle"][:, 0][latched[:, 0]]) < 3.0


def test_figure_and_printout(cascade, logs, tmp_path: Path) -> None:
    (path,) = cascade.module.figures(logs, tmp_path)
    assert path.name == "cascade.png" and path.stat().st_size > 20_000
    name, log = next(iter(logs.items()))
    text = cascade.module.format_report(name, cascade.module.report(log))
    assert "7 → 4 → 2 → 0" in text and "hand2" in text


def test_probe_excites_every_direction_then_steps_aside() -> None:
    n = 5
    prior = np.hstack([np.eye(2), np.zeros((2, 3))])  # drives 2 of the 5 directions
    # P0 large against |Δθ|² (the probe's steps are ~4 mrad); no detection in this test
    est = JacobianEstimator(prior, P0=1e4 * np.eye(n), detector="gap", min_steps=10**6)
    probe = Probe(est, amplitude=0.2, frequency=2.0, directions="all", threshold=3.0)
    rng = np.random.default_rng(0)
    J = rng.normal(size=(2, n))
    q, dt = np.zeros(n), 0.02
    for k in range(400):
        state = State(k * dt, q.copy())
        probe.observe(state)
        Jp, e = probe.jacobian(state), probe.error(state)
        v = Jp.T @ e  # the probe alone: v = V Vᵀ a s(t)
        if not probe.active:
            break
        est.update(v * dt, J @ (v * dt))
        q += v * dt
    assert not probe.active and probe.finished_at is not None
    assert np.linalg.eigvalsh(est.excitation).min() >= 3.0
    state = State(probe.finished_at + dt, q)
    probe.observe(state)
    assert probe.jacobian(state).shape == (1, n) and not probe.jacobian(state).any()
    # what the probe taught the estimator is the truth, on all 5 directions
    np.testing.assert_allclose(est.J, J, atol=1e-3)


def test_probe_bad_input() -> None:
    with pytest.raises(errors.ConfigurationError, match="no detector"):
        Probe(JacobianEstimator(np.eye(2)))
    est = JacobianEstimator(np.eye(2), detector="gap")
    with pytest.raises(errors.ConfigurationError, match="amplitude"):
        Probe(est, amplitude=-1.0)
    with pytest.raises(errors.ConfigurationError, match="directions"):
        Probe(est, directions="some")


def test_angle_deg_against_hand_computed_cases(cascade) -> None:
    angle = cascade.module.angle_deg
    e = np.eye(3)
    a = np.array([[np.cos(0.3)], [np.sin(0.3)], [0.0]])
    assert angle(e[:, :1], a) == pytest.approx(np.degrees(0.3))  # two lines, 0.3 rad apart
    assert angle(a, e[:, :2]) == pytest.approx(0.0, abs=1e-5)  # a line inside a plane
    assert angle(e[:, 2:], e[:, :2]) == pytest.approx(90.0)  # orthogonal to it
    assert np.isnan(angle(e[:, :2], e[:, :1]))  # more detected than the truth holds


def test_recorder_commands_nothing(logs) -> None:
    log = logs["pinv"]
    rec = log.tasks["cascade"]
    assert set(rec) >= {"dims", "given", "count", "true_count", "angle"}
    # the free spaces nest: each level is given what the one above left
    np.testing.assert_array_equal(rec["given"][:, 1:], rec["dims"][:, :-1])
