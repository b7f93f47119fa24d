"""The command line: ``sparedof run``, ``sparedof paper``, ``sparedof bench`` and their errors."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from sparedof.cli import main
from sparedof.log import Log
from sparedof.scenario import find_task_file

PAPER = str(find_task_file("paper_4dof.py"))


def test_run_writes_json_with_the_per_task_fields(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "s.json"
    argv = ["run", PAPER, "--param", "case=2", "--param", "duration=3"]
    status = main([*argv, "--param", "dt=0.02", "--json", str(out), "--quiet"])
    assert status == 0
    captured = capsys.readouterr()
    assert captured.out == "" and captured.err == ""  # --quiet: no table, no bar
    summary = json.loads(out.read_text())
    assert list(summary) == ["case2"]
    s = summary["case2"]
    assert s["dt"] == pytest.approx(0.02) and s["steps"] == 150
    assert s["parameters"]["dt"] == 0.02 and s["parameters"]["case"] == "2"
    for key in ("wall_time_s", "rms_image_error_px", "theta3_final", "theta3_settle_time_s"):
        assert key in s
    for key in ("count", "first_detection_s", "null_angle_deg", "detection_times_s"):
        assert key in s["redundancy"]
    assert set(s["tasks"]) == {"joint_guard", "servo", "posture"}
    assert "rms_error" in s["tasks"]["posture"]


def test_run_prints_the_table_and_saves_runs(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = ["run", PAPER, "--param", "case=1", "--param", "duration=1.5"]
    assert main([*argv, "--param", "detector=pivot", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "case1" in out and "RMS image error" in out and "wall time" in out
    log = Log.load(tmp_path / "case1.npz")
    assert log.meta["parameters"]["detector"] == "pivot"
    assert (tmp_path / "summary.json").is_file()
    assert (tmp_path / "fig3.png").stat().st_size > 10_000


def test_run_errors_are_clear(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", PAPER, "--param", "detecter=gap", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "unknown parameter 'detecter'" in err and "'detector'" in err and "'dt'" in err
    assert main(["run", PAPER, "--param", "dt=fast", "--quiet"]) == 2
    assert "'dt'" in capsys.readouterr().err
    assert main(["run", PAPER, "--param", "detector=magic", "--quiet"]) == 2
    assert "['gap', 'pivot', 'certified']" in capsys.readouterr().err
    assert main(["run", PAPER, "--param", "dt", "--quiet"]) == 2
    assert "key=value" in capsys.readouterr().err
    assert main(["run", str(tmp_path / "nope.py")]) == 2
    assert "no scenario file" in capsys.readouterr().err


def test_paper_writes_everything(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["paper", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    for name in ("case1.npz", "case2.npz", "summary.json", "fig2.png", "fig3.png"):
        assert (tmp_path / name).is_file(), name
        assert name in out
    assert (tmp_path / "detection.png").is_file()
    assert (tmp_path / "playback.html").stat().st_size > 1000
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert set(summary) == {"case1", "case2"}
    for case in summary.values():
        assert case["dt"] == pytest.approx(0.033) and case["steps"] == round(50 / 0.033)
        assert case["wall_time_s"] > 0
    assert summary["case1"]["redundancy"]["count"] == 0
    assert summary["case2"]["redundancy"]["first_detection_s"] is not None
    assert abs(summary["case2"]["theta3_final"] + math.pi / 3) < 0.01
    assert "redundancy found at (s)" in out and "theta3 settles at (s)" in out


def test_bench_rejects_unknown_names(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "no_such_bench"]) == 2
    err = capsys.readouterr().err
    assert "no_such_bench" in err and "'paper'" in err


def test_run_with_live_view(capsys: pytest.CaptureFixture[str]) -> None:
    import urllib.request

    argv = ["run", PAPER, "--param", "case=2", "--param", "duration=0.3", "--viz", "--quiet"]
    argv += ["--viz-hold", "0"]  # else it stays open until Ctrl-C
    assert main(argv) == 0
    out = capsys.readouterr().out
    url = next(word for word in out.split() if word.startswith("http://127.0.0.1:"))
    # the command closes its live view when the run is over: nothing is left listening
    with pytest.raises(OSError):
        urllib.request.urlopen(url, timeout=2)


def test_scenario_report_is_printed_and_saved(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "cascade.json"
    argv = [
        "run",
        str(find_task_file("panda_cascade.py")),
        "--param",
        "duration=3",
        "--param",
        "solver=pinv",
    ]
    assert main([*argv, "--json", str(out)]) == 0
    assert "cascade of free dimensions 7 → 4" in capsys.readouterr().out
    (run,) = json.loads(out.read_text()).values()
    assert run["report"]["dims"][:2] == [7, 4]
    assert [lv["name"] for lv in run["report"]["levels"]] == ["hand", "hand2", "posture"]
