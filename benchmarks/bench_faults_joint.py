"""Actuator faults found by the controller (issue 16 item 5): the paper arm's case 2.

    python -m benchmarks.bench_faults_joint            # from the repo root
    python -m benchmarks.bench_faults_joint --quick    # 3 cases of 20 s: a smoke run
    python -m benchmarks.bench_faults_joint --scheduler tcp://HOST:8786   # on a Dask cluster

Paper arm (tasks/paper_4dof.py), case 2, a joint locked (or unpowered) at 15 s, the
JointGuard on (default). Per case: the image RMS over 5–15 s and 25–50 s and their
ratio (target ≤ 1.5 for joint 2 or 4 locked), when the guard held the joint, the
redundancy left at the end (``count``: what the servo spares to the posture, and
``true_count``: null(J_true) on the joints that move), the controller's
``feasibility`` / ``feasible`` and the truth's ``true_feasible``. The table goes in
the notes; the rows time each run (wall) and the control step with and without the
guard (interleaved rounds; ratio to the stack without a guard). The runs go through
``sparedof.sweep.run_sweep`` on one Dask cluster (``benchmarks/sweep_study.py``;
records under ``out/bench/faults_joint/``); the control step is timed in this process.
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from benchmarks.harness import Bench, interleaved, paired_ratio, quick
from benchmarks.sweep_study import (
    Job,
    add_arguments,
    apply_flags,
    ok_records,
    out_folder,
    run_study,
    slug,
)
from sparedof.scenario import find_task_file, load_scenario

CASES: list[tuple[str, dict[str, Any]]] = [
    ("no fault", {}),
    ("joint1 locked", {"fault_joint": "joint1"}),
    ("joint2 locked", {"fault_joint": "joint2"}),
    ("joint3 locked", {"fault_joint": "joint3"}),
    ("joint4 locked", {"fault_joint": "joint4"}),
    ("joint2 locked, repaired at 30 s", {"fault_joint": "joint2", "repair_at": 30.0}),
    ("joint4 locked, repaired at 30 s", {"fault_joint": "joint4", "repair_at": 30.0}),
    ("joint2 free (unpowered)", {"fault_joint": "joint2", "fault_mode": "free"}),
    ("joint3 free (unpowered)", {"fault_joint": "joint3", "fault_mode": "free"}),
    ("joint4 free (unpowered)", {"fault_joint": "joint4", "fault_mode": "free"}),
    ("joint2 locked, no guard", {"fault_joint": "joint2", "guard": False}),
    ("joint4 locked, no guard", {"fault_joint": "joint4", "guard": False}),
]
QUICK = ("no fault", "joint2 locked", "joint2 locked, no guard")  # --quick: these cases


def joint_measure(run: Any, parameters: dict[str, Any]) -> Callable[[Any], dict[str, float]]:
    """A sweep's measure (``sparedof.sweep.worker``): the image RMS (px) before the fault
    (5 s to ``fault_at``) and after it (``fault_at`` + 10 s to the end), over the
    entries the servo trusted (its error is NaN on a point it does not trust; NaN if
    it trusted none)."""
    before = (5.0, parameters["fault_at"])
    after = (parameters["fault_at"] + 10.0, parameters["duration"] + 0.1)

    def finish(log: Any) -> dict[str, float]:
        e = np.asarray(log.tasks["servo"]["error"]).reshape(len(log), -1)

        def rms(a: float, b: float) -> float:
            sel = e[(log.t >= a) & (log.t < b)]
            sel = sel[np.isfinite(sel)]
            return float(np.sqrt(np.mean(sel**2))) if sel.size else math.nan

        return {"rms_before": rms(*before), "rms_after": rms(*after)}

    return finish


def _jobs(cases: list[tuple[str, dict[str, Any]]], fault_at: float, duration: float) -> list[Job]:
    """One sweep of one point per case (benchmarks.sweep_study)."""
    base = {"case": "2", "fault_at": fault_at, "duration": duration}
    kw = {"file": find_task_file("paper_4dof.py"), "measure": joint_measure}
    return [(slug(label), {**kw, "params": {**base, **p}}) for label, p in cases]


def _row(result: Any) -> tuple[dict[str, Any], float] | None:
    """(the case's row of figures, the run's wall time s) of a one-point sweep; None if
    it did not run."""
    for _, _, summary in ok_records(result, "faults_joint"):
        red = summary["redundancy"] or {}
        held = (summary["tasks"].get("joint_guard") or {}).get("held_joints") or []
        m = summary["measure"]
        row = {
            "rms_5_15": m["rms_before"],
            "rms_25_50": m["rms_after"],
            "held": ", ".join(_held(h) for h in held) or "-",
            **{k: red.get(k) for k in ("count", "true_count", "null_angle_deg", "feasibility")},
            **{k: red.get(k) for k in ("feasible", "true_feasible")},
        }
        before, after = row["rms_5_15"], row["rms_25_50"]
        row["ratio"] = None if before is None or after is None else after / before
        return row, float(summary["wall_time_s"])
    return None


def _rows(cases: list[tuple[str, dict[str, Any]]], done: dict[str, Any]) -> tuple[list, list]:
    """([(case, row)], [(case, run wall time s)]) of the cases that ran, in order."""
    rows, walls = [], []
    for (label, _), result in zip(cases, done.values(), strict=True):
        got = _row(result)
        if got is None:
            continue
        rows.append((label, got[0]))
        walls.append((label, got[1]))
        print(f"[faults_joint] {label}: ratio {_fmt(got[0]['ratio'])}, held {got[0]['held']}")
    return rows, walls


def _held(h: dict[str, Any]) -> str:
    to = "end" if h["to_s"] is None else f"{h['to_s']:.2f}"
    return f"{h['joint']} {h['from_s']:.2f}–{to} s"


def _fmt(x: Any, digits: int = 2) -> str:
    if x is None:
        return "-"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, float):
        return f"{x:.{digits}f}"
    return str(x)


def table(rows: list[tuple[str, dict[str, Any]]], fault_at: float, duration: float) -> str:
    """The cases as a Markdown table."""
    head = (
        f"| case | RMS 5–{fault_at:g} s (px) | RMS {fault_at + 10:g}–{duration:g} s (px) "
        "| ratio | held | count | true_count "
        "| angle (deg) | feasibility | feasible | true_feasible |\n"
        "|---|---:|---:|---:|---|---:|---:|---:|---:|---|---|"
    )
    keys = ["rms_5_15", "rms_25_50", "ratio", "held", "count", "true_count", "null_angle_deg"]
    keys += ["feasibility", "feasible", "true_feasible"]
    lines = [head]
    for label, r in rows:
        lines.append("| " + " | ".join([label, *(_fmt(r[k]) for k in keys)]) + " |")
    return "\n".join(lines)


def _step_loop(guard: bool, lock_at: int | None) -> Callable[[], object]:
    """One closed-loop control step of the paper stack per call (a joint locked from
    step ``lock_at`` on, or none)."""
    from sparedof.sim import Plant
    from sparedof.tasks import State

    sf = load_scenario(find_task_file("paper_4dof.py"))
    (run,) = sf.build({"case": "2", "guard": guard}).runs
    sim = run.simulation
    stack, dt = sim.stack, sim.dt
    plant = Plant(sim.q0, np.full(4, 2.0))
    box = {"k": 0}

    def step() -> object:
        k = box["k"]
        if lock_at is not None and k == lock_at:
            plant.fault(1, 0.0)
        v = stack.solve(State(k * dt, plant.q.copy()), dt)
        plant.move(v, dt)
        box["k"] = k + 1
        return v

    for _ in range(600):  # past the detection (2.7 s) and the lock
        step()
    return step


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help=f"{len(QUICK)} cases, 20 s, fault at 8 s")
    ap.add_argument("--record", action="store_true", help="write benchmarks/RESULTS.md")
    add_arguments(ap)
    args = ap.parse_args(argv)
    apply_flags(args)
    fast = quick()
    cases = [c for c in CASES if c[0] in QUICK] if fast else CASES
    fault_at, duration = (8.0, 20.0) if fast else (15.0, 50.0)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    t0 = time.perf_counter()
    how = {"scheduler": args.scheduler, "workers": args.workers, "resume": args.resume}
    jobs = _jobs(cases, fault_at, duration)
    done = run_study(jobs, out_folder(args, "faults_joint"), name="faults_joint", **how)
    wall = time.perf_counter() - t0
    rows, walls = _rows(cases, done)
    fns = {
        "no guard": _step_loop(False, None),
        "guard, idle": _step_loop(True, None),
        "guard, joint2 held": _step_loop(True, 300),
    }
    times = interleaved(fns, rounds=31, warmup=20)
    ratios = {k: paired_ratio(v, times["no guard"]) for k, v in times.items()}
    notes = (
        (__doc__ or "").split("\n\n", 2)[2]
        + f"\nLoad average (1 min) at the start: {load:.2f} on {os.cpu_count()} cores. "
        + f"{len(jobs)} runs through `sparedof.sweep` (benchmarks/sweep_study.py), "
        + f"{wall:.0f} s wall on {args.scheduler or f'{args.workers or os.cpu_count()} workers'}."
        + "\n\n"
        + table(rows, fault_at, duration)
        + "\n\nControl step, paired ratios (median of per-round ratios) to no guard: "
        + ", ".join(f"{k} {r:.3f}" for k, r in ratios.items())
        + ". Details and the model of an unpowered joint: docs/notes/joint-faults.md."
    )
    bench = Bench("faults_joint", "Joint faults found by the controller (paper arm)", notes)
    for label, run_s in walls:
        bench.add(label, run_s, group=f"run of {duration:g} s, wall time")
    base = True
    for label, t in times.items():
        med = statistics.median(t)
        q = statistics.quantiles(t, n=4)
        bench.add(label, med, q[0], q[2], group="control step (paper stack)", baseline=base)
        base = False
    print(bench.write())


if __name__ == "__main__":
    main()
