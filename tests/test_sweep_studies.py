"""The studies of many runs (bench_noise, bench_faults, bench_faults_joint) run through
``sparedof.sweep``: their --quick paths on one real local Dask cluster (two worker
processes on 127.0.0.1, given to each as --scheduler), and the sweep's ``measure``."""

from __future__ import annotations

import json
import math
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from sparedof.errors import ScenarioError
from sparedof.scenario import load_scenario
from sparedof.sweep import run_sweep
from sparedof.sweep.points import point_id
from sparedof.sweep.table import flatten
from sparedof.sweep.worker import scenario_summary

ROOT = Path(__file__).resolve().parents[1]
TRACKED = ROOT / "benchmarks" / "RESULTS.md"


@pytest.fixture(scope="module")
def scheduler() -> Iterator[str]:
    from sparedof.sweep.engine import cluster_client

    with cluster_client(workers=2, quiet=True) as client:
        yield str(client.scheduler.address)


@pytest.fixture
def bench_out(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """Benchmarks write tmp_path/RESULTS.md, in quick mode, never the tracked file."""
    monkeypatch.setenv("SPAREDOF_BENCH_OUT", str(tmp_path))
    monkeypatch.setenv("SPAREDOF_BENCH_QUICK", "1")
    monkeypatch.delenv("SPAREDOF_BENCH_RECORD", raising=False)
    return tmp_path


def _section(out: Path, name: str) -> str:
    text = (out / "RESULTS.md").read_text()
    return text.split(f"<!-- bench:{name} -->", 1)[1].split(f"<!-- /bench:{name} -->", 1)[0]


def _records(folder: Path) -> list[dict[str, Any]]:
    return [json.loads(p.read_text()) for p in sorted(folder.glob("**/runs/*.json"))]


def test_noise_quick_runs_through_the_sweep(scheduler: str, bench_out: Path) -> None:
    from benchmarks.bench_noise import main

    before = TRACKED.read_bytes()
    main(["--quick", "--scheduler", scheduler, "--out", str(bench_out / "runs")])
    records = _records(bench_out / "runs")
    assert len(records) == 3 and all(r["status"] == "ok" for r in records)
    measured = [r["summary"]["case2"]["measure"] for r in records]
    assert all(m["info_p95"] >= m["info_median"] >= 0.0 for m in measured)
    told = [r for r in records if r["parameters"]["estimator_noise_px"] > 0]
    assert [r["summary"]["case2"]["measure"]["noise_est"] for r in told] == [0.1]
    section = _section(bench_out, "noise")
    assert "| 33 ms | 0 | defaults | 2.67 s | d2.67s/k1 | 1 |" in section  # the paper's detection
    assert "| 33 ms | 0.1 px | noise given |" in section and "| 33 ms | 0.1 px | " in section
    assert "3 runs" in section and "Quick smoke run" in section
    assert TRACKED.read_bytes() == before


def test_faults_quick_runs_through_the_sweep(scheduler: str, bench_out: Path) -> None:
    from benchmarks.bench_faults import main

    main(["--quick", "--scheduler", scheduler, "--out", str(bench_out / "runs")])
    records = _records(bench_out / "runs")
    assert sorted((r["seed"], r["parameters"].get("outliers")) for r in records) == [
        (0, 0.0),
        (0, 0.05),
        (1, 0.05),
    ]
    for rec in records:
        m = rec["summary"]["case2"]["measure"]
        assert rec["status"] == "ok" and m["rms"] > 0 and m["true_count"] == 1
        assert m["worst_deg"] >= 0 and isinstance(m["strict"], bool)
    section = _section(bench_out, "faults")
    assert "| paper | clean |" in section and "| paper | outliers 5 % at 300 px |" in section
    clean = next(line for line in section.splitlines() if line.startswith("| paper | clean |"))
    assert "wrong sparing 0/1" in clean and "detected 1/1 (median 2.67 s)" in clean
    assert "wrong sparing " in section.split("outliers 5 % at 300 px |", 1)[1]


def test_faults_joint_quick_runs_through_the_sweep(scheduler: str, bench_out: Path) -> None:
    from benchmarks.bench_faults_joint import main

    main(["--quick", "--scheduler", scheduler, "--out", str(bench_out / "runs")])
    records = _records(bench_out / "runs")
    assert len(records) == 3 and all(r["status"] == "ok" for r in records)
    section = _section(bench_out, "faults_joint")
    assert "| case | RMS 5–8 s (px) | RMS 18–20 s (px) | ratio |" in section
    row = next(line for line in section.splitlines() if line.startswith("| joint2 locked |"))
    assert "joint2 8." in row  # the guard held joint 2 from just after the fault at 8 s
    lines = section.splitlines()
    unguarded = next(line for line in lines if line.startswith("| joint2 locked, no guard |"))
    assert float(unguarded.split("|")[4]) > 1.5  # without the guard the error grows
    assert "| control step (paper stack) | guard, joint2 held |" in section


# ------------------------------------------------------------------ the sweep's measure
def steps_and_first_q(run: Any, parameters: dict[str, Any]) -> Any:
    """A measure: the run's steps and q₀[1] read after the run; the seed it was given."""
    seed = parameters["seed"]

    def finish(log: Any) -> dict[str, Any]:
        return {"steps": len(log), "q1_start": float(log.q[0, 1]), "seed": seed}

    return finish


def test_a_measure_joins_the_summary_the_table_and_the_ids(tmp_path: Path) -> None:
    from test_sweep import wrapper

    sf = load_scenario(wrapper(tmp_path))
    params = sf.resolve({"seed": 3})
    summary, _ = scenario_summary(sf, params, steps_and_first_q)
    m = summary["case2"]["measure"]
    assert m == {"steps": 45, "q1_start": pytest.approx(-0.918, abs=1e-3), "seed": 3}
    rec = {"id": "r-x", "status": "ok", "grid": {}, "seed": 3, "summary": summary}
    (row,) = flatten([rec], [])
    assert row["measure.steps"] == 45 and row["measure.seed"] == 3
    name = f"{__name__}:steps_and_first_q"
    assert point_id("s", params) != point_id("s", params, name)
    assert point_id("s", params, None) == point_id("s", params)  # ids without one unchanged
    with pytest.raises(ScenarioError, match="measure must be a function"):
        run_sweep(wrapper(tmp_path), tmp_path / "out", measure=math.pi)  # type: ignore[arg-type]


def test_bench_help_lists_the_studies_with_their_durations(tmp_path: Path) -> None:
    from sparedof.commands import bench_help

    text = bench_help(tmp_path / "no-durations.json")
    for line in ("  noise (about 15 s, --quick 8 s)", "  faults (about 3 min, --quick 10 s)"):
        assert line in text
    assert "  faults_joint (about 15 s, --quick 9 s)" in text
