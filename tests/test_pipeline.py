"""The commands' phases: a status line on a terminal only, jobs side by side in forked
processes (results and errors come back), nothing on stdout with --quiet."""

from __future__ import annotations

import io
import os
import pty
import subprocess
import sys
import time
from pathlib import Path

import pytest

from sparedof.errors import ScenarioError
from sparedof.pipeline import Status, run_jobs
from sparedof.scenario import find_task_file

PAPER = str(find_task_file("paper_4dof.py"))


class Terminal(io.StringIO):
    """A text stream that says it is a terminal (what the status line needs to draw)."""

    def isatty(self) -> bool:
        return True


def test_status_line_redraws_while_a_phase_runs_then_gives_its_time() -> None:
    term = Terminal()
    status = Status(stream=term)
    with status.phase("figures"):
        time.sleep(0.5)
    text = term.getvalue()
    assert text.count("figures ") >= 2  # redrawn every 0.2 s
    last = text.rsplit("\r\033[K", 1)[-1]
    assert last.startswith("figures: ") and last.endswith(" s\n")
    assert 0.45 < status.times["figures"] < 5


def test_status_is_silent_off_a_terminal_and_when_quiet() -> None:
    for stream, enabled in ((io.StringIO(), None), (Terminal(), False)):
        status = Status(enabled=enabled, stream=stream)
        with status.phase("simulating"):
            time.sleep(0.25)
        assert stream.getvalue() == ""
        assert status.times["simulating"] > 0.2


def _fail() -> None:
    raise ScenarioError("raised in the child")


def test_jobs_run_in_forked_children_and_bring_back_results_and_errors(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    out = run_jobs({"a": lambda: os.getpid(), "b": lambda: os.getpid()})
    assert out["b"] == os.getpid() and out["a"] != os.getpid()  # "a" ran in a child
    assert list(out) == ["a", "b"]
    with pytest.raises(ScenarioError, match="raised in the child"):
        run_jobs({"child": _fail, "here": lambda: 1})
    monkeypatch.setenv("SPAREDOF_JOBS", "1")
    assert run_jobs({"a": lambda: os.getpid(), "b": lambda: 2}) == {"a": os.getpid(), "b": 2}


@pytest.mark.usefixtures("default_signal_handlers")
def test_an_interrupt_in_another_errors_clothes_stops_the_children(tmp_path: Path) -> None:
    """The job run here catches Ctrl-C and raises its own error (as a C extension's
    callback can): the children are stopped, not waited for, and Ctrl-C goes on."""
    import signal

    from sparedof import interrupts

    finished = tmp_path / "finished"

    def child() -> None:
        time.sleep(30)
        finished.write_text("the child ran to its end")

    def here() -> None:
        try:
            signal.raise_signal(signal.SIGINT)
        except KeyboardInterrupt as exc:
            raise RuntimeError("a library's own error") from exc

    with pytest.raises(KeyboardInterrupt), interrupts.handled():
        run_jobs({"child": child, "here": here})
    assert not finished.exists()


def test_quiet_prints_nothing_on_stdout(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from sparedof.cli import main

    argv = ["run", PAPER, "--param", "duration=1", "--out", str(tmp_path), "--quiet"]
    assert main(argv) == 0
    assert capsys.readouterr().out == ""
    assert {p.name for p in tmp_path.iterdir()} >= {"case1.npz", "case2.npz", "fig3.png"}


def test_paper_shows_each_phase_on_a_terminal(tmp_path: Path) -> None:
    """stderr on a pseudo-terminal: every phase has its status line; stdout has the table."""
    leader, follower = pty.openpty()
    proc = subprocess.Popen(
        [sys.executable, "-m", "sparedof.cli", "paper", "--out", str(tmp_path)],
        stdout=subprocess.PIPE,
        stderr=follower,
        text=True,
    )
    os.close(follower)
    stdout, _ = proc.communicate(timeout=300)
    chunks = []
    while True:
        try:
            data = os.read(leader, 65536)
        except OSError:
            break
        if not data:
            break
        chunks.append(data.decode("utf-8", "replace"))
    os.close(leader)
    err = "".join(chunks)
    assert proc.returncode == 0, err
    for phase in ("loading paper_4dof.py", "simulating case1, case2", "figures and playback page"):
        assert f"{phase}: " in err, err
    assert "redundancy found at (s)" in stdout and "total wall time" in stdout
    assert "\r" not in stdout  # the status line stays on stderr


CHILD_SCRIPT = """
import os, sys, time
from sparedof.pipeline import run_jobs

def child():
    open(sys.argv[1], "w").write(str(os.getpid()))
    time.sleep(60)

run_jobs({"child": child, "here": lambda: time.sleep(60)})
"""


@pytest.mark.parametrize("sig", ["SIGKILL", "SIGTERM"])
def test_children_do_not_outlive_their_parent(tmp_path: Path, sig: str) -> None:
    import signal

    pid_file = tmp_path / "child.pid"
    proc = subprocess.Popen([sys.executable, "-c", CHILD_SCRIPT, str(pid_file)])
    try:
        deadline = time.monotonic() + 60
        while not (pid_file.exists() and pid_file.read_text()):
            assert time.monotonic() < deadline and proc.poll() is None
            time.sleep(0.05)
        child = int(pid_file.read_text())
        proc.send_signal(getattr(signal, sig))
        proc.wait(timeout=30)
        deadline = time.monotonic() + 15
        while Path(f"/proc/{child}").exists() and "zombie" not in _state(child):
            assert time.monotonic() < deadline, f"the child {child} outlived its parent"
            time.sleep(0.05)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def _state(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/status").read_text().split("State:")[1].split("\n")[0]
    except (OSError, IndexError):
        return "zombie (gone)"
