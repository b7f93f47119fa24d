"""Discovery benchmark: how often the redundancy is found right, wrong or not at all.

    python -m benchmarks.bench_discovery              # full: 20 robots x 5 sensors x 10 seeds
    python -m benchmarks.bench_discovery --quick      # 4 robots x 5 sensors x 3 seeds
    python -m benchmarks.bench_discovery --record     # the tracked benchmarks/RESULTS.md

Robots: the example-robot-data arms (``sparedof.Robot.available()`` with at least 3
joints, the paper arm apart), robots/chains/, robots/prismatic5/, robots/zoo/
(arms nobody tuned for) on ``tasks/urdf_swap.py``, and the paper arm on case 2 of
``tasks/paper_4dof.py``. Sensors: noise 0, 0.1, 0.3, 0.5 px and a 1 px grid. Each
run lasts 30 s of simulated time (the swap-in's identification phase included),
with the scenario's own defaults, and runs through ``sparedof.sweep.run_sweep`` on
one Dask cluster (``benchmarks/sweep_study.py``: a local one by default, ``--scheduler
ADDRESS`` for another). Every run's record goes to ``out/bench/discovery/`` (or
``$SPAREDOF_BENCH_OUT/discovery``; emptied first, unless ``--resume``), the tables to
the bench's RESULTS.md section (``out/bench/RESULTS.md``; with ``--record`` the
tracked ``benchmarks/RESULTS.md``).

Each run is classified from its summary; every angle comes from the simulator's
truth (``sparedof.sim.latch_watch``), never from the controller:

- **right**: at the end it holds exactly the true number of directions, and at
  every check while something was latched the latched span was within 5° of lying
  inside the true null space;
- **wrong**: at some check it held more directions than the truth, or its span was
  more than 10° off;
- **none**: nothing latched at the end (and never wrong);
- **partial**: the rest (fewer directions than the truth at the end, or a worst
  angle between 5° and 10°). The issue's three classes put these under "none".

Also: the time to detection (first check with the true count within 5°) and the
RMS image error after the transient (px); and, from the controller's own evidence
(``redundancy.status``, docs/summary.md), why the runs that were not right spared
nothing (more) at the end, with the noise σ̂ its longest fit saw (px; noise-free,
the model error a constant fit over the window cannot explain). Per robot, how far the
true null space turns in 1 s (median, degrees; ``sparedof.sim.null_turn``): where it
turns more than 5° in the time the shortest fit takes, no window test can be right.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from benchmarks.sweep_study import add_arguments, out_folder

ROOT = Path(__file__).resolve().parents[1]
SWAP = ROOT / "tasks" / "urdf_swap.py"
PAPER = ROOT / "tasks" / "paper_4dof.py"
DURATION_S = 30.0
SENSORS = [("0", 0.0, 0.0), ("0.1 px", 0.1, 0.0), ("0.3 px", 0.3, 0.0), ("0.5 px", 0.5, 0.0)]
SENSORS += [("1 px grid", 0.0, 1.0)]
NOISES = [n for _, n, q in SENSORS if q == 0.0]
RIGHT_DEG, WRONG_DEG = 5.0, 10.0
# tool frames where the model's last frame is not the tool (a finger, a jaw)
TOOL_FRAMES = {"kinova": "j2s6s200_end_effector", "z1": "link06"}
QUICK = ("paper", "paper-certified", "panda", "chain7", "skewed6")


def robots() -> dict[str, dict[str, Any]]:
    """``{label: fixed parameters of urdf_swap}`` (the paper arm, its own file: ``paper``
    with the paper's gap detector, its default; ``paper-certified`` with the library's)."""
    from sparedof.robot import Robot

    out: dict[str, dict[str, Any]] = {"paper": {}, "paper-certified": {"detector": "certified"}}
    for name in Robot.available():
        if name == "arm4dof" or Robot.load(name).nv < 3:  # arm4dof: the paper arm
            continue
        out[name] = {"urdf": name, "tool_frame": TOOL_FRAMES.get(name, "")}
    files = sorted((ROOT / "robots" / "chains").glob("chain*.urdf"), key=lambda p: len(p.stem))
    files += [ROOT / "robots" / "prismatic5" / "prismatic5.urdf"]
    files += sorted((ROOT / "robots" / "zoo").glob("*/*.urdf"))
    for path in files:
        out[path.stem] = {"urdf": str(path), "tool_frame": "tool"}
    return out


def classify(summary: Mapping[str, Any]) -> str:
    """``right``, ``wrong``, ``none`` or ``partial`` (module docstring) of a run's summary."""
    red = summary.get("redundancy") or {}
    count, truth = int(red.get("count") or 0), red.get("true_count")
    worst = red.get("worst_latched_angle_deg")
    if red.get("over_count") or (truth is not None and count > truth):
        return "wrong"
    if worst is not None and worst > WRONG_DEG:
        return "wrong"
    if count == 0:
        return "none"
    if count == truth and worst is not None and worst <= RIGHT_DEG:
        return "right"
    return "partial"


def _sweeps(label: str, fixed: dict[str, Any]) -> list[tuple[str, dict[str, Any]]]:
    """(sub-folder, run_sweep keyword arguments) of one robot: the noise grid, the 1 px grid."""
    paper = label.startswith("paper")
    base = {"file": PAPER if paper else SWAP}
    params = {"case": "2", **fixed} if paper else dict(fixed)
    params["duration"] = DURATION_S
    return [
        (f"{label}/noise", {**base, "grid": {"noise_px": NOISES}, "params": params}),
        (f"{label}/grid", {**base, "params": {**params, "quantize_px": 1.0}}),
    ]


def _sensor(row: Mapping[str, Any]) -> str:
    if row.get("quantize_px"):
        return "1 px grid"
    noise = row.get("noise_px") or 0.0
    return next(label for label, n, q in SENSORS if q == 0.0 and n == noise)


def run(labels: Sequence[str], seeds: int, out: Path, args: Any) -> list[dict[str, Any]]:
    """Run every robot's sweeps on one cluster (benchmarks.sweep_study); one dict per run
    (robot, sensor, class)."""
    from benchmarks.sweep_study import run_study

    table = robots()
    jobs = [
        (sub, {**kw, "seeds": range(seeds)}) for lb in labels for sub, kw in _sweeps(lb, table[lb])
    ]
    how = {"scheduler": args.scheduler, "workers": args.workers, "resume": args.resume}
    results = run_study(jobs, out, name="discovery", **how)
    rows: list[dict[str, Any]] = []
    for sub, result in results.items():
        for rec in result.records:
            rows.extend(_rows_of(sub.split("/")[0], rec))
    return rows


def tabulate(out: Path, labels: Sequence[str]) -> list[dict[str, Any]]:
    """The rows of the records already under ``out`` (a benchmark cut short, or done)."""
    import json

    rows: list[dict[str, Any]] = []
    for label in labels:
        for path in sorted((out / label).glob("*/runs/*.json")):
            rows.extend(_rows_of(label, json.loads(path.read_text())))
    return rows


def _rows_of(label: str, rec: Mapping[str, Any]) -> list[dict[str, Any]]:
    params = rec.get("parameters") or {}
    base = {
        "robot": label,
        "sensor": _sensor(params),
        "seed": rec.get("seed"),
        "status": rec.get("status"),
        "error": rec.get("error"),
    }
    if rec.get("status") != "ok":
        return [{**base, "class": "failed"}]
    out = []
    for summary in (rec.get("summary") or {}).values():
        red = summary.get("redundancy") or {}
        out.append(
            {
                **base,
                "class": classify(summary),
                "count": red.get("count"),
                "true_count": red.get("true_count"),
                "worst_deg": red.get("worst_latched_angle_deg"),
                "end_deg": red.get("null_angle_deg"),
                "right_at_s": red.get("first_right_s"),
                "first_detection_s": red.get("first_detection_s"),
                "rms_px": summary.get("rms_image_error_px"),
                "turn_deg": red.get("true_null_turn_deg"),
                "why": (red.get("status") or {}).get("reason"),
                "noise_hat_px": (red.get("status") or {}).get("evidence_noise_px"),
            }
        )
    return out


CLASSES = ("right", "wrong", "none", "partial", "failed")


def _median(values: list[Any], digits: int = 2) -> str:
    nums = [float(v) for v in values if isinstance(v, (int, float))]
    return f"{statistics.median(nums):.{digits}f}" if nums else "-"


def per_sensor_table(rows: Sequence[Mapping[str, Any]]) -> str:
    """Markdown: per sensor, the class counts over every robot and seed."""
    lines = ["| sensor | runs | right | wrong | none | partial | failed | median detection (s) |"]
    lines.append("|---|---:|---:|---:|---:|---:|---:|---:|")
    for label, _, _ in SENSORS:
        sel = [r for r in rows if r["sensor"] == label]
        if not sel:
            continue
        counts = [sum(1 for r in sel if r["class"] == c) for c in CLASSES]
        det = _median([r.get("right_at_s") for r in sel if r["class"] == "right"])
        lines.append(f"| {label} | {len(sel)} | " + " | ".join(map(str, counts)) + f" | {det} |")
    return "\n".join(lines)


def per_robot_table(rows: Sequence[Mapping[str, Any]]) -> str:
    """Markdown: per robot, per sensor ``right/wrong/none/partial``; truth; median RMS;
    the median turn of the true null space in 1 s (deg, the simulator's)."""
    sensors = [s for s, _, _ in SENSORS if any(r["sensor"] == s for r in rows)]
    head = ["robot", "true count", *sensors, "median worst angle (deg)", "median RMS (px)"]
    head += ["truth's turn in 1 s (deg)"]
    lines = ["| " + " | ".join(head) + " |", "|---|" + "---:|" * (len(head) - 1)]
    for robot in dict.fromkeys(r["robot"] for r in rows):
        sel = [r for r in rows if r["robot"] == robot]
        truth = sorted({r["true_count"] for r in sel if r.get("true_count") is not None})
        cells = [robot, "/".join(map(str, truth)) or "-"]
        for s in sensors:
            cell = [r for r in sel if r["sensor"] == s]
            counts = "/".join(str(sum(1 for r in cell if r["class"] == c)) for c in CLASSES[:4])
            cells.append(counts if cell else "-")
        cells += [
            _median([r.get("worst_deg") for r in sel], 1),
            _median([r.get("rms_px") for r in sel]),
            _median([r.get("turn_deg") for r in sel], 1),
        ]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def why_table(rows: Sequence[Mapping[str, Any]]) -> str:
    """Markdown: per robot with a certified detector's status, the end reason of its
    runs that were not right (count of each), and the median σ̂ per sensor (px)."""
    sensors = [s for s, _, _ in SENSORS if any(r["sensor"] == s for r in rows)]
    head = ["robot", "not right", "why, at the end (runs)", *(f"σ̂ {s}" for s in sensors)]
    lines = ["| " + " | ".join(head) + " |", "|---|---:|---|" + "---:|" * len(sensors)]
    for robot in dict.fromkeys(r["robot"] for r in rows if r.get("why")):
        sel = [r for r in rows if r["robot"] == robot]
        off = [r["why"] for r in sel if r["class"] != "right" and r.get("why")]
        reasons = sorted(set(off), key=lambda w: (-off.count(w), w))
        cells = [robot, str(len(off)), ", ".join(f"{w} {off.count(w)}" for w in reasons) or "-"]
        for s in sensors:
            cells.append(_median([r.get("noise_hat_px") for r in sel if r["sensor"] == s]))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help=f"robots {QUICK}, 3 seeds")
    ap.add_argument("--seeds", type=int, default=None, help="seeds per cell (default 10; quick 3)")
    ap.add_argument("--robots", default="", help="comma-separated robot labels (default: all)")
    ap.add_argument("--record", action="store_true", help="write benchmarks/RESULTS.md")
    ap.add_argument(
        "--tabulate", action="store_true", help="run nothing: the tables of the records in --out"
    )
    add_arguments(ap)
    args = ap.parse_args(argv)
    from benchmarks.harness import Bench, quick

    if args.record:
        os.environ["SPAREDOF_BENCH_RECORD"] = "1"
    args.quick = args.quick or quick()
    args.out = str(out_folder(args, "discovery"))
    table = robots()
    labels = [s for s in args.robots.split(",") if s] or (
        list(QUICK) if args.quick else list(table)
    )
    unknown = sorted(set(labels) - set(table))
    if unknown:
        raise SystemExit(f"unknown robots {unknown}; known: {sorted(table)}")
    seeds = args.seeds or (3 if args.quick else 10)
    t0 = time.perf_counter()
    if args.tabulate:
        rows = tabulate(Path(args.out), labels)
    else:
        rows = run(labels, seeds, Path(args.out), args)
    order = {label: i for i, label in enumerate(labels)}
    rows.sort(key=lambda r: (order[r["robot"]], r["sensor"], r["seed"] or 0))
    wall = time.perf_counter() - t0
    present = len({r["robot"] for r in rows})
    how = (
        f"tabulated from the records in {args.out}"
        if args.tabulate
        else f"{wall:.0f} s wall on {os.cpu_count()} workers"
    )
    text = (
        f"{present} robots x {len(SENSORS)} sensors x {seeds} seeds = {len(rows)} runs of "
        f"{DURATION_S:g} s simulated, {how}.\n\n"
        "Per sensor, over every robot and seed on the library's detection (the paper arm's "
        "own gap detector, row `paper`, apart; detection: first check with the true count "
        "within 5°, median over the right runs):\n\n"
        + per_sensor_table([r for r in rows if r["robot"] != "paper"])
        + "\n\nPer robot: right/wrong/none/partial per sensor (of "
        + f"{seeds} seeds):\n\n"
        + per_robot_table(rows)
        + "\n"
    )
    if any(r.get("why") for r in rows):
        text += (
            "\nWhy nothing (more) was spared, from the controller's own evidence "
            "(`redundancy.status` at the end of the runs that were not right; σ̂: the "
            "noise its longest fit saw, median per sensor, px):\n\n" + why_table(rows) + "\n"
        )
    print(text)
    notes = "Robots:" + (__doc__ or "").split("Robots:", 1)[-1]
    bench = Bench("discovery", "Discovery: right / wrong / none on robots nobody tuned for")
    bench.notes = notes.strip() + "\n\n" + text
    if not args.tabulate:
        bench.add("whole benchmark (wall)", wall, note=f"{len(rows)} runs")
    print(f"wrote {bench.write()}")


if __name__ == "__main__":
    main()
