"""How far each robot's true null space turns within a fit's window (the simulator's truth).

    python -m benchmarks.truth_turn                    # every swap-in robot, 2 processes
    python -m benchmarks.truth_turn --robots chain14,panda

A window test states what J was over the pairs it holds; where the true null space turns
more than 5° within the shortest fit, no such statement can be right at every check
(docs/notes/discovery.md, "How fast the truth turns"). Each robot runs
``tasks/urdf_swap.py`` on its defaults, noise-free, seed 0, for 30 s; from 5 s on, every
5 steps, the largest principal angle between null(J(q_t)) and null(J(q_{t-w})) is taken
for w = n + 8 pairs (the fewest a constant fit of n unknowns per row can use with 8
residual degrees of freedom) and w = 6 n + 8 (the certified detector's shortest fit).
Prints one Markdown row per robot: median / 90th percentile of each, degrees. Nothing is
written; the benchmark's own figure is ``redundancy.true_null_turn_deg`` (over 1 s).
"""

from __future__ import annotations

import argparse
from multiprocessing import Pool
from typing import Any

import numpy as np

DURATION_S = 30.0
START_S = 5.0
EVERY = 5


def turn_of(item: tuple[str, dict[str, Any]]) -> dict[str, Any]:
    """The turn of one robot's true null space over n + 8 and 6 n + 8 pairs, degrees."""
    from benchmarks.bench_discovery import SWAP
    from sparedof.scenario import load_scenario
    from sparedof.sim.truth import true_null_space
    from sparedof.subspace import largest_angle_deg

    label, fixed = item
    sf = load_scenario(SWAP)
    params = sf.resolve({**fixed, "duration": DURATION_S, "noise_px": 0.0, "seed": 0})
    (run,) = sf.build(params).runs
    sim = run.simulation
    log = sim.run(DURATION_S, progress=False)
    features = sim.truth["servo"].features
    nulls = [true_null_space(np.asarray(features.jacobian(q), float)) for q in log.q]
    n = log.q.shape[1]
    row: dict[str, Any] = {"robot": label, "n": n, "true count": nulls[-1].shape[1]}
    for name, w in (("n + 8", n + 8), ("6 n + 8", 6 * n + 8)):
        first = max(int(START_S / sim.dt), w)
        angles = [
            largest_angle_deg(nulls[t - w], nulls[t])
            for t in range(first, len(nulls), EVERY)
            if nulls[t].shape[1] == nulls[t - w].shape[1] and nulls[t].shape[1]
        ]
        a = np.asarray([x for x in angles if x is not None], dtype=float)
        row[name] = (float(np.median(a)), float(np.percentile(a, 90))) if a.size else None
    return row


def _cell(value: tuple[float, float] | None) -> str:
    return "-" if value is None else f"{value[0]:.1f} / {value[1]:.1f}"


def main(argv: list[str] | None = None) -> None:
    from benchmarks.bench_discovery import robots

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", default="", help="comma-separated robot labels (default: all)")
    ap.add_argument("--processes", type=int, default=2, help="worker processes (default 2)")
    args = ap.parse_args(argv)
    table = {k: v for k, v in robots().items() if not k.startswith("paper")}  # swap-in only
    labels = [s for s in args.robots.split(",") if s] or list(table)
    unknown = sorted(set(labels) - set(table))
    if unknown:
        raise SystemExit(f"unknown robots {unknown}; known: {sorted(table)}")
    print("| robot | n | true count | over n + 8 pairs (deg, median / p90) | over 6 n + 8 pairs |")
    print("|---|---:|---:|---:|---:|")
    with Pool(max(1, args.processes)) as pool:
        for row in pool.imap(turn_of, [(label, table[label]) for label in labels]):
            cells = [row["robot"], str(row["n"]), str(row["true count"])]
            cells += [_cell(row["n + 8"]), _cell(row["6 n + 8"])]
            print("| " + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    main()
