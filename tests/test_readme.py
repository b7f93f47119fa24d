"""The README's Python tour runs as written (with a shorter duration), and its
commands are the ones CI runs."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()


def _blocks(lang: str) -> list[str]:
    return re.findall(rf"```{lang}\n(.*?)```", README, flags=re.S)


def test_python_tour_runs(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    (code,) = _blocks("python")
    code = code.replace("duration=10.0", "duration=3.0")
    monkeypatch.chdir(tmp_path)
    namespace: dict[str, object] = {}
    exec(compile(code, "README.md", "exec"), namespace)
    log = namespace["log"]
    assert (tmp_path / "out" / "run.npz").is_file()
    assert len(log.t) == round(3.0 / 0.033)  # type: ignore[attr-defined]


def test_ci_runs_the_readme_commands() -> None:
    bash = _blocks("bash")
    setup_test = next(b for b in bash if "pytest" in b).strip()
    ci = (ROOT / ".ci" / "run").read_text()
    setup, test = (part.strip() for part in setup_test.split("&&"))
    assert setup in ci
    assert test.replace(".venv/bin/python -m pytest", "python -m pytest") in ci
    main_job = next(b for b in bash if "sparedof paper" in b).strip()
    assert main_job == "bash scripts/setup.sh && .venv/bin/sparedof paper"


def test_readme_table_is_a_run_of_sparedof_paper() -> None:
    """scripts/readme_numbers.py regenerates it; --check compares all but the wall times."""
    import subprocess
    import sys

    result = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "readme_numbers.py"), "--check"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    assert "simulation wall time (s)" in README and "total wall time" in README
