"""The ``sparedof`` command line: ``paper``, ``run``, ``play``, ``sweep`` and ``bench``.

Each sub-command imports what it needs only when it runs, so ``sparedof --help``
is instant.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence


def _build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="sparedof",
        description=(
            "Adaptive task-priority control: tasks that learn their Jacobian online, "
            "find their own redundancy and spare it to the tasks below."
        ),
    )
    from sparedof import __version__

    parser.add_argument("--version", action="version", version=f"sparedof {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    paper = sub.add_parser("paper", help="reproduce Hosoda & Asada's experiment (both cases)")
    paper.add_argument("--out", default="out/paper", help="output folder (default: out/paper)")
    paper.add_argument("--quiet", action="store_true", help="no progress bar, no table")

    run = sub.add_parser("run", help="run a scenario file from tasks/")
    run.add_argument("file", help="a scenario file, e.g. tasks/paper_4dof.py")
    run.add_argument("--param", action="append", default=[], metavar="KEY=VALUE")
    run.add_argument("--out", default=None, help="output folder")
    run.add_argument("--json", default=None, metavar="PATH", help="write the run summary here")
    run.add_argument("--quiet", action="store_true", help="no progress bar, no table")
    run.add_argument(
        "--viz", action="store_true", help="watch the run live in meshcat (127.0.0.1 only)"
    )

    play = sub.add_parser("play", help="play a saved run back in meshcat")
    play.add_argument("run", help="a saved run (.npz)")
    play.add_argument("--html", default=None, help="write a standalone page instead of serving")
    play.add_argument("--speed", type=float, default=1.0, help="playback speed factor")

    from sparedof.sweep.command import add_arguments as sweep_arguments

    sweep_arguments(sub.add_parser("sweep", help="run a scenario over a grid and seeds (Dask)"))

    bench = sub.add_parser("bench", help="run the benchmark harness")
    bench.add_argument("names", nargs="*", help="benchmarks to run (default: all)")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``sparedof`` console script. Returns the exit status."""
    parser = _build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 0
    from sparedof.errors import SparedofError

    try:
        from sparedof import commands

        return int(getattr(commands, f"cmd_{args.command}")(args))
    except SparedofError as exc:
        print(f"sparedof: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("sparedof: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
