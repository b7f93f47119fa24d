"""How the commands run their phases: a status line on the terminal, jobs side by side.

- :class:`Status`: one line on stderr, redrawn every 0.2 s while a phase runs
  (``simulating case1, case2 ... 1.2 s``), then the phase's wall time on its own
  line; nothing at all when stderr is not a terminal or the command is quiet.
- :func:`run_jobs`: call several functions side by side, each but the last in a
  forked child process (results come back pickled), the last in this process.
  ``SPAREDOF_JOBS=1`` (or a platform without ``fork``) runs them one after the
  other here. A job that raises in a child raises the same exception here.

Children never outlive this process: killed with it (Linux's parent-death signal), and
on Ctrl-C or SIGTERM here they get SIGTERM (which ``sparedof``'s command line turns into
an exception, so their partial files are removed) and are waited for before the
interrupt goes on. They ignore Ctrl-C themselves: the terminal's SIGINT reaches the
whole process group, and the cleanup they start on the parent's SIGTERM is not cut
short by it.
"""

from __future__ import annotations

import contextlib
import os
import pickle
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator, Mapping
from typing import Any, TextIO

from sparedof import interrupts
from sparedof.errors import SparedofError

__all__ = ["Status", "run_jobs"]

REFRESH_S = 0.2
"""How often the status line is redrawn, s."""


class Status:
    """A one-line display of the running phase on a terminal.

    Args:
        enabled: None: on when ``stream`` is a terminal; True/False to force.
        stream: where to draw (default: stderr).
    """

    def __init__(self, enabled: bool | None = None, stream: TextIO | None = None) -> None:
        self.stream = stream if stream is not None else sys.stderr
        isatty = getattr(self.stream, "isatty", lambda: False)
        self.enabled = bool(isatty()) if enabled is None else bool(enabled)
        self.lock = threading.Lock()  # held while drawing; hold it to fork safely
        self._label = ""
        self._t0 = 0.0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.times: dict[str, float] = {}

    def _draw(self, final: bool = False) -> None:
        elapsed = time.perf_counter() - self._t0
        with self.lock:
            if final:
                self.stream.write(f"\r\033[K{self._label}: {elapsed:.2f} s\n")
            else:
                dots = "." * (1 + int(elapsed / REFRESH_S) % 3)
                self.stream.write(f"\r\033[K{self._label} {dots:3s} {elapsed:4.1f} s")
            self.stream.flush()

    def print(self, line: str) -> None:
        """Print ``line`` on stdout, the status line (if shown) moved below it."""
        with self.lock:
            if self._thread is not None:
                self.stream.write("\r\033[K")
                self.stream.flush()
            print(line, flush=True)
        if self._thread is not None:
            self._draw()

    def _tick(self) -> None:
        while not self._stop.wait(REFRESH_S):
            self._draw()

    @contextlib.contextmanager
    def phase(self, label: str) -> Iterator[None]:
        """Show ``label`` and its running time until the block ends; record its wall time, s."""
        self._label, self._t0 = label, time.perf_counter()
        if self.enabled:
            self._draw()
            self._stop.clear()
            self._thread = threading.Thread(target=self._tick, daemon=True)
            self._thread.start()
        try:
            yield
        finally:
            self.times[label] = time.perf_counter() - self._t0
            if self._thread is not None:
                self._stop.set()
                self._thread.join()
                self._thread = None
                self._draw(final=True)


def _parallel() -> bool:
    jobs = os.environ.get("SPAREDOF_JOBS", "").strip()
    return hasattr(os, "fork") and jobs not in ("1", "0")


def _die_with_parent(parent: int) -> None:
    """In a forked child: be killed when ``parent`` dies (Linux), exit if it already has."""
    with contextlib.suppress(Exception):
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    if os.getppid() != parent:
        os._exit(1)


def _child(fn: Callable[[], Any], write_fd: int, parent: int) -> None:
    """In a forked child: run ``fn``, send ("ok", result) or ("error", exception), exit."""
    status = 0
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent decides (see the docstring)
    _die_with_parent(parent)
    try:
        try:
            message = ("ok", fn())
        except BaseException as exc:  # sent back to the parent, raised there
            message = ("error", exc)
        try:
            data = pickle.dumps(message)
        except Exception as exc:
            data = pickle.dumps(("error", SparedofError(f"a job's result cannot be sent: {exc}")))
        with os.fdopen(write_fd, "wb") as pipe:
            pipe.write(data)
    except BaseException:
        status = 1
    finally:
        os._exit(status)  # no atexit handlers, no flush of the parent's buffers


def _collect(pid: int, read_fd: int) -> Any:
    with os.fdopen(read_fd, "rb", closefd=False) as pipe:
        data = pipe.read()
    os.close(read_fd)
    _, code = os.waitpid(pid, 0)
    if not data:
        raise SparedofError(f"a worker process died (wait status {code}) without a result")
    kind, value = pickle.loads(data)
    if kind == "error":
        raise value
    return value


def run_jobs(jobs: Mapping[str, Callable[[], Any]], status: Status | None = None) -> dict[str, Any]:
    """Call each job and return its result by name; side by side when possible.

    The jobs but the last run in forked children (their results must pickle), the
    last in this process; the children inherit this process's memory (imports,
    built objects), so nothing is sent to them.

    Raises:
        whatever a job raised (the first one, in job order).
    """
    names = list(jobs)
    if len(names) < 2 or not _parallel():
        return {name: jobs[name]() for name in names}
    children: dict[str, tuple[int, int]] = {}
    lock = status.lock if status is not None else contextlib.nullcontext()
    parent = os.getpid()
    try:
        for name in names[:-1]:
            read_fd, write_fd = os.pipe()
            with lock:  # the status thread holds no stream lock at the fork
                sys.stdout.flush()
                sys.stderr.flush()
                pid = os.fork()
            if pid == 0:  # pragma: no cover (the child's coverage is not collected)
                os.close(read_fd)
                _child(jobs[name], write_fd, parent)
            os.close(write_fd)
            children[name] = (pid, read_fd)
        return _finish(jobs, names, children)
    except BaseException as exc:
        if not isinstance(exc, Exception):  # Ctrl-C, SIGTERM: the children stop too
            _stop(children)
        raise


def _finish(
    jobs: Mapping[str, Callable[[], Any]], names: list[str], children: dict[str, tuple[int, int]]
) -> dict[str, Any]:
    """Run the last job here, then collect the children's results (in job order)."""
    results: dict[str, Any] = {}
    error: Exception | None = None
    try:
        results[names[-1]] = jobs[names[-1]]()
    except Exception as exc:
        signum = interrupts.received()
        if signum is not None:  # an interrupt in another error's clothes: stop the children
            raise interrupts.exception_for(signum) from exc
        error = exc
    for name in names[:-1]:
        pid, read_fd = children[name]
        try:
            results[name] = _collect(pid, read_fd)
        except Exception as exc:
            error = error or exc
        del children[name]  # reaped (an interrupt above leaves it to _stop)
    if error is not None:
        raise error
    return {name: results[name] for name in names}


def _stop(children: dict[str, tuple[int, int]], grace_s: float = 10.0) -> None:
    """SIGTERM the children still running, wait for them (SIGKILL after ``grace_s``)."""
    for pid, _ in children.values():
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, signal.SIGTERM)
    deadline = time.monotonic() + grace_s
    for pid, read_fd in children.values():
        with contextlib.suppress(OSError):
            os.close(read_fd)
        while True:
            try:
                done, _ = os.waitpid(pid, os.WNOHANG)
            except ChildProcessError:
                break
            if done:
                break
            if time.monotonic() > deadline:
                with contextlib.suppress(ProcessLookupError):
                    os.kill(pid, signal.SIGKILL)
            time.sleep(0.01)
    children.clear()
