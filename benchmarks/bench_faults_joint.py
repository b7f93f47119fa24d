"""Actuator faults found by the controller (issue 16 item 5): the paper arm's case 2.

    python -m benchmarks.bench_faults_joint            # from the repo root

Paper arm (tasks/paper_4dof.py), case 2, a joint locked (or unpowered) at 15 s, the
JointGuard on (default). Per case: the image RMS over 5–15 s and 25–50 s and their
ratio (target ≤ 1.5 for joint 2 or 4 locked), when the guard held the joint, the
redundancy left at the end (``count``: what the servo spares to the posture, and
``true_count``: null(J_true) on the joints that move), the controller's
``feasibility`` / ``feasible`` and the truth's ``true_feasible``. The table goes in
the notes; the rows time each run (wall) and the control step with and without the
guard (interleaved rounds; ratio to the stack without a guard).
"""

from __future__ import annotations

import os
import statistics
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from benchmarks.harness import Bench, interleaved, paired_ratio
from sparedof.report import summarize_run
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


def run_case(params: dict[str, Any]) -> tuple[dict[str, Any], float]:
    """One case-2 run with a fault at 15 s: (its row of figures, wall time s)."""
    sf = load_scenario(find_task_file("paper_4dof.py"))
    (run,) = sf.build({"case": "2", "fault_at": 15.0, **params}).runs
    t0 = time.perf_counter()
    log = run.execute(progress=False)
    wall = time.perf_counter() - t0
    e = np.asarray(log.tasks["servo"]["error"]).reshape(len(log), -1)

    def rms(a: float, b: float) -> float:
        m = (log.t >= a) & (log.t < b)
        return float(np.sqrt(np.mean(e[m] ** 2)))

    s = summarize_run(log)["tasks"]
    red = s["servo"]["redundancy"]
    held = (s.get("joint_guard") or {}).get("held_joints") or []
    row = {
        "rms_5_15": rms(5.0, 15.0),
        "rms_25_50": rms(25.0, 50.1),
        "held": ", ".join(_held(h) for h in held) or "-",
        **{k: red.get(k) for k in ("count", "true_count", "null_angle_deg", "feasibility")},
        **{k: red.get(k) for k in ("feasible", "true_feasible")},
    }
    row["ratio"] = row["rms_25_50"] / row["rms_5_15"]
    return row, wall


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


def table(rows: list[tuple[str, dict[str, Any]]]) -> str:
    """The cases as a Markdown table."""
    head = (
        "| case | RMS 5–15 s (px) | RMS 25–50 s (px) | ratio | held | count | true_count "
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


def main() -> None:
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    rows, walls = [], []
    for label, params in CASES:
        row, wall = run_case(params)
        rows.append((label, row))
        walls.append((label, wall))
        print(f"[faults_joint] {label}: ratio {row['ratio']:.2f}, held {row['held']}", flush=True)
    fns = {
        "no guard": _step_loop(False, None),
        "guard, idle": _step_loop(True, None),
        "guard, joint2 held": _step_loop(True, 300),
    }
    times = interleaved(fns, rounds=31, warmup=20)
    ratios = {k: paired_ratio(v, times["no guard"]) for k, v in times.items()}
    notes = (
        (__doc__ or "").split("\n\n", 2)[2]
        + f"\nLoad average (1 min) at the start: {load:.2f} on {os.cpu_count()} cores.\n\n"
        + table(rows)
        + "\n\nControl step, paired ratios (median of per-round ratios) to no guard: "
        + ", ".join(f"{k} {r:.3f}" for k, r in ratios.items())
        + ". Details and the model of an unpowered joint: docs/notes/joint-faults.md."
    )
    bench = Bench("faults_joint", "Joint faults found by the controller (paper arm)", notes)
    for label, wall in walls:
        bench.add(label, wall, group="run of 50 s, wall time")
    base = True
    for label, t in times.items():
        med = statistics.median(t)
        q = statistics.quantiles(t, n=4)
        bench.add(label, med, q[0], q[2], group="control step (paper stack)", baseline=base)
        base = False
    print(bench.write())


if __name__ == "__main__":
    main()
