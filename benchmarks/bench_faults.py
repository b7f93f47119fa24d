"""Tracker faults: outliers, missing points, occlusions and the rendered-image path.

    python -m benchmarks.bench_faults              # print, and out/bench/RESULTS.md
    python -m benchmarks.bench_faults --record     # the tracked benchmarks/RESULTS.md
    python -m benchmarks.bench_faults --seeds 3 --cases paper   # a quicker look
    python -m benchmarks.bench_faults --quick      # 3 short paper runs: a smoke run
    python -m benchmarks.bench_faults --scheduler tcp://HOST:8786   # on a Dask cluster

Cases (issue 12), 10 seeds each, on the paper arm's case 2 (``tasks/paper_4dof.py``)
and on the Panda swap-in (``tasks/urdf_swap.py``):

- clean; ``outliers=0.05, outlier_px=300``; ``outliers=0.4, outlier_px=300``;
  ``outliers=0.4`` anywhere in the image; ``missing=0.1``; ``occlude=point1@10:12``;
  ``sensor=image`` (rendered frames and the blob tracker), clean and with faults
  (3 seeds by default: ~1500 rendered frame pairs a run; ``--image-seeds 10``).

Per run, measured by the benchmark from the truth (Pinocchio; the controller never
reads it): the time of the first detection; wrong sparing, checked every 5 steps:
more directions latched than the true null space has, or a latched direction further
from it than the clean run's worst + 5° ("strict": further than 10°, the issue's bound,
which the clean paper run itself exceeds for ~0.8 s, up to 20°, while θ₃ swings and
the true null direction turns by 45°); the largest angle to the truth at the end;
θ₃ at the end (paper); the image RMS of the true features after 1 s (``inlier RMS``:
where the points really are, whatever the tracker reported), and over the points the
servo trusted (``visible RMS``); the servo's rejected frames per point. With ``sensor=image``, the
per-frame cost of rendering and tracking.

Every run goes through ``sparedof.sweep.run_sweep`` (one sweep per case, its seeds,
on one Dask cluster: ``benchmarks/sweep_study.py``; records under
``out/bench/faults/``); :func:`faults_measure` takes these figures on the worker.
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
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
from sparedof.scenario import find_task_file
from sparedof.subspace import largest_angle_deg, null_space

WRONG_DEG = 10.0  # the bound: a latched direction further than this from the truth
# The clean paper run itself latches a direction that lags the truth by up to 20° for
# ~0.8 s while θ₃ swings (the true null direction turns by 45°): a faulty run is also
# counted as sparing wrongly when its worst angle exceeds the clean run's by LAG_DEG.
LAG_DEG = 5.0
CHECK_EVERY = 5  # steps between checks of the latched directions against the truth

FAULTS: dict[str, dict[str, Any]] = {
    "clean": {},
    "outliers 5 % at 300 px": {"outliers": 0.05, "outlier_px": 300.0},
    "outliers 40 % at 300 px": {"outliers": 0.4, "outlier_px": 300.0},
    "outliers 40 % anywhere": {"outliers": 0.4, "outlier_px": 0.0},
    "missing 10 % of frames": {"missing": 0.1},
    "occlude point1 10-12 s": {"occlude": "point1@10:12"},
}
IMAGE_FAULTS: dict[str, dict[str, Any]] = {
    "image, clean": {"sensor": "image"},
    "image, outliers 5 % at 300 px": {"sensor": "image", "outliers": 0.05, "outlier_px": 300.0},
}


@dataclass
class Watch:
    """Wraps a stack: after each solve, compares the servo's latched directions with
    the true null space (from the features' Pinocchio Jacobian)."""

    stack: Any
    servo: Any
    truth: Callable[[np.ndarray], np.ndarray]
    worst_deg: float = 0.0
    too_many: int = 0
    steps: int = 0
    extra: dict[str, Any] = field(default_factory=dict)

    def solve(self, state: Any, dt: float) -> np.ndarray:
        u = self.stack.solve(state, dt)
        self.steps += 1
        if self.steps % CHECK_EVERY == 0:
            N = np.asarray(self.servo.null_space(state))
            if N.shape[1]:
                T = self.truth(state.q)
                if N.shape[1] > T.shape[1]:
                    self.too_many += 1
                angle = largest_angle_deg(N, T) if T.shape[1] else 90.0
                self.worst_deg = max(self.worst_deg, angle if angle is not None else 90.0)
        return u

    def __getattr__(self, name: str) -> Any:
        return getattr(self.stack, name)


def _servo(stack: Any) -> Any:
    for level in stack.tasks:
        for t in getattr(level, "tasks", None) or [level]:
            inner = getattr(t, "inner", t)
            if getattr(inner, "name", "") == "servo":
                return inner
    raise LookupError("no servo in the stack")


def faults_measure(run: Any, parameters: dict[str, Any]) -> Callable[[Any], dict[str, Any]]:
    """A sweep's measure (``sparedof.sweep.worker``): wraps the run's stack in a
    :class:`Watch`; after the run, the figures of the module docstring."""
    sim = run.simulation
    servo = _servo(sim.stack)
    feats = sim.truth["servo"].features
    sensor = servo.sensor
    watch = Watch(sim.stack, servo, lambda q: null_space(feats.jacobian(q), 1e-6, 1e-9))
    sim.stack = watch

    def finish(log: Any) -> dict[str, Any]:
        return _figures(log, run.after_s, servo, feats, watch, getattr(sensor, "sensor", sensor))

    return finish


def true_image_error(log: Any, feats: Any, after_s: float, task: str = "servo") -> np.ndarray:
    """x_d − x(q) over the steps with t >= after_s, px, (K, m): the error of where the
    points really are (``feats``: the truth's features, Pinocchio), whatever the
    tracker reported."""
    after = log.t >= after_s - 1e-12
    true_x = np.array([feats.value(q) for q in log.q[after]])
    return np.asarray(log.tasks[task]["x_d"][after] - true_x, dtype=float)


def _figures(log: Any, after_s: float, servo: Any, feats: Any, watch: Watch, inner: Any) -> dict:
    data = log.tasks["servo"]
    after = log.t >= after_s - 1e-12
    err = true_image_error(log, feats, after_s)
    used = np.repeat(data["used"][after] > 0.5, 2, axis=1)
    detect = [d.t for d in log.detections if d.kind == "detect"]
    final = null_space(feats.jacobian(log.q[-1]), 1e-6, 1e-9)
    N = np.asarray(servo.null_space(None), dtype=float)
    out = {
        "detect_s": detect[0] if detect else math.nan,
        "count": N.shape[1],
        "true_count": final.shape[1],
        "final_deg": largest_angle_deg(N, final) if N.shape[1] else math.nan,
        "worst_deg": watch.worst_deg,
        "strict": watch.too_many > 0 or watch.worst_deg > WRONG_DEG,
        "too_many": watch.too_many > 0,
        "rms": float(np.sqrt(np.mean(err**2))),
        "rms_visible": float(np.sqrt(np.mean(err[used] ** 2))) if used.any() else math.nan,
        "rejected": int(data["rejected"][-1].sum()),
        "theta3": float(log.q[-1, 2]) if log.q.shape[1] == 4 else math.nan,
        "wall_s": float(log.meta.get("wall_time_s") or math.nan),
        "stopped": log.meta.get("stopped"),
    }
    if hasattr(inner, "render_s") and inner.frames:
        out["render_ms"] = 1e3 * inner.render_s / inner.frames
        out["track_ms"] = 1e3 * inner.track_s / inner.frames
    return out


def _measured(result: Any) -> list[dict[str, Any]]:
    """The measure of each run of a sweep that ran (NaN back where JSON has null)."""
    rows = []
    for _, _, summary in ok_records(result, "faults"):
        m = dict(summary["measure"])
        for key in ("detect_s", "final_deg", "rms_visible", "theta3", "wall_s"):
            m[key] = math.nan if m.get(key) is None else m[key]
        rows.append(m)
    return rows


def _summary(rows: list[dict[str, Any]], clean_worst: float) -> dict[str, Any]:
    def med(key: str) -> float:
        vals = [r[key] for r in rows if key in r and not math.isnan(r[key])]
        return statistics.median(vals) if vals else math.nan

    return {
        "n": len(rows),
        "wrong": sum(r["too_many"] or r["worst_deg"] > clean_worst + LAG_DEG for r in rows),
        "strict": sum(r["strict"] for r in rows),
        "detected": sum(not math.isnan(r["detect_s"]) for r in rows),
        "detect_s": med("detect_s"),
        "worst_deg": max(r["worst_deg"] for r in rows),
        "final_deg": med("final_deg"),
        "rms": med("rms"),
        "rms_max": max(r["rms"] for r in rows),
        "rms_visible": med("rms_visible"),
        "rejected": med("rejected"),
        "theta3_err": max(abs(r["theta3"] + math.pi / 3) for r in rows),
        "count": max(r["count"] for r in rows),
        "true_count": rows[0]["true_count"],
        "wall_s": med("wall_s"),
        "render_ms": med("render_ms"),
        "track_ms": med("track_ms"),
        "stopped": sum(bool(r["stopped"]) for r in rows),
    }


def _cases(which: str) -> list[tuple[str, str, dict[str, Any]]]:
    base_paper = {"case": "2"}
    out = []
    if which in ("all", "paper"):
        out += [("paper", k, {**base_paper, **v}) for k, v in FAULTS.items()]
        out += [("paper", k, {**base_paper, **v}) for k, v in IMAGE_FAULTS.items()]
        out += [("paper", "clean, feedforward=1", {**base_paper, "feedforward": True})]
    if which in ("all", "panda"):
        out += [("panda", k, dict(v)) for k, v in FAULTS.items() if "occlude" not in v]
        from sparedof.robot import Robot

        tool = Robot.load("panda").frame_names[-1]
        out += [("panda", "occlude tool point 6-7 s", {"occlude": f"{tool}@6:7"})]
    return out


SCENARIOS = {"paper": "paper_4dof.py", "panda": "urdf_swap.py"}
QUICK = ("clean", "outliers 5 % at 300 px")  # --quick: these paper cases


def _jobs(cases: list[tuple[str, str, dict[str, Any]]], args: Any) -> list[Job]:
    """One sweep per case (benchmarks.sweep_study): its seeds, the faults' measure."""
    jobs: list[Job] = []
    for rig, label, params in cases:
        random = any(k in params for k in ("outliers", "missing", "sensor"))
        seeds = (args.image_seeds if "sensor" in params else args.seeds) if random else 1
        if args.duration is not None:
            params = {**params, "duration": args.duration}
        kw = {"params": params, "seeds": range(seeds), "measure": faults_measure}
        jobs.append((f"{rig}/{slug(label)}", {"file": find_task_file(SCENARIOS[rig]), **kw}))
    return jobs


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    quick_cases = ", ".join(QUICK).replace("%", "%%")  # argparse formats help with %
    ap.add_argument("--quick", action="store_true", help=f"paper: {quick_cases}; 2 seeds, 6 s")
    ap.add_argument("--record", action="store_true", help="write benchmarks/RESULTS.md")
    ap.add_argument("--seeds", type=int, default=None, help="seeds of a random case (10)")
    ap.add_argument("--image-seeds", type=int, default=3, help="seeds of the sensor=image cases")
    ap.add_argument("--cases", choices=("all", "paper", "panda"), default="all")
    ap.add_argument("--only", default="", help="run only cases whose label contains this")
    ap.add_argument("--duration", type=float, default=None, help="simulated time, s")
    add_arguments(ap)
    args = ap.parse_args(argv)
    apply_flags(args)
    cases = [c for c in _cases(args.cases) if not args.only or args.only in c[1]]
    if quick():
        cases = [c for c in _cases("paper") if c[1] in QUICK]
        args.seeds, args.duration = args.seeds or 2, args.duration or 6.0
    args.seeds = args.seeds or 10
    t0 = time.perf_counter()
    how = {"scheduler": args.scheduler, "workers": args.workers, "resume": args.resume}
    done = run_study(_jobs(cases, args), out_folder(args, "faults"), name="faults", **how)
    wall = time.perf_counter() - t0
    results: list[tuple[str, str, dict[str, Any]]] = []
    clean_worst: dict[str, float] = {}
    for (rig, label, _), result in zip(cases, done.values(), strict=True):
        rows = _measured(result)
        if not rows:
            continue
        if label == "clean":
            clean_worst[rig] = max(r["worst_deg"] for r in rows)
        s = _summary(rows, clean_worst.get(rig, 0.0))
        results.append((rig, label, s))
        print(f"[faults] {rig}: {label}: {_line(s)}", flush=True)
    runs = sum(len(r.rows) for r in done.values())
    where = args.scheduler or f"{args.workers or os.cpu_count()} local workers"
    _record(results, f"{runs} runs through `sparedof.sweep`, {wall:.0f} s wall on {where}.")


def _line(s: dict[str, Any]) -> str:
    parts = [
        f"wrong sparing {s['wrong']}/{s['n']} (strict {s['strict']})",
        f"detected {s['detected']}/{s['n']} (median {s['detect_s']:.2f} s)",
        f"directions {s['count']} (true {s['true_count']})",
        f"worst {s['worst_deg']:.1f}°, at the end {s['final_deg']:.2f}° (median)",
        f"inlier RMS {s['rms']:.2f} px (max {s['rms_max']:.2f})",
        f"visible RMS {s['rms_visible']:.2f} px",
        f"rejected {s['rejected']:.0f}",
    ]
    if not math.isnan(s["theta3_err"]):
        parts.append(f"|θ3 − goal| ≤ {s['theta3_err']:.4f} rad")
    if not math.isnan(s["render_ms"]):
        parts.append(f"render {s['render_ms']:.2f} ms + track {s['track_ms']:.2f} ms per frame")
    if s["stopped"]:
        parts.append(f"stopped {s['stopped']}")
    return ", ".join(parts)


def _record(results: list[tuple[str, str, dict[str, Any]]], how: str) -> None:
    """This bench's RESULTS.md section (out/bench/ unless recording)."""
    notes = (__doc__ or "").split("\n\n", 2)[2] + "\n" + how
    bench = Bench("faults", "Tracker faults: outliers, missing points, occlusions, images", notes)
    for rig, label, s in results:
        bench.add(label, s["wall_s"], group=rig, note=_line(s))
    bench.write()


if __name__ == "__main__":
    sys.exit(main())
