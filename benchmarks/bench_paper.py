"""The paper's experiment: the two 50 s simulations and the whole ``sparedof paper``.

    python -m benchmarks.bench_paper            # from the repo root (about 40 s)
    python -m benchmarks.bench_paper --quick    # once each, no warm-up (about 8 s)

Rows: each case's simulation (building excluded) and both in a row; the output
phases of the command in this process (the three figures, the playback page); the
whole ``sparedof paper`` in a fresh process, as shipped (the two simulations side
by side, then the figures beside the page, in forked processes) and one job at a
time (``SPAREDOF_JOBS=1``), with its CPU time and its ratio to the two
simulations' wall times that its own summary.json reports (target: ≤ 3×).
"""

from __future__ import annotations

import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from functools import partial
from pathlib import Path

from benchmarks.harness import Bench, quick
from sparedof.scenario import find_task_file, load_scenario

ROOT = Path(__file__).resolve().parents[1]


def _run_case(case: str) -> float:
    sf = load_scenario(find_task_file("paper_4dof.py"))
    (run,) = sf.build({"case": case}).runs
    t0 = time.perf_counter()
    run.execute(progress=False)
    return time.perf_counter() - t0


def _timed(fn: Callable[[], float], repeat: int) -> tuple[float, float, float]:
    samples = sorted(fn() for _ in range(repeat))
    q = statistics.quantiles(samples, n=4) if len(samples) > 1 else [samples[0]] * 3
    return statistics.median(samples), q[0], q[2]


def _paper_command(jobs: str, cpu: list[float], ratios: list[float]) -> float:
    """Wall time of one ``sparedof paper`` in a fresh process, s; appends its CPU time and
    its ratio to the simulations' wall times (from its summary.json)."""
    with tempfile.TemporaryDirectory() as out:
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        subprocess.run(
            [sys.executable, "-m", "sparedof.cli", "paper", "--out", out, "--quiet"],
            cwd=ROOT,
            check=True,
            stdout=subprocess.DEVNULL,
            env=dict(os.environ, SPAREDOF_JOBS=jobs),
        )
        wall = time.perf_counter() - t0
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu.append(after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime)
        summary = json.loads((Path(out) / "summary.json").read_text())
        ratios.append(wall / sum(s["wall_time_s"] for s in summary.values()))
        return wall


def _outputs(bench: Bench, repeat: int) -> None:
    """The output phases in this process, on logs of the full runs."""
    from sparedof.plots.paper import paper_figures
    from sparedof.viz import write_html

    sf = load_scenario(find_task_file("paper_4dof.py"))
    logs = {run.name: run.execute(progress=False) for run in sf.build({"case": "both"}).runs}
    with tempfile.TemporaryDirectory() as out:

        def figures() -> float:
            t0 = time.perf_counter()
            paper_figures(logs, out)
            return time.perf_counter() - t0

        def page() -> float:
            t0 = time.perf_counter()
            write_html(logs["case2"], Path(out) / "playback.html")
            return time.perf_counter() - t0

        if not quick():
            figures(), page()  # warm up: imports, fonts, meshes
        bench.add("fig2, fig3, detection (PNG)", *_timed(figures, repeat), group="outputs")
        bench.add("playback.html (case 2)", *_timed(page, repeat), group="outputs")


def main() -> None:
    steps = round(50.0 / 0.033)
    repeat = 1 if quick() else 5
    bench = Bench(
        "paper",
        "The paper's experiment (sparedof paper)",
        notes=(
            f"50 s of simulated time per case at dt = 33 ms ({steps} control steps), "
            "pinv stack, UD estimator, gap detector in case 2. Simulation rows exclude "
            "building the scenario; the command rows are the whole `sparedof paper` in a "
            "fresh process, its ratio is to the simulations' wall times in its own "
            "summary.json (target ≤ 3×)."
        ),
    )
    if not quick():
        _run_case("1")  # warm up imports and caches
    for case, baseline in (("1", True), ("2", False)):
        med, q1, q3 = _timed(lambda case=case: _run_case(case), repeat)
        note = f"{med / steps * 1e6:.0f} µs/step"
        bench.add(
            f"case {case}, 50 s", med, q1, q3, group="simulation", baseline=baseline, note=note
        )
    if not quick():
        med, q1, q3 = _timed(lambda: _run_case("1") + _run_case("2"), repeat - 2)
        bench.add("both cases, one after the other", med, q1, q3, group="simulation")
    _outputs(bench, repeat)
    modes = [("2", "side by side (default)"), ("1", "one job at a time")]
    for jobs, label in modes[: 1 if quick() else 2]:
        cpu: list[float] = []
        ratios: list[float] = []
        run = partial(_paper_command, jobs, cpu, ratios)
        med, q1, q3 = _timed(run, max(1, repeat - 2))
        bench.add(
            f"sparedof paper, {label}",
            med,
            q1,
            q3,
            group="command",
            baseline=jobs == "2",
            note=(
                f"CPU (user + sys) {statistics.median(cpu):.2f} s; "
                f"{statistics.median(ratios):.1f}× the simulations' wall times"
            ),
        )
    bench.write()


if __name__ == "__main__":
    main()
