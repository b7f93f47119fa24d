"""Running the points of a sweep on Dask's ``distributed`` scheduler.

By default a ``distributed.LocalCluster`` of worker processes (one thread each, one
per core) on 127.0.0.1, its HTTP endpoints on 127.0.0.1 too (no dashboard). Given a
scheduler address (``tcp://HOST:PORT``, a scheduler started with ``dask scheduler``
and workers with ``dask worker``), the same points go to that cluster instead.

Each point is one Dask task (:func:`sparedof.sweep.worker.run_point`) with a key
named after the point. When a worker dies, the scheduler re-runs its tasks on
another worker (up to ``distributed.scheduler.allowed-failures`` times, 3 by
default); a task it gives up on comes back as ``KilledWorker`` and is recorded
``lost``. Records are written by this process as results arrive, so the workers
need no access to the output folder.
"""

from __future__ import annotations

import contextlib
import logging
import os
from collections.abc import Callable, Iterator, Sequence
from typing import Any

from sparedof.errors import SparedofError
from sparedof.sweep.points import Point
from sparedof.sweep.store import SweepStore
from sparedof.sweep.worker import Measure, run_point

__all__ = ["SweepEngineError", "cluster_client", "run_points"]


class SweepEngineError(SparedofError):
    """The sweep's cluster cannot be started or reached (the message says which)."""


def _local_cluster(workers: int, quiet: bool) -> Any:
    import dask
    from distributed import LocalCluster

    # the statistical profiler samples every worker's stacks every 10 ms: a sweep of
    # short CPU-bound runs does not need it (the nannies pass this config on)
    with dask.config.set({"distributed.worker.profile.enabled": False}):
        return LocalCluster(
            n_workers=workers,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=None,
            scheduler_kwargs={"dashboard": False, "dashboard_address": "127.0.0.1:0"},
            silence_logs=logging.CRITICAL if quiet else logging.ERROR,
        )


@contextlib.contextmanager
def cluster_client(
    scheduler: str | None = None,
    workers: int | None = None,
    quiet: bool = False,
    timeout_s: float = 30.0,
) -> Iterator[Any]:
    """A ``distributed.Client``: to ``scheduler``, else to a new LocalCluster (closed after).

    Args:
        scheduler: address of a running Dask scheduler (``tcp://127.0.0.1:8786``).
        workers: worker processes of the local cluster (default: one per core);
            not allowed with ``scheduler`` (the cluster's workers are its own).
        quiet: silence Dask's own log messages below CRITICAL.
        timeout_s: how long to wait for the scheduler to answer, s.

    Raises:
        SweepEngineError: ``distributed`` is missing, the local cluster does not
            start, the scheduler does not answer within ``timeout_s``, or ``workers`` is
            given with ``scheduler`` / < 1.
    """
    try:
        from distributed import Client
    except ImportError:
        raise SweepEngineError(
            "sweeps need Dask's distributed: pip install 'sparedof[sweep]' (or distributed)"
        ) from None
    if quiet:
        logging.getLogger("distributed").setLevel(logging.CRITICAL)
    if scheduler is not None:
        if workers is not None:
            raise SweepEngineError(
                "--workers applies to the local cluster only; a --scheduler's workers are "
                "started with 'dask worker'"
            )
        try:
            client = Client(scheduler, timeout=f"{timeout_s}s")
        except (OSError, TimeoutError, ValueError) as exc:
            raise SweepEngineError(
                f"cannot reach the Dask scheduler {scheduler!r} within {timeout_s:g} s: {exc}"
            ) from None
        with client:
            yield client
        return
    n = workers if workers is not None else (os.cpu_count() or 1)
    if n < 1:
        raise SweepEngineError(f"--workers must be >= 1, got {n}")
    try:
        cluster = _local_cluster(n, quiet)
    except (RuntimeError, OSError, TimeoutError) as exc:
        raise SweepEngineError(
            f"the local Dask cluster of {n} worker processes did not start ({exc}); a "
            "script that calls run_sweep must do so under if __name__ == '__main__': "
            "(the workers are spawned processes that import the script)"
        ) from exc
    with cluster, Client(cluster) as client:
        yield client


def _outcome(future: Any) -> dict[str, Any]:
    """The worker's record of a finished future, or a ``lost`` record of a failed one."""
    if future.status == "finished":
        try:
            return dict(future.result())
        except Exception as exc:  # e.g. the result did not deserialize
            return {"status": "lost", "error": f"{type(exc).__name__}: {exc}"}
    if future.status == "error":
        err = future.exception()
        return {"status": "lost", "error": f"{type(err).__name__}: {err}"}
    return {"status": "lost", "error": f"the task ended {future.status}"}


def run_points(
    client: Any,
    path: str,
    points: Sequence[Point],
    store: SweepStore,
    finish: Callable[[Point, dict[str, Any]], dict[str, Any]],
    keep_logs: bool = False,
    on_done: Callable[[dict[str, Any]], None] | None = None,
    measure: Measure | None = None,
) -> int:
    """Submit ``points`` to ``client``, write each record as it arrives; returns how many.

    ``finish(point, outcome)`` turns a worker's outcome into the record to store (it
    adds the point's parameters); ``on_done(record)`` is called after each write;
    ``measure`` goes to every run (:mod:`sparedof.sweep.worker`).
    """
    from distributed import as_completed

    futures = {}
    for point in points:
        fut = client.submit(
            run_point,
            path,
            point.parameters,
            keep_logs,
            measure,
            key=f"sparedof-sweep-{point.id}",
        )
        futures[fut.key] = (fut, point)
    count = 0
    for fut in as_completed([f for f, _ in futures.values()]):
        _, point = futures.pop(fut.key)
        outcome = _outcome(fut)
        logs = outcome.pop("logs", None) or {}
        fut.release()
        for run, data in logs.items():
            store.write_log(point.id, run, data)
        record = finish(point, outcome)
        store.write_record(record)
        count += 1
        if on_done is not None:
            on_done(record)
    return count
