"""A sweep's folder: one small JSON record per run under ``DIR/runs/``, written atomically.

Layout of ``DIR``::

    sweep.json          what was asked (scenario, grid, fixed parameters, seeds, point ids)
    runs/<id>.json      one record per point (see :func:`record_of`)
    logs/<id>-<run>.npz the runs' logs, only with keep_logs
    sweep.csv           the table of all runs (and sweep.parquet when pyarrow is there)
    sweep.md            the table grouped by the grid parameters: counts and medians
    sweep.png           the main outcome against the first grid parameter

A record's ``status`` is ``ok`` (it ran), ``failed`` (the scenario raised: its
``error`` and ``traceback`` say what) or ``lost`` (Dask gave up on it: its worker
died on every attempt, or the sweep was cut before it ran). ``ok`` and ``failed``
records are complete: a re-run of the sweep skips them; ``lost`` ones run again.

Atomic: every file goes through ``sparedof.atomic`` (a temporary file in the same
folder, flushed, renamed over the name), so a sweep killed at any moment leaves
whole records only.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any

from sparedof.errors import SparedofError

__all__ = ["COMPLETE", "SweepStore", "to_json", "write_atomic"]

COMPLETE = ("ok", "failed")


def _finite(obj: Any) -> Any:
    """NaN/inf become None and numpy values plain Python, so the file is strict JSON."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {str(k): _finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite(v) for v in obj]
    tolist = getattr(obj, "tolist", None)  # numpy arrays and scalars
    if callable(tolist):
        return _finite(tolist())
    return obj


def to_json(data: Any) -> str:
    """Strict JSON text of ``data`` (NaN -> null, numpy -> lists, others -> str)."""
    return json.dumps(_finite(data), indent=1, allow_nan=False, default=str) + "\n"


def write_atomic(path: Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (``sparedof.atomic.write_bytes``).

    Raises:
        OutputError: the file cannot be written (full disk, permissions ...).
    """
    from sparedof.atomic import write_bytes

    return write_bytes(path, data)


class SweepStore:
    """The folder of one sweep (see the module docstring).

    Raises:
        SparedofError: ``out`` exists and is not a folder.
    """

    def __init__(self, out: str | os.PathLike[str]) -> None:
        self.root = Path(out)
        if self.root.exists() and not self.root.is_dir():
            raise SparedofError(f"sweep output {str(self.root)!r} exists and is not a folder")
        self.runs = self.root / "runs"
        self.logs = self.root / "logs"

    def record_path(self, point_id: str) -> Path:
        return self.runs / f"{point_id}.json"

    def read(self, point_id: str) -> dict[str, Any] | None:
        """The point's record, or None if it has none (or an unreadable one)."""
        path = self.record_path(point_id)
        try:
            data = json.loads(path.read_text())
        except (OSError, ValueError):
            return None
        return data if isinstance(data, dict) and data.get("id") == point_id else None

    def is_complete(self, point_id: str) -> bool:
        rec = self.read(point_id)
        return rec is not None and rec.get("status") in COMPLETE

    def write_record(self, record: dict[str, Any]) -> Path:
        return write_atomic(self.record_path(str(record["id"])), to_json(record).encode())

    def write_log(self, point_id: str, run: str, data: bytes) -> Path:
        return write_atomic(self.logs / f"{point_id}-{run}.npz", data)

    def write_text(self, name: str, text: str) -> Path:
        return write_atomic(self.root / name, text.encode())
