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


def test_every_public_name_resolves_from_a_fresh_import() -> None:
    # submodules too (sd.features, sd.subspace) without importing them first
    code = (
        "import sparedof as sd; "
        "missing = [n for n in sd.__all__ if getattr(sd, n, None) is None]; "
        "print(missing, sd.features.ImageTarget is sd.ImageTarget, sd.Switchable.__module__)"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert result.stdout.split() == ["[]", "True", "sparedof.tasks.switchable"]


def test_type_checkers_see_every_lazy_name() -> None:
    # each lazy name is also imported under TYPE_CHECKING, from the module _LAZY names
    import ast
    from pathlib import Path

    tree = ast.parse(Path(sparedof.__file__).read_text())
    typed: dict[str, str] = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and getattr(node.test, "id", "") == "TYPE_CHECKING":
            for imp in node.body:
                if isinstance(imp, ast.ImportFrom) and imp.module:
                    for alias in imp.names:
                        typed[alias.name] = imp.module
    lazy = sparedof._LAZY
    submodules = set(sparedof._SUBMODULES)
    assert {k: v for k, v in typed.items() if k not in submodules} == {
        k: v for k, v in lazy.items()
    }
    assert {k for k, v in typed.items() if v == "sparedof"} == submodules
    assert sorted(sparedof.__all__) == sorted([*lazy, *submodules]) == sparedof.__all__
