"""Sweeps: a scenario over a grid of parameters and seeds, on Dask's ``distributed``.

    sparedof sweep tasks/paper_4dof.py --param case=2 --grid noise_px=0,0.1,0.3 \\
        --seeds 0:10 --out out/noise
    sparedof sweep ... --scheduler tcp://10.0.0.5:8786     # an existing Dask cluster

From Python (what the benchmarks call)::

    from sparedof.sweep import run_sweep
    result = run_sweep("tasks/paper_4dof.py", grid={"noise_px": [0, 0.1]},
                       params={"case": "2"}, seeds=range(10), out="out/noise")
    result.rows          # one dict per run (see sparedof.sweep.table)

Every point (one value per grid parameter, one seed) is one run of the scenario
file, as ``sparedof run FILE --param ...`` would do it; its record (the ``--json``
summary, parameters, seed, wall time, status) is written atomically to
``OUT/runs/<id>.json`` as it finishes. A re-run of the same sweep skips the points
already complete. At the end: ``OUT/sweep.csv`` (and ``sweep.parquet`` with
pyarrow), ``OUT/sweep.md`` (grouped by the grid parameters: counts and medians),
``OUT/sweep.png`` (``metric`` against the first grid parameter). The layout and the
statuses: :mod:`sparedof.sweep.store`; the engine: :mod:`sparedof.sweep.engine`.

A study that needs more of each run than its summary (something read from the run's
objects while it runs, from its log after) passes ``measure``: see
:mod:`sparedof.sweep.worker`; its values are the table's ``measure.*`` columns.
"""

from __future__ import annotations

import os
import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from sparedof.sweep.engine import SweepEngineError, cluster_client, run_points
from sparedof.sweep.points import Point, expand, parse_grid, parse_seeds
from sparedof.sweep.progress import SweepProgress
from sparedof.sweep.store import SweepStore, to_json
from sparedof.sweep.worker import Measure

__all__ = [
    "OUTCOMES",
    "Measure",
    "SweepEngineError",
    "SweepResult",
    "parse_grid",
    "parse_seeds",
    "run_sweep",
]

OUTCOMES = (
    "rms_image_error_px",
    "redundancy.count",
    "redundancy.true_count",
    "redundancy.first_detection_s",
    "redundancy.null_angle_deg",
    "redundancy.worst_latched_angle_deg",
    "point_wall_time_s",
)
"""The outcomes ``sweep.md`` gives medians of (those the runs have)."""


@dataclass
class SweepResult:
    """What :func:`run_sweep` did.

    Attributes:
        out: the sweep's folder.
        points: every point of the sweep, in order.
        records: their records, in the same order.
        rows: the table (one dict per run, see :mod:`sparedof.sweep.table`).
        ran: points run now; skipped: points already complete before.
        failed: rows of this sweep whose status is not ``ok``.
        wall_time_s: the sweep's wall time, cluster start included, s.
        files: the files written at the end.
    """

    out: Path
    points: list[Point]
    records: list[dict[str, Any]]
    rows: list[dict[str, Any]]
    ran: int
    skipped: int
    failed: int
    wall_time_s: float
    files: list[Path] = field(default_factory=list)


def _grid_values(grid: Mapping[str, Any] | Sequence[str] | None) -> dict[str, list[Any]]:
    if grid is None:
        return {}
    if isinstance(grid, Mapping):
        return {str(k): list(v) if not isinstance(v, str) else [v] for k, v in grid.items()}
    return dict(parse_grid(list(grid)))


def measure_name(measure: Measure | None) -> str | None:
    """``module:qualified name`` of a measure (part of the points' ids), None for None.

    Raises:
        ScenarioError: ``measure`` is not callable.
    """
    from sparedof.errors import ScenarioError

    if measure is None:
        return None
    if not callable(measure):
        raise ScenarioError(f"measure must be a function measure(run, parameters), got {measure!r}")
    module = getattr(measure, "__module__", None) or type(measure).__module__
    return f"{module}:{getattr(measure, '__qualname__', type(measure).__qualname__)}"


def _record(path: Path, sf: Any, point: Point, outcome: dict[str, Any]) -> dict[str, Any]:
    return {
        "id": point.id,
        "index": point.index,
        "status": outcome.get("status", "lost"),
        "scenario": sf.name,
        "file": str(path),
        "grid": point.grid,
        "seed": point.seed,
        "parameters": point.parameters,
        "wall_time_s": outcome.get("wall_time_s"),
        "worker": outcome.get("worker"),
        "pid": outcome.get("pid"),
        "error": outcome.get("error"),
        "traceback": outcome.get("traceback"),
        "summary": outcome.get("summary"),
    }


def _finish(
    store: SweepStore,
    path: Path,
    sf: Any,
    points: list[Point],
    grid_names: list[str],
    metric: str,
) -> tuple[list[dict[str, Any]], list[dict[str, Any]], list[Path]]:
    """Read every point's record back; write the table, sweep.md and the figure."""
    from sparedof.sweep.figure import outcome_figure
    from sparedof.sweep.table import flatten, parquet_bytes, to_csv, to_markdown

    records = []
    for p in points:
        rec = store.read(p.id)
        records.append(rec or _record(path, sf, p, {"error": "not run"}))
    rows = flatten(records, grid_names)
    files = [store.write_text("sweep.csv", to_csv(rows))]
    data = parquet_bytes(rows)
    if data is not None:
        from sparedof.sweep.store import write_atomic

        files.append(write_atomic(store.root / "sweep.parquet", data))
    keys = [*grid_names, "run"]
    outcomes = [metric, *(o for o in OUTCOMES if o != metric)]
    title = f"sweep of {sf.name}: {len(points)} points"
    files.append(store.write_text("sweep.md", to_markdown(rows, keys, outcomes, title)))
    if grid_names:
        fig = outcome_figure(rows, grid_names[0], metric, store.root / "sweep.png")
        if fig is not None:
            files.append(fig)
    return records, rows, files


def run_sweep(
    file: str | os.PathLike[str],
    out: str | os.PathLike[str],
    grid: Mapping[str, Iterable[Any]] | Sequence[str] | None = None,
    params: Mapping[str, Any] | None = None,
    seeds: Iterable[int] | str | None = None,
    scheduler: str | None = None,
    workers: int | None = None,
    keep_logs: bool = False,
    quiet: bool = True,
    metric: str = "rms_image_error_px",
    client: Any = None,
    connect_timeout_s: float = 30.0,
    measure: Measure | None = None,
) -> SweepResult:
    """Run a scenario file over a grid and seeds; see the module docstring.

    Args:
        file: the scenario file (``tasks/paper_4dof.py``).
        out: the sweep's folder (created; an existing sweep there is resumed).
        grid: ``{name: values}``, or ``["name=v1,v2", ...]`` as on the command line.
        params: fixed ``{name: value}`` of every point (strings parsed like --param).
        seeds: the ``seed`` parameter's values (``range(10)``, ``"0:10"``); None: the
            scenario's own seed.
        scheduler: a Dask scheduler's address; None: a local cluster.
        workers: processes of the local cluster (default: one per core).
        keep_logs: also keep every run's ``.npz`` log under ``OUT/logs/``.
        quiet: no progress display (else one on stderr when it is a terminal).
        metric: the summary column of the figure (and the first median of sweep.md).
        client: an open ``distributed.Client`` to use (then scheduler/workers unused).
        connect_timeout_s: how long to wait for ``scheduler`` to answer, s.
        measure: ``measure(run, parameters)`` -> ``finish(log)`` -> dict, run on the
            workers for every run (:mod:`sparedof.sweep.worker`); a module-level
            function the workers can import. Its name is part of the points' ids.

    Raises:
        ScenarioError, ParameterNotFound: the file, a grid or fixed parameter, a value,
            a ``measure`` that is not callable.
        SweepEngineError: the cluster cannot be started or reached.
    """
    from sparedof.scenario import load_scenario

    t0 = time.perf_counter()
    if scheduler is not None and workers is not None:
        raise SweepEngineError(
            "--workers applies to the local cluster only; a --scheduler's workers are "
            "started with 'dask worker'"
        )
    path = Path(file).resolve()
    sf = load_scenario(path)
    grid_values = _grid_values(grid)
    given = parse_seeds(seeds) if isinstance(seeds, str) else seeds
    seed_list = None if given is None else list(given)
    tag = measure_name(measure)
    points = expand(sf, grid_values, params, seed_list, tag)
    store = SweepStore(out)
    manifest = {
        "scenario": sf.name,
        "file": str(path),
        "grid": grid_values,
        "parameters": dict(params or {}),
        "seeds": seed_list,
        "measure": tag,
        "points": [p.id for p in points],
    }
    store.write_text("sweep.json", to_json(manifest))
    todo = [p for p in points if not store.is_complete(p.id)]
    progress = SweepProgress(len(points), len(points) - len(todo), enabled=False if quiet else None)
    ran = 0
    if todo:

        def finish(point: Point, outcome: dict[str, Any]) -> dict[str, Any]:
            return _record(path, sf, point, outcome)

        def done(record: dict[str, Any]) -> None:
            progress.update(record["status"] == "ok")

        if client is not None:
            ran = run_points(client, str(path), todo, store, finish, keep_logs, done, measure)
        else:
            with cluster_client(scheduler, workers, quiet, connect_timeout_s) as own:
                ran = run_points(own, str(path), todo, store, finish, keep_logs, done, measure)
    progress.close()
    records, rows, files = _finish(store, path, sf, points, list(grid_values), metric)
    failed = sum(1 for r in rows if r.get("status") != "ok")
    return SweepResult(
        out=store.root,
        points=points,
        records=records,
        rows=rows,
        ran=ran,
        skipped=len(points) - len(todo),
        failed=failed,
        wall_time_s=time.perf_counter() - t0,
        files=files,
    )
