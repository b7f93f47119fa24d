"""Sweeps on real Dask processes: a scheduler and workers started as `dask scheduler` /
`dask worker` subprocesses on 127.0.0.1, a worker killed mid-sweep, a sweep killed by
its PID and resumed. Every process is ended by its own id (tests/sweep_cluster.py)."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

import sweep_cluster as dc
from test_sweep import wrapper

TIMEOUT_S = 150.0  # bounded, generous: a loaded 2-core machine


@pytest.fixture(scope="module")
def cluster(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[str, Path]]:
    folder = tmp_path_factory.mktemp("dask")
    sched, address = dc.scheduler(folder)
    workers = [dc.worker(folder, address, f"w{i}") for i in (1, 2)]
    try:
        dc.wait_for_workers(address, {"w1", "w2"})
        yield address, folder
    finally:
        for proc in [*workers, sched]:
            dc.stop(proc)


def _sweep_cli(args: list[str], cwd: Path, **kw: object) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "sparedof.cli", "sweep", *args],
        cwd=cwd,
        env=dc.env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        **kw,  # type: ignore[arg-type]
    )


def _table(out: Path, drop: tuple[str, ...] = ()) -> list[dict[str, str]]:
    with (out / "sweep.csv").open() as fh:
        return [{k: v for k, v in r.items() if k not in drop} for r in csv.DictReader(fh)]


def _records(out: Path) -> list[dict]:
    return [json.loads(p.read_text()) for p in sorted((out / "runs").glob("*.json"))]


def _wait_for_records(out: Path, count: int, proc: subprocess.Popen) -> None:
    deadline = time.monotonic() + TIMEOUT_S
    while len(list((out / "runs").glob("*.json"))) < count:
        if proc.poll() is not None:
            raise AssertionError(f"the sweep ended early: {proc.communicate()}")
        if time.monotonic() > deadline:
            raise TimeoutError(f"fewer than {count} records in {TIMEOUT_S} s")
        time.sleep(0.05)


def test_sweep_through_a_dask_scheduler(cluster: tuple[str, Path], tmp_path: Path) -> None:
    address, _ = cluster
    out = tmp_path / "out"
    args = [str(wrapper(tmp_path)), "--grid", "noise_px=0,0.3", "--seeds", "0:2"]
    proc = _sweep_cli([*args, "--scheduler", address, "--out", str(out)], tmp_path)
    stdout, stderr = proc.communicate(timeout=TIMEOUT_S)
    assert proc.returncode == 0, stderr
    assert "4 points (4 run now, 0 resumed), 0 run(s) not ok" in stdout
    records = _records(out)
    assert len(records) == 4 and {r["status"] for r in records} == {"ok"}
    rows = _table(out)
    assert [(r["noise_px"], r["seed"]) for r in rows] == [
        ("0.0", "0"),
        ("0.0", "1"),
        ("0.3", "0"),
        ("0.3", "1"),
    ]
    assert (out / "sweep.md").read_text().count("| case2 |") == 2
    # --workers belongs to the local cluster only
    bad = _sweep_cli([*args, "--scheduler", address, "--workers", "2", "--out", str(out)], tmp_path)
    _, err = bad.communicate(timeout=TIMEOUT_S)
    assert bad.returncode == 2 and "--workers applies to the local cluster" in err


def test_a_worker_killed_mid_sweep_loses_no_run(cluster: tuple[str, Path], tmp_path: Path) -> None:
    address, folder = cluster
    doomed = dc.worker(folder, address, "doomed")
    try:
        dc.wait_for_workers(address, {"w1", "w2", "doomed"})
        out = tmp_path / "out"
        args = [str(wrapper(tmp_path)), "--param", "hold_s=0.4", "--seeds", "0:12"]
        proc = _sweep_cli([*args, "--scheduler", address, "--out", str(out)], tmp_path)
        _wait_for_records(out, 3, proc)
        dc.kill(doomed)  # nanny and worker at once: its running run is lost with it
        stdout, stderr = proc.communicate(timeout=TIMEOUT_S)
    finally:
        dc.stop(doomed)
    assert proc.returncode == 0, stderr
    records = _records(out)
    assert sorted(r["seed"] for r in records) == list(range(12))
    assert {r["status"] for r in records} == {"ok"}, [r["error"] for r in records]
    assert "12 points (12 run now, 0 resumed), 0 run(s) not ok" in stdout


def test_a_sweep_killed_by_its_pid_resumes_to_the_same_table(tmp_path: Path) -> None:
    scenario = str(wrapper(tmp_path))
    args = [scenario, "--grid", "noise_px=0,0.2", "--param", "hold_s=0.3", "--seeds", "0:4"]
    args += ["--workers", "2", "--quiet"]
    whole = tmp_path / "whole"
    cut = tmp_path / "cut"
    # the sweep killed by its PID mid-way: its local cluster's processes end with it
    proc = _sweep_cli([*args, "--out", str(cut)], tmp_path, start_new_session=True)
    try:
        _wait_for_records(cut, 3, proc)
        spawned = dc.children(proc.pid)
        proc.kill()
        proc.wait(10.0)
        assert not dc.wait_gone(spawned), "the local cluster outlived its sweep"
    finally:
        dc.stop(proc)  # its process group, in case
    done_before = len(_records(cut))
    assert 3 <= done_before < 8 and not (cut / "sweep.csv").exists()
    for out in (cut, whole):
        proc = _sweep_cli([*args, "--out", str(out)], tmp_path)
        _, stderr = proc.communicate(timeout=TIMEOUT_S)
        assert proc.returncode == 0, stderr
    timing = ("point_wall_time_s", "wall_time_s")
    assert _table(cut, timing) == _table(whole, timing)
    assert len(_table(whole)) == 8
    assert {r["status"] for r in _records(cut)} == {"ok"}
