"""``sparedof bench``: its help lists the benchmarks, a quick run writes out/bench/ only."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from sparedof.cli import main

ROOT = Path(__file__).resolve().parents[1]


def test_help_lists_each_benchmark_with_what_and_how_long(
    capsys: pytest.CaptureFixture[str],
) -> None:
    with pytest.raises(SystemExit) as info:
        main(["bench", "--help"])
    assert info.value.code == 0
    out = capsys.readouterr().out
    for path in sorted((ROOT / "benchmarks").glob("bench_*.py")):
        assert f"  {path.stem[len('bench_') :]} (" in out, path.stem
    assert "estimator (about 4 min, --quick 60 s)" in out
    assert "One estimator step" in out  # what it measures: the first line of its docstring
    assert "--record" in out and "out/bench" in out


def test_quick_run_writes_out_bench_and_leaves_results_md_alone(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    tracked = ROOT / "benchmarks" / "RESULTS.md"
    before = tracked.read_bytes()
    out = tmp_path / "bench"
    assert main(["bench", "paper", "--quick", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    results = (out / "RESULTS.md").read_text()
    assert "<!-- bench:paper -->" in results and "Quick smoke run" in results
    assert "| simulation | case 1, 50 s |" in results
    assert "| command | sparedof paper, side by side (default) |" in results
    assert "the simulations' wall times" in results
    assert json.loads((out / "durations.json").read_text())["paper"]["quick"] > 0
    assert f"results: {out / 'RESULTS.md'}" in printed
    assert tracked.read_bytes() == before  # only --record writes the tracked tables
    # the machine line names the installed versions that change the numbers
    import numpy
    import pinocchio

    assert f"numpy {numpy.__version__}, " in results
    assert f"pin {pinocchio.__version__}, " in results


@pytest.mark.parametrize(
    "name",
    [
        "bench_discovery",
        "bench_faults",
        "bench_faults_joint",
        "bench_noise",
        "bench_sweep",
        "discovery_quick",
        "truth_turn",
    ],
)
def test_each_study_prints_its_own_help(name: str, capsys: pytest.CaptureFixture[str]) -> None:
    """A study's own ``--help`` formats (a bare % in a help string used to garble it)."""
    import importlib

    module = importlib.import_module(f"benchmarks.{name}")
    with pytest.raises(SystemExit) as info:
        module.main(["--help"])
    assert info.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith("usage:") and "option_strings" not in out
