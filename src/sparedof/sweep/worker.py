"""What a Dask worker runs for one point of a sweep: the scenario, its summary.

:func:`run_point` is shipped to the workers by reference (they import it), so every
worker needs this ``sparedof`` and the scenario file at the same path (on one
machine, or a shared folder on a cluster). It never raises for the scenario's own
failures: an exception is returned as a ``failed`` record with its traceback, so a
Dask retry (kept for a lost worker) never repeats a run that failed by itself.

A ``measure`` (see :data:`Measure`) adds what a study needs beyond the ``--json``
summary: called on the worker with each built run and the point's parameters before
the run executes (it may watch the run's objects), it returns a function of the run's
log whose dict goes to the run's summary under ``measure``. It is shipped by
reference too: a module-level function of a module the workers can import.
"""

from __future__ import annotations

import hashlib
import os
import socket
import tempfile
import time
import traceback
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

__all__ = ["Measure", "run_point", "scenario_summary"]

Measure = Callable[[Any, dict[str, Any]], Callable[[Any], Mapping[str, Any]]]
"""``measure(run, parameters)`` -> ``finish(log)`` -> ``{name: JSON-able value}``."""

_LOADED: dict[tuple[str, str], Any] = {}


def _scenario(path: str) -> Any:
    """The scenario file loaded once per worker process (per content)."""
    from sparedof.scenario import load_scenario

    digest = hashlib.sha256(Path(path).read_bytes()).hexdigest()
    key = (path, digest)
    if key not in _LOADED:
        _LOADED[key] = load_scenario(path)
    return _LOADED[key]


def scenario_summary(
    sf: Any, parameters: dict[str, Any], measure: Measure | None = None
) -> tuple[dict[str, Any], dict[str, Any]]:
    """Build and run every run of a loaded scenario, quietly: (summary, logs).

    The summary is what ``sparedof run FILE --json`` writes: ``{run name: run
    summary}``, each with the ``parameters``, the ``scenario`` name and, when the file
    has ``report(log)``, its ``report``; with ``measure`` (module docstring), also its
    ``measure``.
    """
    from sparedof.report import summarize

    scenario = sf.build(parameters)
    logs, measured = {}, {}
    for run in scenario.runs:
        finish = measure(run, dict(scenario.parameters)) if measure is not None else None
        logs[run.name] = run.execute(progress=False)
        if finish is not None:
            measured[run.name] = dict(finish(logs[run.name]))
    summary = summarize(logs)
    for name in summary:
        summary[name]["parameters"] = scenario.parameters
        summary[name]["scenario"] = scenario.name
        if sf.report is not None:
            summary[name]["report"] = sf.report(logs[name])
        if name in measured:
            summary[name]["measure"] = measured[name]
    return summary, logs


def _log_bytes(logs: dict[str, Any]) -> dict[str, bytes]:
    out: dict[str, bytes] = {}
    with tempfile.TemporaryDirectory(prefix="sparedof-sweep-") as tmp:
        for name, log in logs.items():
            path = log.save(Path(tmp) / f"{name}.npz")
            out[name] = path.read_bytes()
    return out


def run_point(
    path: str,
    parameters: dict[str, Any],
    keep_logs: bool = False,
    measure: Measure | None = None,
) -> dict[str, Any]:
    """Run one point; return its record (``status`` ``ok`` or ``failed``).

    Args:
        path: the scenario file (absolute; read on the worker).
        parameters: the resolved parameters of the point.
        keep_logs: also return every run's ``.npz`` log as bytes (``logs``).
        measure: what to measure beyond the summary (module docstring); None: nothing.

    Returns:
        ``{"status", "summary", "wall_time_s", "worker", "pid", "error",
        "traceback", "logs"}``; ``wall_time_s`` is the worker's wall time of the
        whole point (load, build, run, summary), s.
    """
    t0 = time.perf_counter()
    record: dict[str, Any] = {
        "status": "ok",
        "summary": None,
        "error": None,
        "traceback": None,
        "worker": socket.gethostname(),
        "pid": os.getpid(),
        "logs": None,
    }
    try:
        summary, logs = scenario_summary(_scenario(path), parameters, measure)
        record["summary"] = summary
        if keep_logs:
            record["logs"] = _log_bytes(logs)
    except Exception as exc:  # the run's own failure is data, not a crash of the sweep
        record["status"] = "failed"
        record["error"] = f"{type(exc).__name__}: {exc}"
        record["traceback"] = traceback.format_exc(limit=20)
    record["wall_time_s"] = time.perf_counter() - t0
    return record
