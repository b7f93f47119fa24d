"""The estimator under camera noise: the paper's arm and the paper's linear plant.

    python -m benchmarks.bench_noise            # from the repo root (about a minute)
    python -m benchmarks.bench_noise --quick    # 3 short runs: a smoke run
    python -m benchmarks.bench_noise --record   # the tracked benchmarks/RESULTS.md
    python -m benchmarks.bench_noise --scheduler tcp://HOST:8786   # on a Dask cluster

Tables (in the section's notes):

- the paper's arm, case 2 of ``tasks/paper_4dof.py`` shortened to 20 s, for noise
  0, 0.1, 0.2, 0.5 px and a 1 px grid, at 33 ms and 10 ms: first detection time,
  the events, the count and the null-space angle at the end, θ₃ at the end and the
  RMS image error. Twice: with the defaults (noise estimated online) and with the
  estimator told the camera's noise (``estimator_noise_px``: clamp and summing on).
  These 18 runs go through ``sparedof.sweep.run_sweep`` on one Dask cluster
  (``benchmarks/sweep_study.py``: local by default; records under
  ``out/bench/noise/``); :func:`arm_measure` adds what the summary lacks;
- the paper's linear plant (Δx = J Δθ, J of §3.1) in the loop of
  ``tests/test_estimation_noise.py`` with its slow joint excitation, seeds 0-3;
- the information along the true null direction that the arm's closed loop supplies
  within the estimator's memory, against what the confidence gate needs.

Timed rows: one estimator step (UD + J update + gap detector, n = 4, m = 8) with
the noise machinery idle (noise-free data) and busy (noisy data, noise given).
Against commit 2fa6506 in one process (min of 3 rounds): without a detector
unchanged (n = 7: 11.5 → 11.8 µs; the noise machinery is kept with a detector
only); with the gap detector +9 µs at n = 4 and 7 (18.9 → 27.9 µs at n = 7) and
+15 µs at n = 56 (53 → 68 µs): the error covariance C (a rank-1 update of an
(n, n) matrix), the noise sample and its median.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.harness import Bench, quick
from benchmarks.sweep_study import (
    Job,
    add_arguments,
    apply_flags,
    ok_records,
    out_folder,
    run_study,
    slug,
)
from sparedof.estimation import JacobianEstimator

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "tasks" / "paper_4dof.py"
Sensor = tuple[str, float, float]
"""(label, noise σ px, pixel grid px; 0: none)."""
SENSORS: list[Sensor] = [("0", 0.0, 0.0), ("0.1 px", 0.1, 0.0), ("0.2 px", 0.2, 0.0)]
SENSORS += [("0.5 px", 0.5, 0.0), ("1 px grid", 0.0, 1.0)]
DURATION_S = 20.0
QUICK, QUICK_S = ("0", "0.1 px"), 4.0  # --quick: these sensors at 33 ms, 4 s simulated


def arm_measure(run: Any, parameters: dict[str, Any]) -> Callable[[Any], dict[str, float]]:
    """A sweep's measure (``sparedof.sweep.worker``): records every Δθ the servo's
    estimator gets; after the run, the estimator's noise estimate (px) and the
    information along the true null direction per 5 updates (median, 95th
    percentile, rad²; ρ = 0.8 remembers ~5), from the simulation's truth."""
    sim = run.simulation
    servo = next(t for t in sim.tasks if t.name == "servo")
    features = sim.truth["servo"].features
    H: list[np.ndarray] = []
    update = servo.estimator.update

    def recording(dtheta: Any, *args: Any, **kwargs: Any) -> bool:
        H.append(np.array(dtheta, dtype=float))
        return bool(update(dtheta, *args, **kwargs))

    servo.estimator.update = recording

    def finish(log: Any) -> dict[str, float]:
        info = []
        for k, h in enumerate(H):
            _, _, Vt = np.linalg.svd(features.jacobian(log.q[min(k, len(log.q) - 1)]))
            info.append(float(Vt[-1] @ h) ** 2)
        win = np.convolve(np.array(info), np.ones(5), "valid") if len(info) >= 5 else np.zeros(1)
        return {
            "noise_est": float(servo.estimator.noise),
            "info_median": float(np.median(win)),
            "info_p95": float(np.percentile(win, 95)),
        }

    return finish


def arm_jobs(dts: Sequence[float], sensors: Sequence[Sensor], duration: float) -> list[Job]:
    """The arm's sweeps (benchmarks.sweep_study): per sensor and estimator, dt on the grid.
    *noise given*: the scenario's ``estimator_noise_px`` = the sensor's σ (√(σ² + step²/12)
    for the grid)."""
    jobs: list[Job] = []
    for label, noise, quant in sensors:
        for told in (False, True):
            if told and noise == 0.0 and quant == 0.0:
                continue
            params = {"case": "2", "duration": duration, "noise_px": noise, "quantize_px": quant}
            if told:
                params["estimator_noise_px"] = math.sqrt(noise**2 + quant**2 / 12.0)
            sub = f"{slug(label)}/{'given' if told else 'defaults'}"
            kw = {"file": PAPER, "grid": {"dt": list(dts)}, "params": params}
            jobs.append((sub, {**kw, "measure": arm_measure}))
    return jobs


def arm_runs(results: Mapping[str, Any]) -> list[dict[str, Any]]:
    """One dict per arm run (dt, sensor, told and its figures), in the table's order."""
    rows = []
    label_of = {slug(label): label for label, _, _ in SENSORS}
    for sub, result in results.items():
        folder, kind = sub.split("/")
        for rec, _, s in ok_records(result, "noise"):
            red = s.get("redundancy") or {}
            events = [(e["kind"][0], round(e["t"], 2), e["k"]) for e in red.get("events") or []]
            rows.append(
                {
                    "dt": rec["parameters"]["dt"],
                    "sensor": label_of[folder],
                    "told": kind == "given",
                    "first": red.get("first_detection_s"),
                    "events": events,
                    "count": red.get("count"),
                    "angle": red.get("null_angle_deg"),
                    "theta3": s["theta3_final"],
                    "rms": s["rms_image_error_px"],
                    **s["measure"],
                }
            )
    order = [label for label, _, _ in SENSORS]
    rows.sort(key=lambda r: (-r["dt"], order.index(r["sensor"]), r["told"]))
    return rows


def _fmt(x: float | None, digits: int = 2, unit: str = "") -> str:
    return "–" if x is None else f"{x:.{digits}f}{unit}"


def arm_table(rows: Sequence[Mapping[str, Any]]) -> str:
    """The arm's table and the information table (Markdown) of :func:`arm_runs`' rows."""
    lines = [
        "| dt | sensor | estimator | first detection | events | count | angle to null | "
        "θ₃ end (rad) | RMS image error | noise estimate |",
        "|---|---|---|---:|---|---:|---:|---:|---:|---:|",
    ]
    info_lines = []
    noise_of = {label: noise for label, noise, _ in SENSORS}
    for r in rows:
        dt, label = r["dt"], r["sensor"]
        ev = " ".join(f"{k}{t}s/k{c}" for k, t, c in r["events"][:4])
        ev += " …" if len(r["events"]) > 4 else ""
        lines.append(
            f"| {dt * 1000:.0f} ms | {label} | {'noise given' if r['told'] else 'defaults'} | "
            f"{_fmt(r['first'], 2, ' s')} | {ev or 'none'} | {r['count']} | "
            f"{_fmt(r['angle'], 1, '°')} | {r['theta3']:.3f} | {r['rms']:.1f} px | "
            f"{r['noise_est']:.3f} px |"
        )
        noise = noise_of[label]
        if not r["told"] and noise > 0.0:
            need = (3.0 * math.sqrt(2 * 8) * noise / (0.2 * 80.0)) ** 2
            info_lines.append(
                f"| {dt * 1000:.0f} ms | {label} | {r['info_median']:.1e} | "
                f"{r['info_p95']:.1e} | {need:.1e} |"
            )
    info = [
        "",
        "Excitation along the true null direction n that the arm's closed loop gives the "
        "estimator before anything is spared: Σ (nᵀΔθ)² over 5 consecutive updates (ρ = 0.8 "
        "remembers about 5), rad², against what the gate needs for a null direction at "
        "σ₃ ≈ 80 px/rad, about (z √(2m) σ / (resolution · σ₃))² (z = 3, m = 8, "
        "resolution 0.2; ρ = 0.8 forgets older motion). A trace of the 33 ms, 0.1 px run "
        "shows the same from the estimate's side: Ĵ's σ₃ reads 300–470 px/rad (true ≈ 82) "
        "and σ₄ 20–170 (true 0), with u ≈ 100 px/rad along v₃ and 20–70 along v₄: both "
        "weak directions are noise, so the gate declines.",
        "",
        "| dt | sensor | median | 95th percentile | needed |",
        "|---|---|---:|---:|---:|",
        *info_lines,
    ]
    return "\n".join(lines + info)


def linear_table(dts: Sequence[float] = (0.033, 0.01), seeds: int = 4) -> str:
    """The linear plant in the loop of tests/test_estimation_noise.py (in this process:
    not a scenario, and fast)."""
    sys.path.insert(0, str(ROOT / "tests"))
    from test_estimation_detect import J0_PAPER, J_PAPER, max_angle_deg, null_space
    from test_estimation_noise import SENSORS as LIN
    from test_estimation_noise import noisy_loop, sensor_variance

    lines = [
        "| dt | sensor | seed | first detection | angle then | events | angle at 12 s |",
        "|---|---|---:|---:|---:|---|---:|",
    ]
    ns = null_space(J_PAPER)
    for dt in dts:
        for label, (noise, quant) in LIN.items():
            for seed in range(seeds):
                est = JacobianEstimator(
                    J0_PAPER,
                    rho=0.8,
                    detector="gap",
                    noise_px=math.sqrt(sensor_variance(noise, quant)),
                )
                noisy_loop(est, J_PAPER, dt, 12.0, noise, quant, probe=0.2, seed=seed)
                det = [e for e in est.detections if e.kind == "detect"]
                kinds = " ".join(f"{e.kind[0]}{e.step}" for e in est.detections) or "none"
                first = det[0] if det else None
                end = max_angle_deg(est.redundant_directions, ns) if est.rank == 3 else None
                a0 = None if first is None else max_angle_deg(first.directions, ns)
                lines.append(
                    f"| {dt * 1000:.0f} ms | {label} | {seed} | "
                    f"{'–' if first is None else f'update {first.step}'} | "
                    f"{_fmt(a0, 2, '°')} | {kinds} | {_fmt(end, 2, '°')} |"
                )
    return "\n".join(lines)


def step_timer(noisy: bool) -> Any:
    rng = np.random.default_rng(0)
    J = rng.normal(size=(8, 4)) * 1000.0
    H = rng.normal(size=(2048, 4)) * 1e-2
    X = H @ J.T + (0.3 * rng.normal(size=(2048, 8)) if noisy else 0.0)
    kw = {"noise_px": 0.3} if noisy else {}
    proto = JacobianEstimator(100.0 * np.vstack([np.eye(4)] * 2), rho=0.8, detector="gap", **kw)
    state = {"i": 0, "est": proto.copy()}

    def step() -> None:
        i = state["i"] = (state["i"] + 1) & 2047
        if not i:
            state["est"] = proto.copy()
        state["est"].update(H[i], X[i])

    return step


def _notes(arm: str, lin: str, how: str, duration: float) -> str:
    """The section's notes: the arm's tables, the history, the linear plant's table."""
    return (
        f"**The paper's arm** (case 2 of `tasks/paper_4dof.py`, {duration:g} s instead of 50, "
        "gap detector, its probe 0.05 rad/s): *defaults* = the scenario as it is "
        "(noise estimated online); *noise given* = its estimator told the sensor's σ "
        "(`estimator_noise_px` = √(σ² + step²/12) for the grid). Angle: "
        "largest principal angle to the true null space at the end. Events: d/r = "
        "detect/release at time, k directions. "
        f"Through `sparedof.sweep` (benchmarks/sweep_study.py): {how}.\n\n"
        + arm
        + "\n\nBefore this work (commit 76648c1, same runs): 33 ms: 0.1 px detected at "
        "11.7 s, released at 14.2 s; 0.2 px three directions at 6.4 s (RMS 148 px); "
        "0.5 px three at 6.8 s (RMS 70 px); 1 px grid nothing. 10 ms: 0.1 px three "
        "directions at 1.9 s; 0.2 px three at 1.75 s; 0.5 px one at 2.0 s then three "
        "at 10 s (RMS 191 px); 1 px grid two at 1.75 s. Noise-free: 2.67 s, 0.91° "
        "(33 ms) and 1.31 s, 0.18° (10 ms); now 2.67 s and 1.31 s, the same events "
        "(the angle at 20 s: 0.97° instead of 0.91°; `sparedof paper`, 50 s: 2.67 s, 0.84°, "
        "θ₃ settles at 7.4 s).\n\n"
        "**The paper's linear plant** (the loop of `tests/test_estimation_noise.py`: "
        "DLS on the estimate tracking a target in the range of J, plus a slow joint "
        "excitation of 0.2 rad sinusoids near 0.5 Hz; estimator told the noise). "
        "Update counts, not times: under noise the estimator sums steps.\n\n"
        + lin
        + "\n\nThe step itself. Against commit 2fa6506 in one process: without a detector "
        "unchanged (n = 7: 11.5 → 11.8 µs, target ≤ 15 µs); with the gap detector +9 µs at "
        "n = 4 and 7 (18.9 → 27.9 µs at n = 7), +15 µs at n = 56 (53 → 68 µs): the error "
        "covariance C, the noise sample and its median."
    )


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help=f"33 ms, {QUICK}, {QUICK_S:g} s")
    ap.add_argument("--record", action="store_true", help="write benchmarks/RESULTS.md")
    add_arguments(ap)
    args = ap.parse_args(argv)
    apply_flags(args)
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    fast = quick()
    dts = (0.033,) if fast else (0.033, 0.01)
    sensors = [s for s in SENSORS if s[0] in QUICK] if fast else SENSORS
    duration = QUICK_S if fast else DURATION_S
    jobs = arm_jobs(dts, sensors, duration)
    t0 = time.perf_counter()
    how = {"scheduler": args.scheduler, "workers": args.workers, "resume": args.resume}
    results = run_study(jobs, out_folder(args, "noise"), name="noise", **how)
    wall = time.perf_counter() - t0
    arm = arm_table(arm_runs(results))
    print(arm, flush=True)
    lin = linear_table(dts, 1 if fast else 4)
    runs = sum(len(r.rows) for r in results.values())
    where = args.scheduler or f"{args.workers or os.cpu_count()} local workers"
    notes = _notes(arm, lin, f"{runs} runs, {wall:.0f} s wall on {where}", duration)
    bench = Bench("noise", "Estimator under noise: detection with camera noise", notes)
    bench.add("the arm's runs, through the sweep (wall)", wall, group="study", note=f"{runs} runs")
    bench.time(
        "UD + gap detector, noise-free data",
        step_timer(False),
        group="step, n = 4, m = 8",
        baseline=True,
    )
    bench.time(
        "UD + gap detector, 0.3 px noise, noise_px given",
        step_timer(True),
        group="step, n = 4, m = 8",
        note="clamp and summing active",
    )
    bench.write()


if __name__ == "__main__":
    main()
