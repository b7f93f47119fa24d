"""The package installs, imports lazily, and its command line answers."""

from __future__ import annotations

import subprocess
import sys

import pytest

import sparedof
from sparedof import errors
from sparedof.cli import main


def test_help_exits_zero(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as info:
        main(["--help"])
    assert info.value.code == 0
    out = capsys.readouterr().out
    for command in ("paper", "run", "play", "bench"):
        assert command in out


def test_console_script_help() -> None:
    result = subprocess.run(
        [sys.executable, "-m", "sparedof.cli", "--help"], capture_output=True, text=True
    )
    assert result.returncode == 0
    assert "sparedof" in result.stdout


def test_import_is_lazy() -> None:
    code = (
        "import sys, sparedof; "
        "heavy = [m for m in ('pinocchio', 'qpsolvers', 'scipy', 'meshcat', 'matplotlib') "
        "if m in sys.modules]; print(heavy)"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "[]"


def test_unknown_attribute() -> None:
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        _ = sparedof.nope  # type: ignore[attr-defined]


def test_name_not_found_lists_valid_names() -> None:
    exc = errors.FrameNotFound("hnd", ["hand", "tip"])
    assert isinstance(exc, LookupError) and isinstance(exc, sparedof.SparedofError)
    assert str(exc) == "unknown frame 'hnd'; valid frames: ['hand', 'tip']"


def test_check_shape_and_finite() -> None:
    import numpy as np

    with pytest.raises(errors.ShapeError, match=r"expected shape \(3, \*\)"):
        errors.check_shape("x", np.zeros((2, 2)), (3, None))
    errors.check_shape("x", np.zeros((3, 5)), (3, None))
    with pytest.raises(errors.NonFiniteError, match="indices"):
        errors.check_finite("x", np.array([1.0, np.nan]))
