"""sparedof.sweep: points, records, table and a real local Dask cluster (in-process)."""

from __future__ import annotations

import csv
import json
import statistics
from pathlib import Path

import pytest

from sparedof.errors import ParameterNotFound, ScenarioError
from sparedof.scenario import load_scenario
from sparedof.sweep import SweepEngineError, parse_grid, parse_seeds, run_sweep
from sparedof.sweep.points import expand
from sparedof.sweep.store import SweepStore
from sparedof.sweep.table import flatten, group_medians, to_markdown

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "tasks" / "paper_4dof.py"

# a scenario around the paper's case 2: ``broken`` raises in build (a failing run),
# ``hold_s`` makes a run take at least that long (a slow run to interrupt)
WRAPPER = f"""
import time
from sparedof.scenario import load_scenario

PAPER = load_scenario({str(PAPER)!r})
PARAMETERS = {{"noise_px": 0.0, "seed": 0, "duration": 1.5, "broken": -1, "hold_s": 0.0}}


def build(params):
    if params["seed"] == params["broken"]:
        raise ValueError(f"seed {{params['seed']}} is broken on purpose")
    time.sleep(params["hold_s"])
    return PAPER.build({{"case": "2", "duration": params["duration"],
                        "noise_px": params["noise_px"], "seed": params["seed"]}})
"""


def wrapper(folder: Path) -> Path:
    path = folder / "wrapped.py"
    path.write_text(WRAPPER)
    return path


def test_parse_grid_and_seeds() -> None:
    assert parse_grid(["noise_px=0, 0.1,0.3", "gap=0.1"]) == {
        "noise_px": ["0", "0.1", "0.3"],
        "gap": ["0.1"],
    }
    assert parse_seeds("0:4") == [0, 1, 2, 3]
    assert parse_seeds("7") == [7]
    assert parse_seeds("1,5,1") == [1, 5]
    assert parse_seeds(None) is None
    for bad in (["noise_px"], ["=1"], ["x="], ["x=1", "x=2"]):
        with pytest.raises(ScenarioError, match="--grid"):
            parse_grid(bad)
    for bad in ("a:b", "3:3", "-1"):
        with pytest.raises(ScenarioError, match="--seeds"):
            parse_seeds(bad)


def test_points_are_typed_ordered_and_stable() -> None:
    sf = load_scenario(PAPER)
    points = expand(sf, {"noise_px": ["0", "0.10", "0.1"]}, {"case": "2"}, [0, 1])
    # 0.10 and 0.1 are one value once parsed: 2 values x 2 seeds
    assert [(p.grid["noise_px"], p.seed) for p in points] == [
        (0.0, 0),
        (0.0, 1),
        (0.1, 0),
        (0.1, 1),
    ]
    assert [p.index for p in points] == [0, 1, 2, 3]
    assert points[2].parameters["noise_px"] == 0.1 and points[2].parameters["case"] == "2"
    again = expand(sf, {"noise_px": [0.1, 0.0]}, {"case": "2"}, [1, 0])
    assert {p.id for p in again} == {p.id for p in points}
    assert len({p.id for p in points}) == 4
    with pytest.raises(ParameterNotFound, match="noise"):
        expand(sf, {"nosie_px": ["0"]})
    with pytest.raises(ScenarioError, match="both"):
        expand(sf, {"noise_px": ["0"]}, {"noise_px": "0"})
    with pytest.raises(ScenarioError, match="seed"):
        expand(sf, {}, {"seed": "1"}, [0])
    with pytest.raises(ScenarioError, match="case"):
        expand(sf, {"case": ["3"]})


def test_table_groups_and_medians() -> None:
    def rec(i: int, noise: float, status: str, rms: float | None) -> dict:
        summary = None
        if status == "ok":
            summary = {"case2": {"rms_image_error_px": rms, "redundancy": {"count": 1}}}
        return {
            "id": f"r-{i}",
            "index": i,
            "status": status,
            "grid": {"noise_px": noise},
            "seed": i,
            "wall_time_s": 0.1,
            "error": None if status == "ok" else "ValueError: x",
            "summary": summary,
        }

    records = [rec(0, 0.0, "ok", 1.0), rec(1, 0.0, "ok", 3.0), rec(2, 0.0, "ok", 10.0)]
    records += [rec(3, 0.5, "ok", 2.0), rec(4, 0.5, "failed", None)]
    rows = flatten(records, ["noise_px"])
    assert [r["run"] for r in rows] == ["case2", "case2", "case2", "case2", ""]
    assert rows[0]["redundancy.count"] == 1
    groups = group_medians(rows, ["noise_px"], ["rms_image_error_px"])
    assert groups[0]["rms_image_error_px"] == statistics.median([1.0, 3.0, 10.0])
    assert (groups[1]["runs"], groups[1]["ok"], groups[1]["failed"]) == (2, 1, 1)
    assert groups[1]["rms_image_error_px"] == 2.0 and groups[1]["rms_image_error_px#"] == 1
    md = to_markdown(rows, ["noise_px"], ["rms_image_error_px", "absent"], "t")
    assert "| 0.5 | 2 | 1 | 1 | 2 (1) |" in md
    assert "absent" not in md and "r-4 (failed): ValueError: x" in md


def _table(out: Path) -> list[dict[str, str]]:
    with (out / "sweep.csv").open() as fh:
        return list(csv.DictReader(fh))


def test_local_sweep_records_failures_resumes_and_keeps_logs(tmp_path: Path) -> None:
    scenario = wrapper(tmp_path)
    out = tmp_path / "sweep"
    kwargs = {
        "grid": {"noise_px": [0.0, 0.3]},
        "params": {"broken": 2},
        "seeds": "0:3",
        "workers": 2,
        "keep_logs": True,
    }
    first = run_sweep(scenario, out, **kwargs)
    assert (first.ran, first.skipped, first.failed) == (6, 0, 2)
    rows = _table(out)
    assert [(r["noise_px"], r["seed"]) for r in rows] == [
        (n, s) for n in ("0.0", "0.3") for s in ("0", "1", "2")
    ]
    bad = [r for r in rows if r["seed"] == "2"]
    assert all(r["status"] == "failed" and "broken on purpose" in r["error"] for r in bad)
    good = [r for r in rows if r["seed"] != "2"]
    assert all(r["status"] == "ok" and r["run"] == "case2" for r in good)
    assert all(float(r["rms_image_error_px"]) > 0 for r in good)
    record = json.loads((out / "runs" / f"{good[0]['point']}.json").read_text())
    assert record["parameters"]["noise_px"] == 0.0 and record["seed"] == 0
    assert record["summary"]["case2"]["steps"] == 45  # 1.5 s at 33 ms
    assert len(list((out / "logs").glob("*.npz"))) == 4
    assert (out / "sweep.png").stat().st_size > 1000
    md = (out / "sweep.md").read_text()
    assert "| 0.3 | case2 | 2 | 2 | 0 |" in md and "| 0.3 |  | 1 | 0 | 1 |" in md
    # the same sweep again: nothing runs (failures of the scenario are complete too)
    again = run_sweep(scenario, out, **kwargs)
    assert (again.ran, again.skipped) == (0, 6)
    assert _table(out) == rows
    # a bigger grid in the same folder runs only the new points
    kwargs["grid"] = {"noise_px": [0.0, 0.3, 0.5]}
    more = run_sweep(scenario, out, **kwargs)
    assert (more.ran, more.skipped, len(more.rows)) == (3, 6, 9)


def test_lost_records_run_again(tmp_path: Path) -> None:
    scenario = wrapper(tmp_path)
    out = tmp_path / "sweep"
    first = run_sweep(scenario, out, seeds="0:2", workers=1)
    store = SweepStore(out)
    lost = dict(first.records[1], status="lost", error="KilledWorker: ...", summary=None)
    store.write_record(lost)
    assert not store.is_complete(lost["id"]) and store.is_complete(first.records[0]["id"])
    again = run_sweep(scenario, out, seeds="0:2", workers=1)
    assert (again.ran, again.skipped, again.failed) == (1, 1, 0)


def test_engine_errors_are_typed(tmp_path: Path) -> None:
    with pytest.raises(SweepEngineError, match="cannot reach"):
        run_sweep(
            PAPER,
            tmp_path / "a",
            scheduler="tcp://127.0.0.1:9",
            seeds="0:1",
            connect_timeout_s=1.0,
        )
    with pytest.raises(SweepEngineError, match="--workers"):
        run_sweep(PAPER, tmp_path / "b", scheduler="tcp://127.0.0.1:9", workers=2)


def test_progress_line_counts_and_draws_only_when_asked() -> None:
    import io

    from sparedof.sweep.progress import SweepProgress

    stream = io.StringIO()  # not a terminal: nothing unless forced
    quiet = SweepProgress(5, skipped=2, stream=stream)
    quiet.update(True)
    quiet.close()
    assert stream.getvalue() == ""
    shown = SweepProgress(5, skipped=2, enabled=True, stream=stream)
    shown.update(True)
    shown.update(False)
    shown.close()
    last = stream.getvalue().rstrip("\n").split("\r")[-1]
    assert last.startswith("sweep 4/5 done (2 resumed), 1 failed, ")
    assert "runs/s" in last and "left" in last and stream.getvalue().endswith("\n")
