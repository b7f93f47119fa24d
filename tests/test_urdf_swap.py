"""URDF swap-in: the same scenario file, no code change, on four robots; clear errors.

Shortened runs (10 s of simulated time: identification, detection, two turns of the circle).
Each must find n − 3 redundant directions, within 5° of Pinocchio's null space.
"""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from sparedof import errors
from sparedof.report import summarize_run
from sparedof.robot import example_robot_data_dir
from sparedof.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "tasks" / "urdf_swap.py"
UR5 = example_robot_data_dir() / "ur_description" / "urdf" / "ur5_robot.urdf"
PANDA = example_robot_data_dir() / "panda_description" / "urdf" / "panda.urdf"


@pytest.fixture(scope="module")
def swap():
    return load_scenario(SCENARIO)


def _run(swap, **params):
    params.setdefault("duration", 10.0)
    (run,) = swap.build(params).runs
    log = run.execute(progress=False)
    log.meta["_robot"] = run.simulation.robot  # for the limit checks below (not saved)
    return log, summarize_run(log)


CASES = {
    "panda": {"urdf": "panda", "tool_frame": "panda_hand_tcp"},
    "ur5": {"urdf": str(UR5), "tool_frame": "tool0"},
    "prismatic5": {
        "urdf": str(ROOT / "robots/prismatic5/prismatic5.urdf"),
        "tool_frame": "tool",
        "q0": "0,0.15,-0.3,0.1,0.6",
    },
    "chain7": {"urdf": str(ROOT / "robots/chains/chain7.urdf"), "tool_frame": "tool"},
}


@pytest.mark.parametrize("case", list(CASES))
def test_finds_n_minus_3_directions(swap, case: str) -> None:
    log, summary = _run(swap, **CASES[case])
    n = log.q.shape[1]
    red = summary["redundancy"]
    assert red["true_count"] == n - 3
    assert red["count"] == n - 3, red
    assert red["null_angle_deg"] < 5.0
    # the servo tracks: RMS error after detection well below the circle's size in px
    assert summary["rms_image_error_px"] < 10.0
    # joint limits held all along
    robot = log.meta["_robot"]
    assert np.all(log.q >= robot.q_min - 1e-6) and np.all(log.q <= robot.q_max + 1e-6)


def test_prismatic_continuous_and_fixed_joints_are_handled(swap) -> None:
    log, _ = _run(swap, **CASES["prismatic5"], duration=3.0)
    assert log.joint_names == ["yaw", "lift", "pitch", "telescope", "wrist"]
    lift = log.q[:, 1]
    assert (lift >= -1e-9).all() and (lift <= 0.4 + 1e-9).all()  # prismatic limits, m


def test_locked_joint_removes_a_direction(swap) -> None:
    locked = "panda_finger_joint1,panda_finger_joint2,panda_joint7"
    log, summary = _run(swap, urdf=str(PANDA), tool_frame="panda_hand_tcp", locked=locked)
    assert log.q.shape[1] == 6
    assert summary["redundancy"]["count"] == 3


def test_package_dirs_and_q0_are_passed_through(swap) -> None:
    share = example_robot_data_dir().parent.parent  # holds example-robot-data/robots/...
    q0 = "0,-1.2,1.5,-1.9,-1.57,0"
    (run,) = swap.build(
        {"urdf": str(UR5), "tool_frame": "tool0", "package_dirs": str(share), "q0": q0}
    ).runs
    robot = run.simulation.robot
    assert robot.describe()["package_dirs"] == [str(share)]
    np.testing.assert_allclose(run.simulation.q0, [0, -1.2, 1.5, -1.9, -1.57, 0])
    with pytest.raises(errors.ShapeError, match="q0"):
        swap.build({"urdf": str(UR5), "tool_frame": "tool0", "q0": "0,1"})


def test_missing_tool_frame_lists_the_frames(swap) -> None:
    with pytest.raises(errors.FrameNotFound) as info:
        swap.build({"urdf": str(UR5), "tool_frame": "tool1"})
    assert "tool0" in str(info.value) and "tool1" in str(info.value)


def test_fewer_than_3_joints(swap, tmp_path: Path) -> None:
    spec = importlib.util.spec_from_file_location("gen", ROOT / "robots/chains/generate.py")
    assert spec is not None and spec.loader is not None
    gen = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(gen)
    urdf = tmp_path / "chain2.urdf"
    urdf.write_text(gen.chain_urdf(2))
    with pytest.raises(errors.ConfigurationError, match="at least 3 joints"):
        swap.build({"urdf": str(urdf), "tool_frame": "tool"})
    # locking one joint of a 3-joint chain is the same error, naming what is left
    urdf3 = tmp_path / "chain3.urdf"
    urdf3.write_text(gen.chain_urdf(3))
    with pytest.raises(errors.ConfigurationError, match=r"\['joint1', 'joint3'\]"):
        swap.build({"urdf": str(urdf3), "tool_frame": "tool", "locked": "joint2"})


def test_command_line_json(tmp_path: Path) -> None:
    out = tmp_path / "summary.json"
    urdf = ROOT / "robots/chains/chain7.urdf"
    params = [f"urdf={urdf}", "tool_frame=tool", "duration=5"]
    cmd = [sys.executable, "-m", "sparedof.cli", "run", str(SCENARIO), "--quiet"]
    for p in params:
        cmd += ["--param", p]
    cmd += ["--json", str(out)]
    result = subprocess.run(cmd, capture_output=True, text=True, cwd=tmp_path, timeout=120)
    assert result.returncode == 0, result.stderr
    (summary,) = json.loads(out.read_text()).values()
    assert summary["redundancy"]["count"] == 4
    assert summary["redundancy"]["null_angle_deg"] is not None
    bad = subprocess.run(
        [*cmd[:-2], "--param", "tool_frame=nope"], capture_output=True, text=True, timeout=120
    )
    assert bad.returncode == 2
    assert "unknown frame 'nope'" in bad.stderr and "'tool'" in bad.stderr


def test_the_summary_says_why_nothing_more_is_spared(swap) -> None:
    """A run that finds nothing says why: the certified detector's status at the end (the
    same as the live estimator's), the share of steps per reason, and σ̂ (px)."""
    from sparedof.estimation import STATUS_REASONS
    from sparedof.report import format_table

    params = {"urdf": str(ROOT / "robots/chains/chain28.urdf"), "tool_frame": "tool"}
    (run,) = swap.build({**params, "noise_px": 0.1, "duration": 4.0}).runs
    log = run.execute(progress=False)
    summary = summarize_run(log)
    status = summary["redundancy"]["status"]
    (servo,) = [t for t in run.simulation.stack.tasks if t.name == "servo"]
    live = servo.estimator.status
    assert summary["redundancy"]["count"] == 0  # 25 directions are not certified in 4 s
    assert status["reason"] == live["reason"] and status["reason"] != "latched"
    assert status["evidence_noise_px"] == pytest.approx(float(live["noise"] or 0.0))
    assert set(status["share"]) <= set(STATUS_REASONS) and "no evidence yet" in status["share"]
    assert sum(status["share"].values()) == pytest.approx(1.0)
    row = next(r for r in format_table({"c": summary}).splitlines() if r.startswith("detector"))
    assert row.endswith(f"{status['reason']} (σ̂ {status['evidence_noise_px']:.2f} px)")
    json.dumps(summary, allow_nan=False)
