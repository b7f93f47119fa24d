"""sparedof.sim.null_turn: the turn of the true null space over 1 s, against features whose
null space turns at a known rate, against scipy's principal angles on a real arm, and
through a real run's summary."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.linalg import subspace_angles

from sparedof.scenario import load_scenario
from sparedof.sim.null_turn import NullTurn
from sparedof.sim.truth import TaskTruth, true_null_space
from sparedof.sweep.worker import scenario_summary
from sparedof.tasks.base import State

ROOT = Path(__file__).resolve().parents[1]


class _Turning:
    """J(q) = [e1; (0, cos q0, −sin q0)]: null space span(0, sin q0, cos q0), turning
    with q0 exactly."""

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        c, s = math.cos(q[0]), math.sin(q[0])
        return np.array([[1.0, 0.0, 0.0], [0.0, c, -s]])


class _Task:
    name = "servo"


def _turn(features: object, horizon_s: float = 1.0, every: int = 5) -> NullTurn:
    truth = {"servo": TaskTruth("servo", features=features)}  # type: ignore[arg-type]
    return NullTurn([_Task()], truth, horizon_s, every)  # type: ignore[list-item]


def test_a_null_space_turning_at_a_known_rate() -> None:
    turn, dt, rate = _turn(_Turning()), 0.02, math.radians(3.0)  # 3°/s
    assert turn.results()["servo"]["true_null_turn_deg"] is None  # nothing sampled yet
    for k in range(151):  # 3 s: samples every 0.1 s, compared 1 s apart from t = 1 s on
        t = k * dt
        turn.observe(k, State(t, np.array([rate * t, 0.0, 0.0])))
    res = turn.results()["servo"]
    assert math.isclose(res["true_null_turn_deg"], 3.0, rel_tol=1e-9)
    assert math.isclose(res["true_null_turn_p90_deg"], 3.0, rel_tol=1e-9)
    assert res["true_null_turn_horizon_s"] == 1.0
    assert len(turn.angles("servo")) == 21  # t = 1.0, 1.1, ..., 3.0


def test_a_still_null_space_and_too_short_a_run() -> None:
    turn = _turn(_Turning())
    for k in range(200):
        turn.observe(k, State(0.02 * k, np.array([0.4, 0.0, 0.0])))
    assert turn.results()["servo"]["true_null_turn_deg"] == pytest.approx(0.0, abs=1e-6)
    short = _turn(_Turning())
    for k in range(40):  # 0.8 s < the horizon
        short.observe(k, State(0.02 * k, np.array([0.01 * k, 0.0, 0.0])))
    assert short.results()["servo"]["true_null_turn_deg"] is None


def test_on_a_real_arm_against_scipy_principal_angles() -> None:
    """The paper arm's features along a scripted path: each sampled angle is scipy's
    largest principal angle between the true null spaces 1 s apart."""
    sf = load_scenario(ROOT / "tasks" / "paper_4dof.py")
    (run,) = [r for r in sf.build(sf.resolve({"case": "2"})).runs if r.name == "case2"]
    features = run.simulation.truth["servo"].features
    q0 = np.asarray(run.simulation.q0, float)
    path = [q0 + 0.3 * np.sin([0.5 * t, 0.7 * t, 1.1 * t, 0.3 * t]) for t in np.arange(0, 3, 0.02)]
    turn = _turn(features)
    for k, q in enumerate(path):
        turn.observe(k, State(0.02 * k, q))
    got = turn.angles("servo")
    nulls = [true_null_space(np.asarray(features.jacobian(q), float)) for q in path[::5]]
    want = [math.degrees(subspace_angles(nulls[i], nulls[i - 10]).max()) for i in range(10, 30)]
    assert len(got) == len(want) and np.allclose(got, want, atol=1e-6)
    assert max(want) > 0.5  # the path does turn it


def test_a_run_summary_carries_the_turn() -> None:
    sf = load_scenario(ROOT / "tasks" / "paper_4dof.py")
    summary, _ = scenario_summary(sf, {"case": "2", "duration": 3.0})
    red = summary["case2"]["redundancy"]
    assert red["true_null_turn_horizon_s"] == 1.0
    assert 0.0 < red["true_null_turn_deg"] <= red["true_null_turn_p90_deg"] < 90.0
