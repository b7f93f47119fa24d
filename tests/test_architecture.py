"""The walls of docs/architecture.md, checked on the source itself.

Imports run one way, from the top floor down; ``estimation/`` is numpy on (Δθ, Δx)
and imports nothing of the robot world; the adaptive visual servo never imports the
robot, the features or Pinocchio (it cannot read ground truth); library code never
validates with ``assert``. Every import counts, including those inside functions.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "sparedof"

# floor of each top-level module or subpackage; a module may import its own floor or lower
FLOORS = {
    "errors": 0, "atomic": 0, "trajectories": 0, "checks": 0, "kernels": 0, "subspace": 0,
    "measurement": 0, "interrupts": 0,
    "robot": 1, "camera": 1, "estimation": 1, "log": 1, "faults": 1,
    "features": 2, "viz": 2, "plots": 2, "placement": 2, "imaging": 2, "limits": 2,
    "tasks": 3,
    "resolve": 4,
    "sim": 5,
    "scenario": 6, "report": 6, "sweep": 6, "commands": 6, "cli": 6, "pipeline": 6,
    "sensing": 6,
}  # fmt: skip


def _modules() -> list[Path]:
    return sorted(p for p in SRC.rglob("*.py") if p.name != "__init__.py" or p.parent != SRC)


def _unit(path: Path) -> str:
    rel = path.relative_to(SRC).parts
    return rel[0].removesuffix(".py")


def _imports(path: Path) -> list[tuple[int, str]]:
    tree = ast.parse(path.read_text(), filename=str(path))
    found: list[tuple[int, str]] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.append((node.lineno, node.module))
            if node.module == "sparedof":
                found += [(node.lineno, f"sparedof.{alias.name}") for alias in node.names]
    return found


def test_every_module_has_a_floor() -> None:
    units = {_unit(p) for p in _modules()}
    assert units <= set(FLOORS), f"give these a floor in FLOORS: {sorted(units - set(FLOORS))}"


@pytest.mark.parametrize("path", _modules(), ids=lambda p: str(p.relative_to(SRC)))
def test_imports_run_downward(path: Path) -> None:
    own = FLOORS[_unit(path)]
    bad = []
    for line, name in _imports(path):
        parts = name.split(".")
        if parts[0] != "sparedof" or len(parts) < 2 or parts[1] not in FLOORS:
            continue
        if FLOORS[parts[1]] > own:
            bad.append(f"line {line}: {name} (floor {FLOORS[parts[1]]} > {own})")
    assert not bad, f"{path.name} imports upward: {bad}"


@pytest.mark.parametrize("path", sorted((SRC / "estimation").glob("*.py")), ids=lambda p: p.name)
def test_estimation_is_pure_numpy(path: Path) -> None:
    allowed_sparedof = {
        "sparedof.errors", "sparedof.checks", "sparedof.kernels", "sparedof.subspace",
        "sparedof.estimation",
    }  # fmt: skip
    bad = []
    for line, name in _imports(path):
        top = name.split(".")[0]
        if top == "sparedof":
            if not any(name == a or name.startswith(a + ".") for a in allowed_sparedof):
                bad.append(f"line {line}: {name}")
        elif top not in {"numpy", "__future__", "math", "typing", "dataclasses", "collections",
                         "enum", "copy", "functools", "itertools", "warnings"}:  # fmt: skip
            bad.append(f"line {line}: {name}")
    assert not bad, f"estimation/{path.name} reaches outside numpy: {bad}"


def test_adaptive_servo_cannot_read_ground_truth() -> None:
    path = SRC / "tasks" / "adaptive_servo.py"
    forbidden = ("sparedof.robot", "sparedof.features", "sparedof.camera", "pinocchio")
    bad = [f"line {ln}: {n}" for ln, n in _imports(path) if n.startswith(forbidden)]
    assert not bad, f"the adaptive servo imports the robot world: {bad}"


@pytest.mark.parametrize("path", _modules(), ids=lambda p: str(p.relative_to(SRC)))
def test_no_assert_in_library_code(path: Path) -> None:
    tree = ast.parse(path.read_text(), filename=str(path))
    lines = [node.lineno for node in ast.walk(tree) if isinstance(node, ast.Assert)]
    assert not lines, f"{path.name} uses assert at lines {lines}: raise a sparedof error"
