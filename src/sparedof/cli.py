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
from typing import Any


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

    previous = _terminate_like_ctrl_c()
    try:
        from sparedof import commands

        return int(getattr(commands, f"cmd_{args.command}")(args))
    except SparedofError as exc:
        return _fail(f"error: {_one_line(exc)}", 2)
    except KeyboardInterrupt:
        return _fail("interrupted", 130)
    except _Terminated:
        return _fail("terminated", 128 + signal.SIGTERM)
    except OSError as exc:  # a file the user named could not be read or written
        where = f"{exc.filename!r}: " if getattr(exc, "filename", None) else ""
        return _fail(f"error: {where}{exc.strerror or _one_line(exc)}", 2)
    except Exception as exc:
        if os.environ.get("SPAREDOF_DEBUG"):
            raise
        return _fail(
            f"internal error: {type(exc).__name__}: {_one_line(exc)} "
            "(please report it; SPAREDOF_DEBUG=1 shows the traceback)",
            1,
        )
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


class _Terminated(BaseException):
    """SIGTERM, raised like Ctrl-C so that partial files are cleaned up on the way out."""


def _on_sigterm(signum: int, frame: Any) -> None:
    raise _Terminated()


def _terminate_like_ctrl_c() -> Any:
    """Turn SIGTERM into :class:`_Terminated` (main thread only). Returns the old handler."""
    import threading

    if threading.current_thread() is not threading.main_thread():
        return None
    if signal.getsignal(signal.SIGTERM) is not signal.SIG_DFL:
        return None
    return signal.signal(signal.SIGTERM, _on_sigterm)


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return text or type(exc).__name__


def _fail(message: str, status: int) -> int:
    print(f"sparedof: {message}", file=sys.stderr)
    return status


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
