"""Ctrl-C and SIGTERM as exceptions, with a record that outlives them (ground floor).

While a command runs (:func:`handled`), Ctrl-C raises :class:`KeyboardInterrupt` and
SIGTERM raises :class:`Terminated`, so ``finally`` blocks and the atomic writer remove
partial files on the way out. Python runs a signal's handler between bytecodes; when
that is inside a C extension's callback (a figure's renderer, a solver), the extension
may turn the exception into one of its own (``SystemError``, ``RuntimeError`` ...).
Each handler therefore also records its signal: :func:`received` tells whoever catches
that other error that it was an interrupt, and :func:`exception_for` gives it back its kind
(docs/architecture.md, "Output paths").
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator
from typing import Any

__all__ = ["Terminated", "exception_for", "exit_status", "handled", "received"]


class Terminated(BaseException):
    """SIGTERM, raised like Ctrl-C so that partial files are cleaned up on the way out."""


_received: list[int] = []


def received() -> int | None:
    """The first signal (SIGINT or SIGTERM) received inside :func:`handled`, or None."""
    return _received[0] if _received else None


def exit_status(signum: int) -> int:
    """The shell's status for a command ended by ``signum``: 128 + its number (130, 143)."""
    return 128 + int(signum)


def exception_for(signum: int) -> BaseException:
    """The exception Ctrl-C (SIGINT) or SIGTERM raises here."""
    return KeyboardInterrupt() if signum == signal.SIGINT else Terminated()


def _on_sigint(signum: int, frame: Any) -> None:
    _received.append(signum)
    raise KeyboardInterrupt


def _on_sigterm(signum: int, frame: Any) -> None:
    _received.append(signum)
    raise Terminated


@contextlib.contextmanager
def handled() -> Iterator[None]:
    """Install both handlers for the block (main thread only, over default handlers).

    The record is cleared on entry; the previous handlers are put back on exit. A
    handler someone else installed (a test runner, an embedding program) is kept.
    """
    _received.clear()
    previous: dict[signal.Signals, Any] = {}
    if threading.current_thread() is threading.main_thread():
        ours = {signal.SIGINT: (signal.default_int_handler, _on_sigint),
                signal.SIGTERM: (signal.SIG_DFL, _on_sigterm)}  # fmt: skip
        for signum, (default, handler) in ours.items():
            if signal.getsignal(signum) is default:
                previous[signum] = signal.signal(signum, handler)
    try:
        yield
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
