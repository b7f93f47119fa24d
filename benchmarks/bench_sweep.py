"""Sweep throughput: 40 short runs on a local Dask cluster against one process.

    python -m benchmarks.bench_sweep [--runs 40] [--rounds 3] [--quick] [--record]

(``--quick``: 8 runs, 1 round, a smoke run; ``--record``: the tracked RESULTS.md.)

The runs: case 2 of ``tasks/paper_4dof.py``, 10 s simulated, noise 0.1 px, seeds
0..39 (each run a different noise draw). Per round, in one process:

- ``one process``: the 40 points one after another through the same function the
  workers run (``sparedof.sweep.worker.run_point``: build, run, summary);
- ``sweep``: ``run_sweep`` of the same 40 points into a fresh folder, on a
  LocalCluster of one worker process per core that is already started (the cluster
  start is timed apart: it is paid once per sweep, whatever its size).

Reported: the medians over the rounds and the median of the per-round ratios
(target: ≤ 0.65), the cluster's start, and the engine's per-run overhead,
(workers × sweep wall time − Σ the points' worker wall times) / runs: the time a
worker slot spends per run outside the run itself (task dispatch, result transfer,
the record written by the driver, idle at the end).
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from pathlib import Path

from benchmarks.harness import Bench, quick

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "tasks" / "paper_4dof.py"
FIXED = {"case": "2", "duration": 10.0, "noise_px": 0.1}


def _one_process(runs: int) -> float:
    from sparedof.scenario import load_scenario
    from sparedof.sweep.worker import run_point

    sf = load_scenario(SCENARIO)
    points = [sf.resolve({**FIXED, "seed": s}) for s in range(runs)]
    t0 = time.perf_counter()
    for params in points:
        rec = run_point(str(SCENARIO), params)
        if rec["status"] != "ok":
            raise RuntimeError(rec["error"])
    return time.perf_counter() - t0


def _swept(client: object, runs: int) -> tuple[float, float]:
    """(wall time of the sweep, Σ of its points' worker wall times), s."""
    from sparedof.sweep import run_sweep

    with tempfile.TemporaryDirectory(prefix="bench-sweep-") as tmp:
        t0 = time.perf_counter()
        result = run_sweep(SCENARIO, tmp, params=FIXED, seeds=range(runs), client=client)
        wall = time.perf_counter() - t0
    if result.failed:
        raise RuntimeError(f"{result.failed} runs failed")
    return wall, sum(float(r["wall_time_s"]) for r in result.records)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=None, help="runs per sweep (default 40)")
    ap.add_argument("--rounds", type=int, default=None, help="rounds (default 3)")
    ap.add_argument("--quick", action="store_true", help="8 runs, 1 round (a smoke run)")
    ap.add_argument("--record", action="store_true", help="write benchmarks/RESULTS.md")
    args = ap.parse_args(argv)
    if args.record:
        os.environ["SPAREDOF_BENCH_RECORD"] = "1"
    short = args.quick or quick()
    args.runs = args.runs or (8 if short else 40)
    args.rounds = args.rounds or (1 if short else 3)
    from distributed import Client

    from sparedof.sweep.engine import cluster_client
    from sparedof.sweep.worker import run_point

    workers = os.cpu_count() or 1
    t0 = time.perf_counter()
    with cluster_client(workers=workers, quiet=True) as client:
        assert isinstance(client, Client)
        start_s = time.perf_counter() - t0
        # warm every worker: imports, the scenario file loaded once per process
        warm = {**FIXED, "duration": 0.1}
        from sparedof.scenario import load_scenario

        params = load_scenario(SCENARIO).resolve(warm)
        futs = [
            client.submit(run_point, str(SCENARIO), params, pure=False, workers=[w])
            for w in client.scheduler_info(n_workers=-1)["workers"]
        ]
        client.gather(futs)
        warm_s = time.perf_counter() - t0
        _one_process(2)  # warm this process alike
        seq, par, busy = [], [], []
        for _ in range(args.rounds):
            seq.append(_one_process(args.runs))
            wall, work = _swept(client, args.runs)
            par.append(wall)
            busy.append(work)
    ratios = [p / s for p, s in zip(par, seq, strict=True)]
    overhead = [(workers * p - b) / args.runs for p, b in zip(par, busy, strict=True)]
    ratio = statistics.median(ratios)
    notes = (
        f"{args.runs} runs of case 2 of `tasks/paper_4dof.py` (10 s simulated, 0.1 px, "
        f"seeds 0..{args.runs - 1}), {args.rounds} rounds; LocalCluster of {workers} worker "
        f"processes on 127.0.0.1. Sweep / one process: median per-round ratio "
        f"**{ratio:.2f}** (target ≤ 0.65; rounds: {', '.join(f'{r:.2f}' for r in ratios)}). "
        f"Cluster start {start_s:.2f} s, warm (imports on every worker) {warm_s:.2f} s, "
        "paid once per sweep. Per-run engine overhead (workers × wall − Σ run time) / runs: "
        f"{statistics.median(overhead) * 1e3:.1f} ms (the run itself: "
        f"{statistics.median(busy) / args.runs * 1e3:.1f} ms on a worker)."
    )
    bench = Bench("sweep", "Sweeps: throughput of the Dask engine", notes)
    bench.add(
        f"{args.runs} runs, one process",
        statistics.median(seq),
        min(seq),
        max(seq),
        group=str(args.runs),
    )
    bench.rows[-1].baseline_s = bench.rows[-1].median_s
    bench.add(
        f"{args.runs} runs, sweep ({workers} workers)",
        statistics.median(par),
        min(par),
        max(par),
        group=str(args.runs),
        note=f"paired ratio {ratio:.2f}",
    )
    bench.rows[-1].baseline_s = statistics.median(seq)
    bench.add("cluster start (once per sweep)", start_s, group="engine")
    bench.add("per-run engine overhead", statistics.median(overhead), group="engine")
    print(notes)
    print(f"wrote {bench.write()}")


if __name__ == "__main__":
    main()
