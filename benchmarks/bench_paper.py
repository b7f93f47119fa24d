"""The paper's experiment: wall time of the full 50 s run, both cases at 33 ms.

    python -m benchmarks.bench_paper            # from the repo root

Rows: each case's simulation (building excluded), both cases, and the whole
``sparedof paper`` command in a fresh process (imports, both runs, figures, logs,
summary and playback page). Target: well under 10 s for the whole command.
"""

from __future__ import annotations

import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from benchmarks.harness import Bench
from sparedof.scenario import find_task_file, load_scenario

ROOT = Path(__file__).resolve().parents[1]


def _run_case(case: str) -> float:
    sf = load_scenario(find_task_file("paper_4dof.py"))
    (run,) = sf.build({"case": case}).runs
    t0 = time.perf_counter()
    run.execute(progress=False)
    return time.perf_counter() - t0


def _timed(fn, repeat: int) -> tuple[float, float, float]:
    samples = sorted(fn() for _ in range(repeat))
    q = statistics.quantiles(samples, n=4) if len(samples) > 1 else [samples[0]] * 3
    return statistics.median(samples), q[0], q[2]


_CPU: list[float] = []  # CPU time (user + sys) of each command run, s


def _paper_command() -> float:
    with tempfile.TemporaryDirectory() as out:
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        subprocess.run(
            [sys.executable, "-m", "sparedof.cli", "paper", "--out", out],
            cwd=ROOT,
            check=True,
            stdout=subprocess.DEVNULL,
        )
        wall = time.perf_counter() - t0
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        _CPU.append(after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime)
        return wall


def main() -> None:
    steps = round(50.0 / 0.033)
    bench = Bench(
        "paper",
        "The paper's experiment (sparedof paper)",
        notes=(
            f"50 s of simulated time per case at dt = 33 ms ({steps} control steps), "
            "pinv stack, UD estimator, gap detector in case 2. Simulation rows exclude "
            "building the scenario; the command row is the whole `sparedof paper` in a "
            "fresh process. Target: well under 10 s."
        ),
    )
    _run_case("1")  # warm up imports and caches
    med, q1, q3 = _timed(lambda: _run_case("1"), 5)
    bench.add(
        "case 1, 50 s",
        med,
        q1,
        q3,
        group="simulation",
        baseline=True,
        note=f"{med / steps * 1e6:.0f} µs/step",
    )
    med, q1, q3 = _timed(lambda: _run_case("2"), 5)
    bench.add(
        "case 2, 50 s", med, q1, q3, group="simulation", note=f"{med / steps * 1e6:.0f} µs/step"
    )
    med, q1, q3 = _timed(lambda: _run_case("1") + _run_case("2"), 3)
    bench.add("both cases", med, q1, q3, group="simulation")
    med, q1, q3 = _timed(_paper_command, 3)
    bench.add(
        "sparedof paper (whole command)",
        med,
        q1,
        q3,
        group="command",
        baseline=True,
        note=(
            "imports, 2 runs, 3 figures, logs, summary, playback page; CPU (user + sys) "
            f"median {statistics.median(_CPU):.2f} s, so the wall time grows with the load"
        ),
    )
    bench.write()


if __name__ == "__main__":
    main()
