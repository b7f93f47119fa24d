"""Dask schedulers and workers as subprocesses on 127.0.0.1, for the sweep tests.

Every process is started in its own session, so it (and a nanny's worker child) is
ended by its own process-group id; nothing here kills by name.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def env() -> dict[str, str]:
    """The environment of a child: this tree's sources first on the path."""
    out = dict(os.environ)
    out["PYTHONPATH"] = os.pathsep.join([str(ROOT / "src"), out.get("PYTHONPATH", "")])
    return out


def start(args: list[str], cwd: Path, log: Path) -> subprocess.Popen:
    """Start ``python -m ...args`` in its own session, output to ``log``."""
    fh = log.open("wb")
    return subprocess.Popen(
        [sys.executable, *args],
        cwd=cwd,
        env=env(),
        stdout=fh,
        stderr=subprocess.STDOUT,
        stdin=subprocess.DEVNULL,
        start_new_session=True,
    )


def stop(proc: subprocess.Popen, timeout_s: float = 10.0) -> None:
    """End ``proc``'s process group (SIGTERM, then SIGKILL), by its own id."""
    if proc.poll() is None:
        try:
            os.killpg(proc.pid, signal.SIGTERM)
            proc.wait(timeout_s)
        except (ProcessLookupError, subprocess.TimeoutExpired):
            pass
    with contextlib.suppress(ProcessLookupError):
        os.killpg(proc.pid, signal.SIGKILL)  # the group may outlive its leader
    proc.wait(timeout_s)


def kill(proc: subprocess.Popen) -> None:
    """SIGKILL ``proc``'s whole process group at once, as a crash would."""
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait(10.0)


def children(pid: int) -> set[int]:
    """The direct children of process ``pid`` (from /proc)."""
    out: set[int] = set()
    for task in Path(f"/proc/{pid}/task").glob("*"):
        with contextlib.suppress(OSError):
            out |= {int(c) for c in (task / "children").read_text().split()}
    return out


def wait_gone(pids: set[int], timeout_s: float = 60.0) -> set[int]:
    """Wait until none of ``pids`` runs (zombies count as gone); returns those left."""
    deadline = time.monotonic() + timeout_s
    left = set(pids)
    while left and time.monotonic() < deadline:
        for pid in list(left):
            try:
                state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
            except OSError:
                state = "Z"
            if state == "Z":
                left.discard(pid)
        time.sleep(0.1)
    return left


def scheduler(folder: Path, timeout_s: float = 60.0) -> tuple[subprocess.Popen, str]:
    """A ``dask scheduler`` on 127.0.0.1 (HTTP on 127.0.0.1 too); returns (proc, address)."""
    info = folder / "scheduler.json"
    proc = start(
        [
            "-m", "dask", "scheduler", "--host", "127.0.0.1", "--port", "0",
            "--no-dashboard", "--dashboard-address", "127.0.0.1:0",
            "--scheduler-file", str(info), "--idle-timeout", "300s",
        ],
        folder,
        folder / "scheduler.log",
    )  # fmt: skip
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise RuntimeError((folder / "scheduler.log").read_text())
        try:
            return proc, str(json.loads(info.read_text())["address"])
        except (OSError, ValueError, KeyError):
            time.sleep(0.1)
    stop(proc)
    raise TimeoutError(f"no scheduler within {timeout_s} s")


def worker(folder: Path, address: str, name: str) -> subprocess.Popen:
    """A ``dask worker`` (nanny + one single-thread process) on 127.0.0.1."""
    return start(
        [
            "-m", "dask", "worker", address, "--host", "127.0.0.1", "--nthreads", "1",
            "--nworkers", "1", "--no-dashboard", "--name", name, "--death-timeout", "60s",
            "--memory-limit", "0",
        ],
        folder,
        folder / f"{name}.log",
    )  # fmt: skip


def wait_for_workers(address: str, names: set[str], timeout_s: float = 90.0) -> None:
    """Block until every worker in ``names`` has joined the scheduler."""
    from distributed import Client

    with Client(address, timeout="30s") as client:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            info = client.scheduler_info(n_workers=-1)["workers"]
            if names <= {w.get("name") for w in info.values()}:
                return
            time.sleep(0.2)
    raise TimeoutError(f"workers {sorted(names)} did not join {address} in {timeout_s} s")
