"""sparedof.sim.latch_watch: the truth's checks of a latched null space, against hand-made
subspaces with known angles, and through a real run's summary."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from sparedof.scenario import load_scenario
from sparedof.sim.latch_watch import LatchWatch
from sparedof.sim.truth import TaskTruth
from sparedof.sweep.worker import scenario_summary
from sparedof.tasks.base import State

ROOT = Path(__file__).resolve().parents[1]


class _Features:
    """J = [I_2 0]: its null space is span(e3) in R^3, whatever q."""

    def __init__(self) -> None:
        self.calls = 0

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        self.calls += 1
        return np.hstack([np.eye(2), np.zeros((2, 1))])


class _Task:
    """A task whose latched directions the test sets (``directions``)."""

    name = "servo"

    def __init__(self) -> None:
        self.directions = np.zeros((3, 0))
        self.features = _Features()

    def null_space(self, state: State) -> np.ndarray:
        return self.directions


class _Other:
    name = "posture"

    def null_space(self, state: State) -> None:
        raise AssertionError("a task without truth is not watched")


def _watch(every: int = 5) -> tuple[LatchWatch, _Task]:
    task = _Task()
    truth = {"servo": TaskTruth("servo", features=task.features)}  # type: ignore[arg-type]
    return LatchWatch([task, _Other()], truth, every), task  # type: ignore[list-item]


def test_angles_counts_and_cadence() -> None:
    watch, task = _watch(every=4)
    q = np.zeros(3)
    watch.observe(0, State(0.0, q))  # nothing latched: no check
    assert task.features.calls == 0
    assert watch.results()["servo"]["worst_latched_angle_deg"] is None
    tilt = math.radians(3.0)
    task.directions = np.array([[math.sin(tilt)], [0.0], [math.cos(tilt)]])
    for k in range(1, 9):  # the same array: checked at k = 1 and 5 only
        watch.observe(k, State(0.1 * k, q))
    assert task.features.calls == 2
    res = watch.results()["servo"]
    assert math.isclose(res["worst_latched_angle_deg"], 3.0, rel_tol=1e-9)
    assert res["first_right_s"] == 0.1 and res["latched_checks"] == 2
    tilt = math.radians(12.0)  # a new array: checked at once
    task.directions = np.array([[0.0], [math.sin(tilt)], [math.cos(tilt)]])
    watch.observe(9, State(0.9, q))
    assert math.isclose(watch.results()["servo"]["worst_latched_angle_deg"], 12.0, rel_tol=1e-9)
    task.directions = np.eye(3)[:, 1:]  # two directions, the truth has one
    watch.observe(10, State(1.0, q))
    res = watch.results()["servo"]
    assert res["worst_latched_angle_deg"] == 90.0 and res["over_count"] is True
    assert res["max_latched_count"] == 2 and res["latched_checks"] == 4


def test_a_run_summary_carries_the_checks() -> None:
    sf = load_scenario(ROOT / "tasks" / "paper_4dof.py")
    summary, _ = scenario_summary(sf, {"case": "2", "duration": 4.0})
    red = summary["case2"]["redundancy"]
    assert red["count"] == 1 and red["true_count"] == 1
    assert red["latched_checks"] > 0 and red["max_latched_count"] == 1
    assert red["over_count"] is False
    # the worst check is at least as far as the end's angle (taken at the last step)
    assert red["worst_latched_angle_deg"] >= red["null_angle_deg"] - 1e-6
    assert red["first_right_s"] is not None and red["first_right_s"] >= red["first_detection_s"]
