"""A sweep's results as one table: a row per run, written as CSV (and Parquet).

Row columns, in order: ``point`` (the point's id), ``index``, ``status``, ``run``
(the scenario's run name, e.g. ``case2``), the grid parameters, ``seed``,
``point_wall_time_s`` (the worker's time for the whole point, s), ``error``, then
the scalar fields of the run's summary (what ``sparedof run --json`` writes):
top-level ones under their names (``rms_image_error_px``, ``theta3_final`` ...),
those of ``redundancy``, ``report`` and ``measure`` (what a sweep's measure added) as
``redundancy.count``, ``report.x``, ``measure.x`` ....
Lists and nested tables (events, tasks, parameters) are left out; they are in the
run's record. A point that failed before it had a summary gives one row with an
empty ``run``.
"""

from __future__ import annotations

import csv
import io
import math
import statistics
from collections.abc import Mapping, Sequence
from typing import Any

__all__ = ["flatten", "group_medians", "parquet_bytes", "to_csv", "to_markdown"]

_NESTED = ("redundancy", "report", "measure")
_LEFT_OUT = {"parameters", "tasks", "scenario", "description", "label", "primary_task"}


def _scalar(value: Any) -> bool:
    return value is None or isinstance(value, (bool, int, float, str))


def _summary_fields(run_summary: Mapping[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in run_summary.items():
        if key in _LEFT_OUT:
            continue
        if key in _NESTED and isinstance(value, Mapping):
            for sub, v in value.items():
                if _scalar(v):
                    out[f"{key}.{sub}"] = v
                elif isinstance(v, Mapping):  # e.g. redundancy.status: its scalars
                    out.update({f"{key}.{sub}.{k}": w for k, w in v.items() if _scalar(w)})
        elif key in _NESTED and value is None:
            out[f"{key}.count"] = None
        elif _scalar(value):
            out[key] = value
    return out


def flatten(records: Sequence[Mapping[str, Any]], grid_names: Sequence[str]) -> list[dict]:
    """The table's rows (see the module docstring), in the records' order."""
    rows: list[dict[str, Any]] = []
    for rec in records:
        base: dict[str, Any] = {
            "point": rec.get("id"),
            "index": rec.get("index"),
            "status": rec.get("status"),
            "run": "",
        }
        base.update({name: (rec.get("grid") or {}).get(name) for name in grid_names})
        base["seed"] = rec.get("seed")
        base["point_wall_time_s"] = rec.get("wall_time_s")
        base["error"] = rec.get("error") or ""
        summary = rec.get("summary") or {}
        if not summary:
            rows.append(base)
        for run, run_summary in summary.items():
            rows.append({**base, "run": run, **_summary_fields(run_summary)})
    return rows


def _columns(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    cols: dict[str, None] = {}
    for row in rows:
        cols.update(dict.fromkeys(row))
    return list(cols)


def to_csv(rows: Sequence[Mapping[str, Any]]) -> str:
    """CSV text of the rows (None as an empty cell, floats with repr precision)."""
    cols = _columns(rows)
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=cols, restval="", lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: ("" if v is None else v) for k, v in row.items()})
    return buf.getvalue()


def parquet_bytes(rows: Sequence[Mapping[str, Any]]) -> bytes | None:
    """The rows as a Parquet file's bytes when pyarrow is installed; None if it is not."""
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return None
    cols = _columns(rows)
    table = pa.Table.from_pylist([{c: row.get(c) for c in cols} for row in rows])
    buf = io.BytesIO()
    pq.write_table(table, buf)
    return buf.getvalue()


def _number(value: Any) -> float | None:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return None
    return float(value) if math.isfinite(value) else None


def group_medians(
    rows: Sequence[Mapping[str, Any]], keys: Sequence[str], outcomes: Sequence[str]
) -> list[dict[str, Any]]:
    """Per group of equal ``keys`` (first-seen order): ``runs``, ``ok``, ``failed``, and per
    outcome its median over the rows where it is a number and how many those are."""
    groups: dict[tuple, list[Mapping[str, Any]]] = {}
    for row in rows:
        groups.setdefault(tuple(row.get(k) for k in keys), []).append(row)
    out = []
    for values, members in groups.items():
        entry: dict[str, Any] = dict(zip(keys, values, strict=True))
        entry["runs"] = len(members)
        entry["ok"] = sum(1 for r in members if r.get("status") == "ok")
        entry["failed"] = len(members) - entry["ok"]
        for name in outcomes:
            nums = [x for x in (_number(r.get(name)) for r in members) if x is not None]
            entry[name] = statistics.median(nums) if nums else None
            entry[f"{name}#"] = len(nums)
        out.append(entry)
    return out


def _cell(value: Any) -> str:
    if value is None:
        return "-"
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


def to_markdown(
    rows: Sequence[Mapping[str, Any]], keys: Sequence[str], outcomes: Sequence[str], title: str
) -> str:
    """``sweep.md``: the groups of :func:`group_medians` as a Markdown table.

    Each outcome's cell is ``median (n)``: n is the number of runs of the group where
    it is defined (e.g. a detection time only where something was detected).
    """
    present = [o for o in outcomes if any(_number(r.get(o)) is not None for r in rows)]
    groups = group_medians(rows, keys, present)
    head = [*keys, "runs", "ok", "failed", *(f"median {o}" for o in present)]
    lines = [f"# {title}", "", "| " + " | ".join(head) + " |"]
    lines.append("|" + "|".join("---" for _ in head) + "|")
    for g in groups:
        cells = [_cell(g[k]) for k in keys] + [str(g["runs"]), str(g["ok"]), str(g["failed"])]
        cells += [f"{_cell(g[o])} ({g[o + '#']})" for o in present]
        lines.append("| " + " | ".join(cells) + " |")
    failed = [r for r in rows if r.get("status") != "ok"]
    if failed:
        lines += ["", f"{len(failed)} run(s) did not complete:", ""]
        lines += [f"- {r['point']} ({r['status']}): {r.get('error') or '?'}" for r in failed[:50]]
    return "\n".join(lines) + "\n"
