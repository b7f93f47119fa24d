"""A kill, a Ctrl-C and a SIGTERM in the middle of writing a figure: every file in the
output folder stays a complete version, and the next run removes what the kill left.

The full campaign (20 kills and 10 Ctrl-Cs of ``sparedof paper`` at random moments) is
``python -m benchmarks.bench_interrupts``; this is its quick, targeted form: each signal
is sent while a temporary file of a chosen figure exists, i.e. mid-write.
"""

from __future__ import annotations

import signal
import sys
import time
from pathlib import Path

import pytest

from sparedof.cli import main
from sparedof.scenario import find_task_file

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from benchmarks.bench_interrupts import complete, start, temporaries  # noqa: E402

ARGV = ["run", str(find_task_file("paper_4dof.py")), "--param", "duration=2"]


def _interrupt_mid_write(out: Path, target: str, sig: int) -> int:
    """Start a run into ``out``; send ``sig`` while ``target``'s temporary exists."""
    proc = start(out, ARGV)
    deadline = time.monotonic() + 120.0
    try:
        while not any(p.name.startswith(f".{target}.") for p in temporaries(out)):
            if proc.poll() is not None or time.monotonic() > deadline:
                pytest.fail(f"the run ended (or hung) before it wrote {target}")
            time.sleep(0.002)
        proc.send_signal(sig)
        return proc.wait(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


@pytest.mark.slow
def test_interrupted_writes_leave_complete_files(tmp_path: Path) -> None:
    out = tmp_path / "D"
    assert main([*ARGV, "--out", str(out), "--quiet"]) == 0
    names = sorted(p.name for p in out.iterdir())
    assert {"case1.npz", "summary.json", "fig2.png", "detection.png"} <= set(names)
    for target, sig in (("detection.png", signal.SIGKILL), ("fig2.png", signal.SIGINT),
                        ("fig3.png", signal.SIGTERM)):  # fmt: skip
        old = (out / target).read_bytes()
        status = _interrupt_mid_write(out, target, sig)
        assert status == (-9 if sig == signal.SIGKILL else 130 if sig == signal.SIGINT else 143)
        assert (out / target).read_bytes() == old  # the old complete figure, untouched
        assert sorted(p.name for p in out.iterdir() if p not in temporaries(out)) == names
        assert all(complete(out / n) is None for n in names), [complete(out / n) for n in names]
        left = temporaries(out)
        if sig == signal.SIGKILL:
            assert [p.name.split(".")[1] for p in left] == ["detection"]  # no chance to clean
        else:
            assert left == [] or all("detection" in p.name for p in left)  # cleaned its own
    assert main([*ARGV, "--out", str(out), "--quiet"]) == 0
    assert temporaries(out) == []  # the kill's temporary was found and removed
    assert all(complete(out / n) is None for n in names)
