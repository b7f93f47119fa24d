"""Run summaries: angles between subspaces, settle times, RMS windows, the table."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from sparedof.log import Detection, Log, LogRecorder
from sparedof.report import (
    format_table,
    principal_angle_deg,
    rms_after,
    settle_time,
    summarize,
    summarize_run,
)


def test_principal_angle_against_a_rotation() -> None:
    a = np.array([[1.0], [0.0], [0.0]])
    for deg in (0.0, 3.0, 30.0, 89.0):
        r = math.radians(deg)
        b = np.array([[math.cos(r)], [math.sin(r)], [0.0]]) * 5.0  # scale does not matter
        assert principal_angle_deg(a, b) == pytest.approx(deg, abs=1e-6)
    assert principal_angle_deg(a, -a) == pytest.approx(0.0, abs=1e-6)  # a line, not a vector
    plane = np.eye(3)[:, :2]
    tilted = np.array([[1.0, 0.0], [0.0, math.cos(0.2)], [0.0, math.sin(0.2)]])
    assert principal_angle_deg(plane, tilted) == pytest.approx(math.degrees(0.2), abs=1e-6)
    assert principal_angle_deg(a, plane) == pytest.approx(0.0, abs=1e-6)  # a line in it
    assert principal_angle_deg(np.array([[0.0], [0.0], [1.0]]), plane) == pytest.approx(90.0)
    assert principal_angle_deg(tilted, a) == pytest.approx(0.0, abs=1e-6)
    assert principal_angle_deg(np.zeros((3, 0)), a) is None


def test_settle_time_and_rms_window() -> None:
    t = np.arange(10) * 0.5
    y = np.array([1.0, 0.5, 0.02, 0.0, 0.03, 0.005, 0.0, 0.001, 0.0, 0.0])
    assert settle_time(t, y, 0.0, 0.01) == pytest.approx(2.5)  # last exit at index 4
    assert settle_time(t, y, 0.0, 0.1) == pytest.approx(1.0)
    assert settle_time(t, y + 1.0, 0.0, 0.01) is None
    assert settle_time(t, np.r_[y[:-1], 1.0], 0.0, 0.01) is None  # leaves at the end
    e = np.c_[np.where(t < 1.0, 100.0, 3.0), np.where(t < 1.0, -100.0, -4.0)]
    assert rms_after(t, e, 1.0) == pytest.approx(math.sqrt((9 + 16) / 2))
    assert rms_after(t, e, 99.0) is None


def _toy_log(detect: bool) -> Log:
    """A 4-joint run in which theta3 decays to -pi/3 and a servo reports a detection."""
    rec = LogRecorder(4, 100, joint_names=["joint1", "joint2", "joint3", "joint4"])
    goal = -math.pi / 3
    true_n = np.array([0.0, -0.31, 0.67, -0.67])
    true_n /= np.linalg.norm(true_n)
    r = math.radians(2.0)
    other = np.array([1.0, 0.0, 0.0, 0.0])
    found = math.cos(r) * true_n + math.sin(r) * other
    for k in range(100):
        t = 0.1 * k
        q3 = goal + (math.pi / 6 - goal) * (math.exp(-(t - 3.0)) if t > 3.0 and detect else 1)
        err = np.full(8, 50.0 if t < 1.0 else 2.0)
        rec.record(
            t,
            np.array([0.0, -0.9, q3, 1.5]),
            np.zeros(4),
            {"servo": {"error": err, "rank": 3 if detect and t >= 3.0 else 4}},
        )
        if detect and k == 30:
            rec.detection(Detection("servo", k, t, "detect", found[:, None]))
    rec.meta["report"] = {
        "primary": "servo",
        "after_s": 1.0,
        "label": "case2" if detect else "case1",
        "joint_goals": [{"joint": "joint3", "target": goal, "tol": 0.01, "key": "theta3"}],
    }
    rec.meta["final"] = {
        "servo": {
            "redundant_directions": (found[:, None] if detect else np.zeros((4, 0))).tolist(),
            "true_null_space": true_n[:, None].tolist(),
        }
    }
    rec.meta["wall_time_s"] = 0.25
    return rec.finish()


def test_summary_of_a_run_with_a_detection() -> None:
    s = summarize_run(_toy_log(detect=True))
    assert s["steps"] == 100 and s["dt"] == pytest.approx(0.1)
    assert s["rms_image_error_px"] == pytest.approx(2.0)
    red = s["redundancy"]
    assert red["count"] == 1 and red["first_detection_s"] == pytest.approx(3.0)
    assert red["detection_times_s"] == [pytest.approx(3.0)]
    assert red["true_count"] == 1
    assert red["null_angle_deg"] == pytest.approx(2.0, abs=1e-6)
    assert s["theta3_final"] == pytest.approx(-math.pi / 3, abs=0.01)
    expected_settle = 3.0 + math.log((math.pi / 2) / 0.01)  # exp decay of a pi/2 error
    assert s["theta3_settle_time_s"] == pytest.approx(expected_settle, abs=0.1)
    assert s["wall_time_s"] == 0.25
    assert s["tasks"]["servo"]["redundancy"] == red


def test_summary_of_a_run_without_detection_and_json() -> None:
    summary = summarize({"case1": _toy_log(False), "case2": _toy_log(True)})
    s1 = summary["case1"]
    assert s1["redundancy"]["count"] == 0
    assert s1["redundancy"]["first_detection_s"] is None
    assert s1["redundancy"]["null_angle_deg"] is None
    assert s1["theta3_settle_time_s"] is None
    assert s1["theta3_final"] == pytest.approx(math.pi / 6)
    json.dumps(summary, allow_nan=False)  # strict JSON as it is
    table = format_table(summary)
    lines = table.splitlines()
    assert "case1" in lines[0] and "case2" in lines[0]
    row = next(line for line in lines if line.startswith("theta3 settles"))
    assert "never" in row
    row = next(line for line in lines if line.startswith("redundancy found"))
    assert "none" in row and "3.00" in row
    assert any(line.startswith("null-space angle") and "2.00" in line for line in lines)
    assert s1["redundancy"]["status"] is None  # no certified detector's status logged
    assert not any(line.startswith("detector status") for line in lines)
