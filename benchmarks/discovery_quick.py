"""A quick discovery study: right / wrong / none over robots × camera noise × seeds.

    python -m benchmarks.discovery_quick                 # the default grid (~10 min)
    python -m benchmarks.discovery_quick --robots panda,ur5 --noise 0,0.1 --seeds 0,1

Each run is ``tasks/urdf_swap.py`` (or case 2 of ``tasks/paper_4dof.py`` for
``paper``) on the library's defaults, 30 s of simulated time. A monitor reads, for the
report only, the true feature Jacobian at every step while something is latched
(the controller never sees it) and classifies the run as issue 11 defines it:

- **wrong**: more directions latched than the truth at some step, or a latched
  span more than 10° from the true null space at some step;
- **right**: at the end as many directions as the truth, and every latched step
  within 5°;
- **none**: otherwise (nothing found, or found and released, or 5–10° at some step).

Prints one JSON line per run and a table (per robot and noise: right / wrong / none,
median first detection, median worst latched angle). ``--out FILE`` writes the JSON
lines. Results: benchmarks/RESULTS.md, "Certified discovery (quick study)".
"""

from __future__ import annotations

import argparse
import json
import time
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from sparedof.estimation.evidence import certify, information_needed
from sparedof.report import summarize_run
from sparedof.robot import example_robot_data_dir
from sparedof.scenario import load_scenario
from sparedof.subspace import largest_angle_deg, null_space

ROOT = Path(__file__).resolve().parents[1]
ROBOTS: dict[str, tuple[str, str]] = {
    "panda": ("panda", "panda_hand_tcp"),
    "ur5": (str(example_robot_data_dir() / "ur_description/urdf/ur5_robot.urdf"), "tool0"),
    "chain7": (str(ROOT / "robots/chains/chain7.urdf"), "tool"),
    "prismatic5": (str(ROOT / "robots/prismatic5/prismatic5.urdf"), "tool"),
    "snake10": (str(ROOT / "robots/zoo/quick/snake10.urdf"), "tool"),
    "longwrist4": (str(ROOT / "robots/zoo/quick/longwrist4.urdf"), "tool"),
    "skew6": (str(ROOT / "robots/zoo/quick/skew6.urdf"), "tool"),
}
#: the arms of robots/zoo/ (helper "sweep"'s benchmark zoo), held out: not run while tuning
ZOO = ("skewed6", "snake10", "longshort6", "narrow7", "coaxial6", "planar4")
ROBOTS.update({f"zoo:{z}": (str(ROOT / f"robots/zoo/{z}/{z}.urdf"), "tool") for z in ZOO})


def _watch(servo: Any) -> list[tuple[float, int, float, int]]:
    """Record (t, k latched, angle to the truth, true count) at every observe (report only)."""
    rec: list[tuple[float, int, float, int]] = []
    feats = servo.sensor.features
    observe = servo.observe

    def watched(state: Any) -> None:
        observe(state)
        N = np.asarray(servo.estimator.redundant_directions)
        if N.shape[1]:
            T = null_space(feats.jacobian(state.q), rtol=1e-6)
            a = largest_angle_deg(N, T) if T.shape[1] >= N.shape[1] else 90.0
            rec.append((float(state.t), N.shape[1], float(a or 0.0), T.shape[1]))
        else:
            rec.append((float(state.t), 0, float("nan"), -1))

    servo.observe = watched
    return rec


def _information_at_detection(est: Any, noise: float) -> dict[str, float]:
    """At the first detection: the excitation the evidence had along N over its longest
    window, I = Σ (NᵀΔθ)² / 2 (λ_min for k > 1; the ±a alternating equivalent), over what
    the (σ/τ)² bound needs at that check's threshold, (c σ / threshold)² (σ the camera's
    true noise). 1 would be a test that certifies as soon as information allows."""
    out: dict[str, float] = {}
    set_N = getattr(est, "_set_N", None)
    if set_N is None or noise <= 0.0:
        return out

    def hooked(N: np.ndarray, kind: Any) -> None:
        set_N(N, kind)
        if kind == "detect" and "ratio" not in out:
            H, _ = est._recent(min(est.window, est._filled))
            b = H @ N
            had = float(np.linalg.eigvalsh(b.T @ b)[0]) / 2.0
            fit = est.fits()[-1]
            k = N.shape[1]
            v = certify(
                fit,
                k,
                resolution=est.resolution,
                tilt=est.tilt,
                confidence=est.confidence,
                directions=N,
            )
            need = information_needed(noise, v.threshold, fit.shape[0], k, est.confidence)
            out["ratio"] = had / need if need > 0 else float("nan")

    est._set_N = hooked
    return out


def classify(rec: list[tuple[float, int, float, int]], count: int, true_count: int) -> str:
    """right / wrong / none (module doc)."""
    latched = [(k, a, tc) for (_, k, a, tc) in rec if k]
    if any(k > tc or a > 10.0 for k, a, tc in latched):
        return "wrong"
    if count == true_count and (count == 0 or all(a <= 5.0 for _, a, _ in latched)):
        return "right" if count or not latched else "none"
    return "none"


def run_one(robot: str, noise: float, seed: int, duration: float = 30.0) -> dict[str, Any]:
    """One run on the defaults; the classification and its numbers."""
    if robot == "paper":
        sf = load_scenario(ROOT / "tasks" / "paper_4dof.py")
        params = {"case": "2", "detector": "certified"}
    else:
        sf = load_scenario(ROOT / "tasks" / "urdf_swap.py")
        urdf, tool = ROBOTS[robot]
        params = {"urdf": urdf, "tool_frame": tool}
    params.update({"noise_px": noise, "seed": seed, "duration": duration})
    (run,) = sf.build(params).runs
    servo = next(t for t in run.simulation.tasks if t.name == "servo")
    rec = _watch(servo)
    info = _information_at_detection(servo.estimator, noise)
    wall = time.perf_counter()
    summary = summarize_run(run.execute(progress=False))
    red = summary["redundancy"] or {}
    count, tc = int(red.get("count") or 0), int(red.get("true_count") or 0)
    angles = [a for (_, k, a, _) in rec if k]
    first = next((t for (t, k, _, _) in rec if k), None)
    return {
        "robot": robot,
        "noise_px": noise,
        "seed": seed,
        "class": classify(rec, count, tc),
        "count": count,
        "true_count": tc,
        "first_detection_s": first,
        "worst_latched_deg": max(angles) if angles else None,
        "end_angle_deg": red.get("null_angle_deg"),
        "events": len(red.get("events", [])),
        "rms_px": summary["rms_image_error_px"],
        "theta3_final": summary.get("theta3_final"),
        "reason": servo.estimator.status.get("reason"),
        "information_ratio": info.get("ratio"),
        "wall_s": round(time.perf_counter() - wall, 1),
    }


def table(rows: list[dict[str, Any]]) -> str:
    """Per robot and noise: right / wrong / none, median detection and worst angle."""
    cells: dict[tuple[str, float], list[dict[str, Any]]] = defaultdict(list)
    for r in rows:
        cells[(r["robot"], r["noise_px"])].append(r)
    lines = [
        "| robot | noise (px) | runs | right | wrong | none | first detection (median) "
        "| worst latched angle (median) |",
        "|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for (robot, noise), rs in sorted(cells.items()):
        det = [r["first_detection_s"] for r in rs if r["first_detection_s"] is not None]
        worst = [r["worst_latched_deg"] for r in rs if r["worst_latched_deg"] is not None]
        n = {c: sum(r["class"] == c for r in rs) for c in ("right", "wrong", "none")}
        lines.append(
            f"| {robot} | {noise:g} | {len(rs)} | {n['right']} | {n['wrong']} | {n['none']} | "
            + (f"{np.median(det):.1f} s" if det else "–")
            + " | "
            + (f"{np.median(worst):.1f}°" if worst else "–")
            + " |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", default=",".join(["paper", *ROBOTS]))
    ap.add_argument("--noise", default="0,0.1,0.3")
    ap.add_argument("--seeds", default="0,1")
    ap.add_argument("--duration", type=float, default=30.0)
    ap.add_argument("--out", default="")
    args = ap.parse_args(argv)
    rows = []
    for robot in args.robots.split(","):
        for noise in (float(x) for x in args.noise.split(",")):
            for seed in (int(x) for x in args.seeds.split(",")):
                row = run_one(robot, noise, seed, args.duration)
                rows.append(row)
                print(json.dumps(row), flush=True)
                if args.out:
                    with open(args.out, "a") as f:
                        f.write(json.dumps(row) + "\n")
    print(table(rows))


if __name__ == "__main__":
    main()
