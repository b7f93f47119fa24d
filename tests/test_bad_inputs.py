"""Issue 16's table of bad inputs: each is exit 2 and one line from the CLI (or one typed
error from the API), no traceback, nothing written or corrupted, and it is refused before
any simulation runs."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from sparedof.cli import main
from sparedof.errors import SparedofError, UnsupportedJointError
from sparedof.scenario import find_task_file

PAPER = str(find_task_file("paper_4dof.py"))
SWAP = str(Path(PAPER).with_name("urdf_swap.py"))
QUICK = ["--param", "case=2", "--param", "duration=0.5"]


def _existing_file(tmp: Path) -> Path:
    f = tmp / "existing.txt"
    f.write_text("precious")
    return f


def _good_log(tmp: Path) -> Path:
    from test_log import _recorded

    return _recorded().save(tmp / "good.npz")


# (id, argv builder); every argv must fail with exit 2 before any run starts
CLI_CASES: list[tuple[str, Callable[[Path], list[str]]]] = [
    ("paper --out FILE", lambda t: ["paper", "--out", str(_existing_file(t)), "--quiet"]),
    ("paper --out FILE/sub", lambda t: ["paper", "--out", str(_existing_file(t) / "d")]),
    ("run --out FILE", lambda t: ["run", PAPER, *QUICK, "--out", str(_existing_file(t))]),
    ("run --json DIR", lambda t: ["run", PAPER, *QUICK, "--json", str(t)]),
    ("run --json FILE/x", lambda t: ["run", PAPER, *QUICK, "--json", str(_existing_file(t) / "x")]),
    ("run --json /dev/null", lambda t: ["run", PAPER, *QUICK, "--json", "/dev/null"]),
    ("play --html DIR", lambda t: ["play", str(_good_log(t)), "--html", str(t)]),
    ("play --speed 0", lambda t: ["play", str(_good_log(t)), "--speed", "0", "--html", "x.html"]),
    ("play --speed nan", lambda t: ["play", str(_good_log(t)), "--speed", "nan"]),
    ("play --speed -1", lambda t: ["play", str(_good_log(t)), "--speed=-1"]),
    ("play missing", lambda t: ["play", str(t / "missing.npz")]),
    ("play text file", lambda t: ["play", str(_existing_file(t))]),
    ("run dt=1e9", lambda t: ["run", PAPER, "--param", "case=2", "--param", "dt=1e9"]),
    ("run theta3_goal=1e300", lambda t: ["run", PAPER, *QUICK, "--param", "theta3_goal=1e300"]),
    ("run duration=1e9", lambda t: ["run", PAPER, "--param", "case=2", "--param", "duration=1e9"]),
    ("run dt=1e-9", lambda t: ["run", PAPER, "--param", "case=2", "--param", "dt=1e-9"]),
    ("run duration=inf", lambda t: ["run", PAPER, "--param", "case=2", "--param", "duration=inf"]),
    ("urdf_swap locked=yaw=abc", lambda t: ["run", SWAP, "--param", "locked=yaw=abc"]),
    ("run missing file", lambda t: ["run", str(t / "nope.py")]),
    ("run --log-every 0", lambda t: ["run", PAPER, *QUICK, "--log-every", "0"]),
]  # fmt: skip


@pytest.mark.parametrize("build", [c[1] for c in CLI_CASES], ids=[c[0] for c in CLI_CASES])
def test_cli_bad_input_is_one_line_and_exit_2(
    build: Callable[[Path], list[str]], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    work = tmp_path / "work"
    work.mkdir()
    argv = build(work)
    before = {p: p.read_bytes() for p in work.rglob("*") if p.is_file()}
    t0 = time.perf_counter()
    status = main(argv)
    elapsed = time.perf_counter() - t0
    captured = capsys.readouterr()
    lines = [line for line in captured.err.splitlines() if line.strip()]
    assert status == 2, captured.err
    assert len(lines) == 1 and lines[0].startswith("sparedof: error: "), captured.err
    assert "Traceback" not in captured.err + captured.out
    after = {p: p.read_bytes() for p in work.rglob("*") if p.is_file()}
    assert after == before  # nothing written, nothing corrupted
    assert elapsed < 20.0  # refused up front, not after a run


def _spherical_urdf(tmp: Path) -> Path:
    p = tmp / "sph.urdf"
    p.write_text(
        "<robot name='r'><link name='a'/><link name='b'/>"
        "<joint name='ball' type='spherical'><parent link='a'/><child link='b'/></joint></robot>"
    )
    return p


def _not_xml(tmp: Path) -> Path:
    p = tmp / "bad.urdf"
    p.write_bytes(b"\xff\xfe<robot")
    return p


def _robot(path: Any) -> Any:
    from sparedof.robot import Robot

    return Robot.from_urdf(path)


def _stack(levels: Any) -> Any:
    from sparedof.resolve import Stack

    return Stack(levels)


def _estimator(J0: Any) -> Any:
    from sparedof.estimation import JacobianEstimator

    return JacobianEstimator(J0)


def _posture(target: float) -> Any:
    from sparedof.robot import Robot
    from sparedof.tasks import Posture

    return Posture(Robot.load("arm4dof"), {"joint3": target})


def _fk(q: Any) -> Any:
    from sparedof.robot import Robot

    return Robot.load("arm4dof").frame_position(q, "tool")


API_CASES: list[tuple[str, Callable[[Path], Any], type[SparedofError]]] = [
    ("from_urdf(None)", lambda t: _robot(None), SparedofError),
    ("spherical joint", lambda t: _robot(_spherical_urdf(t)), UnsupportedJointError),
    ("URDF not XML", lambda t: _robot(_not_xml(t)), SparedofError),
    ("Stack(None)", lambda t: _stack(None), SparedofError),
    ("Stack('abc')", lambda t: _stack("abc"), SparedofError),
    ("string J0", lambda t: _estimator("abc"), SparedofError),
    ("ragged J0", lambda t: _estimator([[1.0, 2.0], [3.0]]), SparedofError),
    ("complex J0", lambda t: _estimator(np.eye(2) * 1j), SparedofError),
    ("complex q", lambda t: _fk(np.zeros(4) + 0.1j), SparedofError),
    ("posture goal 1e300", lambda t: _posture(1e300), SparedofError),
    ("posture goal nan", lambda t: _posture(math.nan), SparedofError),
]  # fmt: skip


@pytest.mark.parametrize(
    ("build", "kind"), [c[1:] for c in API_CASES], ids=[c[0] for c in API_CASES]
)
def test_api_bad_input_is_a_typed_error(
    build: Callable[[Path], Any], kind: type[SparedofError], tmp_path: Path
) -> None:
    with pytest.raises(kind) as err:
        build(tmp_path)
    assert "\n" not in str(err.value).strip()


def test_a_write_that_fails_after_the_run_saves_the_results_elsewhere(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # a scenario whose figure lands where a folder appears during the run: the
    # validated --out folder still fails at write time, for real (IsADirectoryError)
    scenario = tmp_path / "blocked.py"
    scenario.write_text(
        Path(PAPER).read_text()
        + "\n\ndef figures(logs, out):\n"
        + "    from sparedof.atomic import write_bytes\n\n"
        + "    (out / 'fig.png').mkdir()\n"
        + "    return [write_bytes(out / 'fig.png', b'png')]\n"
    )
    out = tmp_path / "out"
    status = main(["run", str(scenario), *QUICK, "--out", str(out)])
    captured = capsys.readouterr()
    lines = [line for line in captured.err.splitlines() if line.strip()]
    assert status == 2 and len(lines) == 1, captured.err
    assert "fig.png" in lines[0] and "saved to" in lines[0]
    assert "RMS image error" in captured.out  # the table was printed all the same
    rescue = Path(lines[0].split("saved to ")[1].split(" instead")[0])
    try:
        assert sorted(p.name for p in rescue.iterdir()) == ["case2.npz", "summary.json"]
        from sparedof.log import Log

        assert len(Log.load(rescue / "case2.npz")) > 0
    finally:
        import shutil

        shutil.rmtree(rescue, ignore_errors=True)
