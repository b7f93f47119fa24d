"""The studies of many runs among the benchmarks run them through ``sparedof.sweep``.

A study is a list of sweeps, each a sub-folder and the keyword arguments of
:func:`sparedof.sweep.run_sweep` (``file``, ``grid``, ``params``, ``seeds``,
``measure``), all run on one Dask cluster, a few sweeps at a time so the workers stay
fed. The cluster: a ``distributed.LocalCluster`` of one worker process per core on
127.0.0.1 (``--workers N`` to change that), or the cluster whose scheduler is
``--scheduler tcp://HOST:PORT``. Its workers import ``benchmarks`` (a study's
``measure`` lives there) and read the scenario files at the same paths as here:
start them from a checkout at the same path, with the repo root on the path, e.g.
``PYTHONPATH=$PWD/src:$PWD dask worker tcp://HOST:PORT``.

Every run's record goes to ``OUT/<sub>/runs/`` (OUT: ``--out``, default
``out/bench/<study>`` or ``$SPAREDOF_BENCH_OUT/<study>``), emptied first unless
``--resume``, which keeps the runs already complete there.
"""

from __future__ import annotations

import argparse
import concurrent.futures
import importlib
import os
import shutil
import sys
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

__all__ = ["add_arguments", "importable", "ok_records", "out_folder", "run_study", "slug"]

Job = tuple[str, dict[str, Any]]
"""(sub-folder, keyword arguments of ``run_sweep``) of one sweep of a study."""


def apply_flags(args: argparse.Namespace) -> None:
    """``--record`` and ``--quick`` of a study's own parser, as the harness reads them
    (``SPAREDOF_BENCH_RECORD``, ``SPAREDOF_BENCH_QUICK``)."""
    if getattr(args, "record", False):
        os.environ["SPAREDOF_BENCH_RECORD"] = "1"
    if getattr(args, "quick", False):
        os.environ["SPAREDOF_BENCH_QUICK"] = "1"  # the harness's short timings


def add_arguments(ap: argparse.ArgumentParser) -> None:
    """The options every study shares: --out, --resume, --scheduler, --workers."""
    ap.add_argument("--out", default=None, help="the runs' folder (default: out/bench/<study>)")
    ap.add_argument("--resume", action="store_true", help="keep the runs already in --out")
    ap.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="an existing Dask scheduler, tcp://HOST:PORT (default: a local cluster)",
    )
    ap.add_argument(
        "--workers", type=int, default=None, help="local worker processes (default: one per core)"
    )


def slug(label: str) -> str:
    """A case's label as a folder name: ``outliers 5 % at 300 px`` -> ``outliers_5_at_300_px``."""
    return "_".join("".join(c if c.isalnum() or c == "." else " " for c in label).split())


def out_folder(args: argparse.Namespace, study: str) -> Path:
    """``--out``, or ``<the benchmarks' output folder>/<study>`` (``out/bench``: run
    records never go to the tracked tree, with ``--record`` neither)."""
    from benchmarks.harness import out_root

    return Path(args.out) if args.out else out_root() / study


def importable(fn: Callable[..., Any]) -> Callable[..., Any]:
    """``fn`` itself, or, when it was defined in a module run as ``python -m NAME``, the
    same function of module ``NAME`` (so the workers import it by name, and its name
    in the points' ids is the same however the benchmark was started)."""
    if getattr(fn, "__module__", None) != "__main__":
        return fn
    spec = getattr(sys.modules["__main__"], "__spec__", None)
    if spec is None or not spec.name:
        return fn  # a script run by its path: Dask ships the function by value
    return getattr(importlib.import_module(spec.name), fn.__qualname__)  # type: ignore[no-any-return]


def run_study(
    jobs: Sequence[Job],
    out: Path,
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    resume: bool = False,
    name: str = "study",
) -> dict[str, Any]:
    """Run every sweep of ``jobs`` on one cluster (module docstring).

    Returns:
        ``{sub-folder: SweepResult}`` in the order of ``jobs``.

    Raises:
        SweepEngineError: the cluster cannot be started or reached.
        ScenarioError, ParameterNotFound: a job's file, parameters or values.
    """
    from sparedof.sweep import run_sweep
    from sparedof.sweep.engine import cluster_client

    if out.exists() and not resume:
        shutil.rmtree(out)
    results: dict[str, Any] = {}
    with (
        cluster_client(scheduler, workers, quiet=True) as client,
        concurrent.futures.ThreadPoolExecutor(3) as pool,  # keeps the workers fed
    ):
        futures = {}
        for sub, kw in jobs:
            kw = dict(kw)
            if kw.get("measure") is not None:
                kw["measure"] = importable(kw["measure"])
            futures[pool.submit(run_sweep, out=out / sub, client=client, **kw)] = sub
        for fut in concurrent.futures.as_completed(futures):
            sub = futures[fut]
            results[sub] = result = fut.result()
            print(f"[{name}] {sub}: {len(result.rows)} runs, {result.failed} not ok", flush=True)
    return {sub: results[sub] for sub, _ in jobs}


def ok_records(
    result: Any, name: str = "study"
) -> Iterator[tuple[dict[str, Any], str, Mapping[str, Any]]]:
    """(record, run name, run summary) of each run of a sweep that ran; the others are
    printed (``[name] sub: point (status): error``) and left out."""
    for rec in result.records:
        if rec.get("status") != "ok":
            status, error = rec.get("status"), str(rec.get("error"))
            if "deserializ" in error:
                error += " (do the workers import benchmarks? see benchmarks/sweep_study.py)"
            print(f"[{name}] {result.out}: {rec.get('id')} ({status}): {error}", flush=True)
            continue
        for run, summary in (rec.get("summary") or {}).items():
            yield rec, run, summary
