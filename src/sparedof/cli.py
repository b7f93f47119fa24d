"""The ``sparedof`` command line: ``paper``, ``run``, ``play``, ``sweep`` and ``bench``.

Each sub-command imports what it needs only when it runs, so ``sparedof --help``
is instant.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
from collections.abc import Sequence

FORMAT_HELP = "figure formats, comma-separated: png, pdf, svg (default: png)"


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
    paper.add_argument("--format", default="png", metavar="FMT[,FMT]", help=FORMAT_HELP)

    run = sub.add_parser(
        "run",
        help="run a scenario file from tasks/",
        description="Run a scenario file. `sparedof run FILE --help` lists its parameters.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    run.add_argument("file", help="a scenario file, e.g. tasks/paper_4dof.py")
    run.add_argument(
        "--param",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="set a scenario parameter (repeat for several; FILE --help lists them)",
    )
    run.add_argument("--out", default=None, help="output folder")
    run.add_argument("--json", default=None, metavar="PATH", help="write the run summary here")
    run.add_argument(
        "--log-every",
        type=int,
        default=None,
        metavar="K",
        help="keep one control step in K in the logs (long runs; default 1)",
    )
    run.add_argument("--quiet", action="store_true", help="no progress bar, no table")
    run.add_argument(
        "--viz", action="store_true", help="watch the run live in meshcat (127.0.0.1 only)"
    )
    run.add_argument(
        "--viz-hold",
        type=float,
        default=None,
        metavar="SECONDS",
        help="with --viz: keep the live view open this long after the run (default: until Ctrl-C)",
    )
    run.add_argument("--format", default="png", metavar="FMT[,FMT]", help=FORMAT_HELP)

    play = sub.add_parser("play", help="play a saved run back in meshcat")
    play.add_argument("run", help="a saved run (.npz)")
    play.add_argument("--html", default=None, help="write a standalone page instead of serving")
    play.add_argument("--speed", type=float, default=1.0, help="playback speed factor")

    from sparedof.sweep.command import add_arguments as sweep_arguments

    sweep_arguments(sub.add_parser("sweep", help="run a scenario over a grid and seeds (Dask)"))

    bench = sub.add_parser(
        "bench",
        help="run the benchmark harness (results to out/bench/)",
        description="Run benchmarks/bench_NAME.py, each in its own process.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    bench.add_argument("names", nargs="*", help="benchmarks to run (default: all)")
    bench.add_argument("--quick", action="store_true", help="a smoke run: few repeats")
    bench.add_argument(
        "--record", action="store_true", help="write the tracked benchmarks/RESULTS.md"
    )
    bench.add_argument("--out", default="out/bench", help="results folder (default: out/bench)")
    return parser


def _describe_scenario(parser: argparse.ArgumentParser, argv: list[str]) -> None:
    """For ``run FILE --help``: put FILE's parameters (default, unit, meaning) in the help."""
    if "run" not in argv or not ({"-h", "--help"} & set(argv)):
        return
    rest = argv[argv.index("run") + 1 :]
    files = [a for a in rest if not a.startswith("-") and a.endswith(".py")]
    if not files:
        return
    from sparedof.errors import SparedofError
    from sparedof.scenario import load_scenario

    try:
        text = load_scenario(files[0]).help()
    except SparedofError as exc:
        text = f"({exc})"
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    sub.choices["run"].epilog = text


def _describe_benchmarks(parser: argparse.ArgumentParser, argv: list[str]) -> None:
    """For ``bench --help``: list each benchmark, what it measures and about how long."""
    if "bench" not in argv or not ({"-h", "--help"} & set(argv)):
        return
    from pathlib import Path

    from sparedof.commands import bench_help

    rest = argv[argv.index("bench") + 1 :]
    out = rest[rest.index("--out") + 1] if "--out" in rest[:-1] else "out/bench"
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    sub.choices["bench"].epilog = bench_help(Path(out) / "durations.json")


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``sparedof`` console script. Returns the exit status."""
    parser = _build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    _describe_scenario(parser, argv)
    _describe_benchmarks(parser, argv)
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 0

    from sparedof import interrupts

    try:
        with interrupts.handled():
            try:
                from sparedof import commands

                return int(getattr(commands, f"cmd_{args.command}")(args))
            except Exception as exc:
                signum = interrupts.received()
                if signum is None:
                    raise
                raise interrupts.exception_for(signum) from exc  # why: see that module
    except KeyboardInterrupt:
        return _fail("interrupted", interrupts.exit_status(signal.SIGINT))
    except interrupts.Terminated:
        return _fail("terminated", interrupts.exit_status(signal.SIGTERM))
    except Exception as exc:
        return _failure(exc)


def _failure(exc: Exception) -> int:
    """The message and exit status of a command that raised ``exc``."""
    from sparedof.errors import SparedofError

    if isinstance(exc, SparedofError):
        return _fail(f"error: {_one_line(exc)}", 2)
    if isinstance(exc, OSError):  # a file the user named could not be read or written
        where = f"{exc.filename!r}: " if getattr(exc, "filename", None) else ""
        return _fail(f"error: {where}{exc.strerror or _one_line(exc)}", 2)
    if os.environ.get("SPAREDOF_DEBUG"):
        raise exc
    return _fail(
        f"internal error: {type(exc).__name__}: {_one_line(exc)} "
        "(please report it; SPAREDOF_DEBUG=1 shows the traceback)",
        1,
    )


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return text or type(exc).__name__


def _fail(message: str, status: int) -> int:
    print(f"sparedof: {message}", file=sys.stderr)
    return status


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
