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


def _snippets() -> list[tuple[str, str | None]]:
    """Each Python block of the README, with the text block that follows it (what it prints)
    when the next block is one."""
    blocks = re.findall(r"```(\w+)\n(.*?)```", README, flags=re.S)
    out = []
    for i, (lang, code) in enumerate(blocks):
        if lang == "python":
            following = blocks[i + 1] if i + 1 < len(blocks) else ("", "")
            out.append((code, following[1] if following[0] == "text" else None))
    return out


def test_the_readme_has_its_snippets() -> None:
    snippets = _snippets()
    assert len(snippets) == 2  # the paper's stack, the Panda on the defaults
    assert all(printed is not None for _, printed in snippets)


@pytest.mark.parametrize("index", [0, 1], ids=["paper-stack", "panda-defaults"])
def test_readme_snippet_prints_what_the_readme_says(
    index: int, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """Runs as written (full duration: a few seconds each), prints exactly the block after it."""
    code, printed = _snippets()[index]
    monkeypatch.chdir(tmp_path)
    namespace: dict[str, object] = {"__name__": "__readme__"}
    exec(compile(code, "README.md", "exec"), namespace)
    out = capsys.readouterr().out
    assert [line.rstrip() for line in out.strip().splitlines()] == (
        printed or ""
    ).strip().splitlines()
    log = namespace["log"]
    assert len(log.t) > 0  # type: ignore[attr-defined]
    if index == 0:
        assert (tmp_path / "out" / "run.npz").is_file()
        assert len(log.t) == round(10.0 / 0.033)  # type: ignore[attr-defined]


def test_the_paper_stack_snippet_is_the_paper_table() -> None:
    """The snippet's detection time and θ₃ are those of the table (sparedof paper, case 2)."""
    (_code, printed), _ = _snippets()
    table = README[README.index("<!-- paper-table -->") : README.index("<!-- /paper-table -->")]
    found = re.search(r"redundancy found at \(s\)\s+none\s+([0-9.]+)", table)
    assert found is not None and f"t = {found.group(1)}" in (printed or "")
    theta = re.search(r"final theta3 \(rad\).*\)\s+(-[0-9.]+) \(goal", table)
    assert theta is not None
    shown = re.search(r"theta3 at 10.0 s: (-[0-9.]+) rad", printed or "")
    assert shown is not None and abs(float(shown.group(1)) - float(theta.group(1))) < 0.002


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


def test_the_check_compares_case_1_theta3_by_what_the_table_says() -> None:
    """Case 1's final θ₃ drifts with round-off (0.0448 rad on one install, 0.1158 on
    another, the same code): the check asks that it stays away from the goal, and
    compares case 2's value exactly."""
    import importlib.util

    spec = importlib.util.spec_from_file_location(
        "readme_numbers", ROOT / "scripts" / "readme_numbers.py"
    )
    assert spec is not None and spec.loader is not None
    numbers = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(numbers)
    row = "final theta3 (rad)               {} (goal -1.0472)  {} (goal -1.0472)"
    table = "redundancy found at (s)   none   2.67\n" + row
    same = numbers._comparable(table.format("0.0448", "-1.0464"))
    assert numbers._comparable(table.format("0.1158", "-1.0464")) == same
    assert numbers._comparable(table.format("-1.0400", "-1.0464")) != same  # case 1 at the goal
    assert numbers._comparable(table.format("0.0448", "-1.0300")) != same  # case 2 moved
