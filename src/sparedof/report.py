"""Run summaries: what a run achieved, per task, and the table ``sparedof`` prints.

Everything here reads a :class:`~sparedof.log.Log` only (the sim stores in
``log.meta`` what the report needs: ``report`` (primary task, joint goals, RMS
window), ``final`` (per adaptive task, the detected and the true null space at the
end of the run) and ``wall_time_s``), so a saved run can be summarised again later.

Per task (``summary["tasks"][name]``):

- ``rms_error``: RMS of the task error over t >= ``after_s`` and over its components
  (px for a visual servo, rad for a posture), None if the run is shorter;
- ``final_error_norm``: ‖e‖ at the last step;
- ``redundancy`` (tasks that detect it): ``count`` (redundant directions at the end),
  ``first_detection_s``, ``detection_times_s`` (every "detect" event), ``events``
  (detections and releases), ``true_count`` and ``null_angle_deg``: the largest
  principal angle between the detected null space at the end of the run and the
  true one from Pinocchio (None when nothing was detected; when the dimensions
  differ, how far the smaller one is from lying inside the larger: compare
  ``count`` with ``true_count``); from the truth's checks during the run, while
  something was latched (``sparedof.sim.latch_watch``): ``worst_latched_angle_deg``
  (largest angle of the latched span from inside the true null space at any check,
  90 when it held more directions than the truth; None if nothing was latched),
  ``latched_checks``, ``max_latched_count``, ``over_count`` and ``first_right_s``
  (first check with the true count within 5°).

A run's summary adds ``dt``, ``steps``, ``duration_s``, ``wall_time_s``, the primary
task's ``rms_image_error_px`` and ``redundancy`` hoisted to the top, and per joint goal
``<key>_final`` and ``<key>_settle_time_s`` (first time after which the joint stays
within ``tol`` of the target to the end; None if it never does). See docs/summary.md.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from sparedof.estimation.certified import STATUS_REASONS
from sparedof.log import Log
from sparedof.plots.evidence import evidence_series
from sparedof.subspace import largest_angle_deg

__all__ = [
    "format_table",
    "principal_angle_deg",
    "rms_after",
    "settle_time",
    "summarize",
    "summarize_run",
]


def principal_angle_deg(a: np.ndarray, b: np.ndarray) -> float | None:
    """Largest principal angle between span(a) and span(b), degrees in [0, 90].

    :func:`sparedof.subspace.largest_angle_deg`: with different dimensions, how far the
    smaller span is from lying inside the larger (0: contained); None if either is empty.
    """
    return largest_angle_deg(a, b)


def rms_after(t: np.ndarray, e: np.ndarray, after_s: float) -> float | None:
    """RMS of ``e`` (K, m) over the steps with t >= after_s and over its components."""
    e = np.asarray(e, dtype=float)
    mask = np.asarray(t) >= after_s - 1e-12
    if not mask.any():
        return None
    sel = e[mask]
    sel = sel[np.all(np.isfinite(sel.reshape(sel.shape[0], -1)), axis=1)]
    if sel.size == 0:
        return None
    return float(np.sqrt(np.mean(sel**2)))


def settle_time(t: np.ndarray, y: np.ndarray, target: float, tol: float) -> float | None:
    """First time from which |y − target| <= tol to the end of the run, s; None if never."""
    inside = np.abs(np.asarray(y, dtype=float) - target) <= tol
    if inside.size == 0 or not inside[-1]:
        return None
    outside = np.flatnonzero(~inside)
    k = 0 if outside.size == 0 else int(outside[-1]) + 1
    return float(t[k])


def _joint_index(log: Log, joint: str | int) -> int:
    if isinstance(joint, str):
        from sparedof.errors import JointNotFound

        if joint not in log.joint_names:
            raise JointNotFound(joint, log.joint_names, context="this log")
        return log.joint_names.index(joint)
    return int(joint)


def _task_summary(log: Log, name: str, after_s: float) -> dict[str, Any]:
    data = log.tasks[name]
    out: dict[str, Any] = {"rms_error": None, "final_error_norm": None}
    if "error" in data and len(log):
        err = np.asarray(data["error"], dtype=float).reshape(len(log), -1)
        out["rms_error"] = rms_after(log.t, err, after_s)
        out["final_error_norm"] = float(np.linalg.norm(err[-1]))
    final = (log.meta.get("final") or {}).get(name)
    events = log.detections_of(name)
    if final is not None or events or "rank" in data:
        detected = np.asarray((final or {}).get("redundant_directions", []), dtype=float)
        detected = detected.reshape(log.q.shape[1], -1) if detected.size else np.zeros((0, 0))
        truth_raw = (final or {}).get("true_null_space")
        truth = None if truth_raw is None else np.asarray(truth_raw, dtype=float)
        if truth is not None:
            truth = truth.reshape(log.q.shape[1], -1) if truth.size else None
        count = int(detected.shape[1]) if detected.size else 0
        detect_times = [float(d.t) for d in events if d.kind == "detect"]
        out["redundancy"] = {
            "count": count,
            "first_detection_s": detect_times[0] if detect_times else None,
            "detection_times_s": detect_times,
            "events": [
                {"t": float(d.t), "step": int(d.step), "kind": d.kind, "k": _k(d.directions)}
                for d in events
            ],
            "true_count": None if truth_raw is None else (0 if truth is None else truth.shape[1]),
            "null_angle_deg": (
                principal_angle_deg(detected, truth)
                if count and truth is not None
                else (90.0 if count and truth_raw is not None else None)  # truth is {0}
            ),
            "feasible": (final or {}).get("feasible"),
            "feasibility": (final or {}).get("feasibility"),
            "true_feasible": (final or {}).get("true_feasible"),
        }
        for key in _WATCHED:  # the truth's checks while latched (sparedof.sim.latch_watch)
            out["redundancy"][key] = (final or {}).get(key)
        out["redundancy"]["status"] = _detector_status(log, name)
    if "stuck" in data and len(log):
        out["held_joints"] = _held_intervals(log, np.asarray(data["stuck"], dtype=float))
    return out


def _detector_status(log: Log, task: str) -> dict[str, Any] | None:
    """Why a certified detector spared nothing (more), from its logged evidence
    (``sparedof.plots.evidence.evidence_series``): ``reason`` at the last step, ``share``
    (of the logged steps, per reason that occurred) and ``evidence_noise_px`` (σ̂ at the
    end); None for a task without it (e.g. the paper's gap detector)."""
    series = evidence_series(log, task)
    if series is None:
        return None
    counts = np.bincount(series.reason, minlength=len(STATUS_REASONS))
    rows = series.reason.size
    return {
        "reason": STATUS_REASONS[series.reason[-1]],
        "share": {STATUS_REASONS[i]: float(c) / rows for i, c in enumerate(counts) if c},
        "evidence_noise_px": float(series.noise[-1]),
    }


def _held_intervals(log: Log, stuck: np.ndarray) -> list[dict[str, Any]]:
    """``[{"joint", "from_s", "to_s"}]``: when a JointGuard held each joint (to_s None:
    to the end of the run), from its per-step ``stuck`` mask (K, n)."""
    stuck = stuck.reshape(len(log), -1) > 0.5
    out: list[dict[str, Any]] = []
    for j in range(stuck.shape[1]):
        edges = np.diff(np.concatenate([[0], stuck[:, j].astype(int), [0]]))
        starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
        for a, b in zip(starts, ends, strict=True):
            to_s = float(log.t[b]) if b < len(log) else None
            out.append({"joint": log.joint_names[j], "from_s": float(log.t[a]), "to_s": to_s})
    return out


_WATCHED = (
    "worst_latched_angle_deg",
    "latched_checks",
    "max_latched_count",
    "over_count",
    "first_right_s",
    "true_null_turn_deg",  # how fast the truth turns (sparedof.sim.null_turn)
    "true_null_turn_p90_deg",
    "true_null_turn_horizon_s",
)


def _k(directions: Any) -> int:
    d = np.asarray(directions)
    return int(d.shape[1]) if d.ndim == 2 else 0


def summarize_run(log: Log, wall_time_s: float | None = None) -> dict[str, Any]:
    """The summary of one run (see the module docstring and docs/summary.md)."""
    spec = log.meta.get("report") or {}
    after_s = float(spec.get("after_s", 1.0))
    names = list(log.tasks)
    primary = spec.get("primary") or (names[0] if names else None)
    wall = wall_time_s if wall_time_s is not None else log.meta.get("wall_time_s")
    out: dict[str, Any] = {
        "label": spec.get("label") or log.meta.get("name"),
        "description": spec.get("description", ""),
        "dt": log.dt or log.meta.get("dt"),
        "steps": len(log),
        "duration_s": float(log.t[-1] + (log.dt or 0.0)) if len(log) else 0.0,
        "wall_time_s": None if wall is None else float(wall),
        "primary_task": primary,
        "rms_image_error_px": None,
        "redundancy": None,
    }
    if log.meta.get("stopped"):
        out["stopped"] = log.meta["stopped"]
    tasks = {name: _task_summary(log, name, after_s) for name in names}
    if primary in tasks:
        out["rms_image_error_px"] = tasks[primary]["rms_error"]
        out["redundancy"] = tasks[primary].get("redundancy")
    for goal in spec.get("joint_goals", []):
        j = _joint_index(log, goal["joint"])
        key = goal.get("key") or (goal["joint"] if isinstance(goal["joint"], str) else f"q{j + 1}")
        y = log.q[:, j] if len(log) else np.zeros(0)
        out[f"{key}_final"] = float(y[-1]) if y.size else None
        out[f"{key}_target"] = float(goal["target"])
        out[f"{key}_settle_time_s"] = settle_time(
            log.t, y, float(goal["target"]), float(goal["tol"])
        )
        out[f"{key}_closest"] = float(np.min(np.abs(y - goal["target"]))) if y.size else None
    out["tasks"] = tasks
    return out


def summarize(logs: Mapping[str, Log]) -> dict[str, Any]:
    """``{run name: run summary}`` for several runs (the ``summary.json`` content)."""
    return {name: summarize_run(log) for name, log in logs.items()}


# --------------------------------------------------------------------------- table
def _fmt(value: Any, digits: int = 3, unit: str = "") -> str:
    if value is None:
        return "-"
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        return f"{value:.{digits}f}{unit}"
    return f"{value}{unit}"


def _times(values: Sequence[float]) -> str:
    if not values:
        return "none"
    shown = ", ".join(f"{v:.2f}" for v in values[:3])
    return shown + (f" (+{len(values) - 3})" if len(values) > 3 else "")


def _status_cell(status: Mapping[str, Any] | None) -> str:
    """ "reason (σ̂ x.xx px)" of a certified detector's status at the end; "-" without."""
    if not status:
        return "-"
    return f"{status['reason']} (σ̂ {status['evidence_noise_px']:.2f} px)"


def format_table(summary: Mapping[str, Mapping[str, Any]]) -> str:
    """The compact table printed by ``sparedof paper`` and ``sparedof run``: one column a run."""
    runs = list(summary)
    if not runs:
        return "(no runs)"
    rows: list[tuple[str, list[str]]] = []
    rows.append(("", [str(summary[r].get("label") or r) for r in runs]))
    rows.append(("redundancy found at (s)", []))
    rows.append(("redundant directions (true)", []))
    rows.append(("null-space angle to truth (deg)", []))
    statuses = [((summary[r].get("redundancy") or {}).get("status") or {}) for r in runs]
    if any(statuses):
        rows.append(("detector status at the end", []))
    goal_keys: list[str] = []
    for r in runs:
        for k in summary[r]:
            if k.endswith("_settle_time_s"):
                base = k[: -len("_settle_time_s")]
                if base not in goal_keys:
                    goal_keys.append(base)
    for base in goal_keys:
        rows.append((f"final {base} (rad)", []))
        rows.append((f"{base} settles at (s)", []))
    rows.append(("RMS image error after 1 s (px)", []))
    rows.append(("simulation wall time (s)", []))
    for r in runs:
        s = summary[r]
        red = s.get("redundancy") or {}
        vals = [
            _times(red.get("detection_times_s", [])) if red else "n/a",
            (
                _fmt(red.get("count"))
                + ("" if red.get("true_count") is None else f" ({red['true_count']})")
            )
            if red
            else "n/a",
            _fmt(red.get("null_angle_deg"), 2) if red else "n/a",
        ]
        if any(statuses):
            vals.append(_status_cell(red.get("status")) if red else "n/a")
        for base in goal_keys:
            target = s.get(f"{base}_target")
            vals.append(
                _fmt(s.get(f"{base}_final"), 4)
                + (f" (goal {target:.4f})" if isinstance(target, float) else "")
            )
            settle = s.get(f"{base}_settle_time_s")
            vals.append("never" if settle is None and f"{base}_final" in s else _fmt(settle, 2))
        vals.append(_fmt(s.get("rms_image_error_px"), 2))
        vals.append(_fmt(s.get("wall_time_s"), 2))
        for i, v in enumerate(vals, start=1):
            rows[i][1].append(v)
    w0 = max(len(label) for label, _ in rows)
    widths = [max(len(cells[j]) for _, cells in rows) for j in range(len(runs))]
    lines = []
    for i, (label, cells) in enumerate(rows):
        line = (
            label.ljust(w0)
            + "  "
            + "  ".join(c.rjust(w) for c, w in zip(cells, widths, strict=True))
        )
        lines.append(line.rstrip())
        if i == 0:
            lines.append("-" * len(lines[0]))
    return "\n".join(lines)
