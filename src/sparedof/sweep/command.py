"""``sparedof sweep FILE --grid name=v1,v2 ... --out DIR``: the sub-command's body."""

from __future__ import annotations

import argparse
from typing import Any

__all__ = ["add_arguments", "sweep_command"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The ``sweep`` sub-command's options."""
    parser.add_argument("file", help="a scenario file, e.g. tasks/paper_4dof.py")
    parser.add_argument(
        "--grid",
        action="append",
        default=[],
        metavar="NAME=V1,V2,...",
        help="a parameter and its values (repeat for a product grid)",
    )
    parser.add_argument(
        "--param", action="append", default=[], metavar="KEY=VALUE", help="fixed in every run"
    )
    parser.add_argument(
        "--seeds", default=None, metavar="START:STOP", help="seeds, STOP excluded (or N,M,...)"
    )
    parser.add_argument("--out", required=True, help="the sweep's folder (resumed if it exists)")
    parser.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="an existing Dask scheduler, tcp://HOST:PORT (default: a local cluster)",
    )
    parser.add_argument(
        "--workers", type=int, default=None, help="local worker processes (default: one per core)"
    )
    parser.add_argument("--keep-logs", action="store_true", help="keep every run's .npz log")
    parser.add_argument(
        "--metric",
        default="rms_image_error_px",
        help="the table column plotted against the first grid parameter",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress display, no summary")


def sweep_command(args: Any) -> int:
    """Run the sweep the arguments describe; print where its table is. Exit status 0."""
    from sparedof.scenario import parse_assignments
    from sparedof.sweep import run_sweep

    result = run_sweep(
        args.file,
        args.out,
        grid=list(args.grid),
        params=parse_assignments(args.param or []),
        seeds=args.seeds,
        scheduler=args.scheduler,
        workers=args.workers,
        keep_logs=bool(args.keep_logs),
        quiet=bool(args.quiet),
        metric=args.metric,
    )
    if not args.quiet:
        print(
            f"sweep: {len(result.points)} points ({result.ran} run now, {result.skipped} "
            f"resumed), {result.failed} run(s) not ok, {result.wall_time_s:.1f} s"
        )
        for path in result.files:
            print(f"wrote {path}")
    return 0
