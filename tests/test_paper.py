"""The paper's experiment (tasks/paper_4dof.py) on a shortened run: what it must show.

Case 2 finds exactly one redundant direction once its estimate has converged,
spares it, and θ₃ settles at −π/3 while the image error stays as in case 1; the
detected null space ends near the true one. Case 1 finds nothing and θ₃ stays away.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from sparedof.features import paper_rig
from sparedof.log import Log
from sparedof.report import summarize_run
from sparedof.scenario import find_task_file, load_scenario

DURATION = 12.0  # s: detection (~2-3 s) and θ3's settling (a few s) fit in it
GOAL = -math.pi / 3


@pytest.fixture(scope="module")
def runs() -> dict[str, Log]:
    sf = load_scenario(find_task_file("paper_4dof.py"))
    scenario = sf.build({"duration": DURATION})
    return {run.name: run.execute(progress=False) for run in scenario.runs}


@pytest.fixture(scope="module")
def summary(runs: dict[str, Log]) -> dict[str, dict]:
    return {name: summarize_run(log) for name, log in runs.items()}


def test_both_cases_run_with_the_papers_settings(runs: dict[str, Log]) -> None:
    assert set(runs) == {"case1", "case2"}
    for log in runs.values():
        assert log.dt == pytest.approx(0.033)
        assert len(log) == round(DURATION / 0.033)
        params = log.meta["parameters"]
        assert params["rho"] == 0.8 and params["gain"] == 10.0 and params["damping"] == 20.0
        x = log.task("servo")
        assert x["x"].shape == (len(log), 8) and x["sigma"].shape == (len(log), 4)
        assert x["points_world"].shape == (len(log), 2, 3)
        assert x["targets_world"].shape == (len(log), 2, 3)
    # the servo starts from the paper's deliberately wrong estimate 100·[I; I]
    np.testing.assert_allclose(runs["case1"].task("servo")["sigma"][0], 100 * math.sqrt(2))


def test_case1_finds_nothing_and_theta3_stays_away(
    runs: dict[str, Log], summary: dict[str, dict]
) -> None:
    s = summary["case1"]
    assert runs["case1"].detections == []
    assert s["redundancy"]["count"] == 0 and s["redundancy"]["first_detection_s"] is None
    assert s["theta3_settle_time_s"] is None
    assert np.min(np.abs(runs["case1"].q[:, 2] - GOAL)) > 0.5  # never near −π/3


def test_case2_finds_one_direction_after_the_estimate_converged(
    runs: dict[str, Log], summary: dict[str, dict]
) -> None:
    log = runs["case2"]
    red = summary["case2"]["redundancy"]
    detects = [d for d in log.detections if d.kind == "detect"]
    assert len(detects) >= 1 and red["count"] == 1
    assert all(d.directions.shape[1] == 1 for d in detects)
    first = detects[0]
    assert 1.0 < first.t < 5.0  # "around 3 s" in the paper
    # converged: the estimate's three non-zero singular values match the true ones
    rig = paper_rig()
    true_s = np.linalg.svd(rig.features.jacobian(log.q[first.step]), compute_uv=False)
    est_s = log.task("servo")["sigma"][first.step - 1]
    np.testing.assert_allclose(est_s[:3], true_s[:3], rtol=0.25)


def test_case2_settles_theta3_and_keeps_the_image_error(summary: dict[str, dict]) -> None:
    s1, s2 = summary["case1"], summary["case2"]
    assert s2["theta3_settle_time_s"] is not None
    assert s2["theta3_settle_time_s"] < DURATION - 1.0
    assert abs(s2["theta3_final"] - GOAL) <= 0.01
    assert s2["rms_image_error_px"] <= 1.5 * s1["rms_image_error_px"]


def test_case2_null_space_ends_near_the_truth(
    runs: dict[str, Log], summary: dict[str, dict]
) -> None:
    red = summary["case2"]["redundancy"]
    assert red["true_count"] == 1
    assert red["null_angle_deg"] is not None and red["null_angle_deg"] < 5.0
    # the report's truth is Pinocchio's: recompute it independently at the last step
    log = runs["case2"]
    J = paper_rig().features.jacobian(log.q[-1])
    N = np.asarray(log.meta["final"]["servo"]["redundant_directions"])
    rel = np.linalg.norm(J @ N) / np.linalg.svd(J, compute_uv=False)[2]
    assert rel < math.sin(math.radians(5.0)) * 2  # |J n| small against σ3


def test_a_joint_fault_from_the_command_line_parameters() -> None:
    sf = load_scenario(find_task_file("paper_4dof.py"))
    params = {"case": "2", "duration": "2.0", "fault_joint": "joint2", "fault_at": "1.0"}
    (run,) = sf.build(params).runs
    log = run.execute(progress=False)
    k = round(1.0 / 0.033) + 1
    assert np.all(log.q[k:, 1] == log.q[k, 1])  # braked from the fault on
    assert not np.all(log.q[:k, 1] == log.q[0, 1])  # it moved before
    assert log.meta["events"] == [
        {
            "type": "JointFault",
            "t": 1.0,
            "joint": "joint2",
            "mode": "lock",
            "velocity": 0.0,
            "friction": 50.0,
        }
    ]
