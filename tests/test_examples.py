"""Every example runs, shortened, as a user would run it (a subprocess), and says what it shows."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _run(name: str, *args: str, tmp_path: Path, **env: str) -> str:
    environ = dict(os.environ, SPAREDOF_EXAMPLE_OUT=str(tmp_path), MPLBACKEND="Agg", **env)
    result = subprocess.run(
        [sys.executable, str(EXAMPLES / name), *args],
        capture_output=True,
        text=True,
        env=environ,
        cwd=tmp_path,
        timeout=120,
    )
    assert result.returncode == 0, result.stderr
    return result.stdout


def test_every_example_is_tested() -> None:
    names = sorted(p.name for p in EXAMPLES.glob("[0-9][0-9]_*.py"))
    assert names == [
        "01_stack_from_scratch.py",
        "02_swap_in_urdf.py",
        "03_playback.py",
        "04_qp_with_limits.py",
    ]
    for p in EXAMPLES.glob("[0-9][0-9]_*.py"):
        assert len(p.read_text().splitlines()) <= 70, p.name


def test_01_stack_from_scratch(tmp_path: Path) -> None:
    out = _run("01_stack_from_scratch.py", tmp_path=tmp_path, SPAREDOF_EXAMPLE_DURATION="4")
    assert "servo: detect 1 direction(s) at t = 2.67 s" in out  # as sparedof paper, case 2
    assert "theta3" in out


def test_02_swap_in_urdf(tmp_path: Path) -> None:
    out = _run("02_swap_in_urdf.py", tmp_path=tmp_path, SPAREDOF_EXAMPLE_DURATION="4")
    assert "found 2 redundant directions (n - 3 = 2)" in out


def test_03_playback_writes_a_page_and_closes_its_server(tmp_path: Path) -> None:
    out = _run(
        "03_playback.py",
        tmp_path=tmp_path,
        SPAREDOF_EXAMPLE_DURATION="3",
        SPAREDOF_EXAMPLE_SERVE_S="0",
    )
    assert (tmp_path / "case2.npz").is_file()
    page = tmp_path / "playback.html"
    assert page.is_file() and page.stat().st_size > 100_000
    assert "playing back at http://127.0.0.1:" in out and "server closed" in out
    # and it plays a given run file too
    out2 = _run(
        "03_playback.py",
        str(tmp_path / "case2.npz"),
        tmp_path=tmp_path,
        SPAREDOF_EXAMPLE_SERVE_S="0",
    )
    assert "case2.npz:" in out2


@pytest.mark.parametrize("solver", ["osqp", "daqp"])
def test_04_qp_with_limits(tmp_path: Path, solver: str) -> None:
    out = _run("04_qp_with_limits.py", solver, tmp_path=tmp_path, SPAREDOF_EXAMPLE_DURATION="2")
    assert "worst limit violation over the run: 0.00e+00 rad" in out
    assert "joint 7: +0.7850 -> +2.8973 rad" in out
    assert f"by {solver}" in out
