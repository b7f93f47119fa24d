"""Implementations of the ``sparedof`` sub-commands (kept apart from argument parsing)."""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from sparedof.errors import NameNotFound, OutputError, ScenarioError, SparedofError

# what ``sparedof paper`` writes (two runs, figures, the page), rounded up, bytes
PAPER_OUTPUT_BYTES = 32 << 20


def _write_json(path: Path, data: Any) -> Path:
    """Write the run summary as strict JSON, atomically (:func:`sparedof.atomic.write_json`)."""
    from sparedof.atomic import write_json

    return write_json(path, data)


def _execute(
    scenario_path: Path,
    overrides: Mapping[str, Any],
    out: Path | None,
    json_path: Path | None,
    quiet: bool,
    playback: Sequence[str] = (),
    viz: bool = False,
    log_every: int | None = None,
) -> tuple[dict[str, Any], list[Path]]:
    """Build and run every run of a scenario file; save what was asked. Returns (summary, files)."""
    from sparedof.checks import positive
    from sparedof.report import summarize
    from sparedof.scenario import load_scenario

    sf = load_scenario(scenario_path)
    scenario = sf.build(overrides)
    if log_every is not None:
        every = positive("--log-every", log_every, integer=True)
        for run in scenario.runs:
            run.simulation.log_every = every
    logs = {}
    for run in scenario.runs:
        if viz:
            run.simulation.viz = True
        try:
            logs[run.name] = run.execute(progress=False if quiet else None)
        finally:
            live = getattr(run.simulation, "live", None)
            if live is not None:
                live.close()
    summary = summarize(logs)
    for name in summary:
        summary[name]["parameters"] = scenario.parameters
        summary[name]["scenario"] = scenario.name
        if sf.report is not None:
            summary[name]["report"] = sf.report(logs[name])
    try:
        written = _save_outputs(sf, logs, summary, out, json_path, playback)
    except OutputError as exc:
        if not quiet:  # what was computed is shown, and saved elsewhere
            _print_results(scenario.name, sf, summary, [])
        raise OutputError(f"{exc}; {_rescue(logs, summary)}", path=exc.path) from None
    if not quiet:
        _print_results(scenario.name, sf, summary, written)
    return summary, written


def _print_results(name: str, sf: Any, summary: dict[str, Any], written: list[Path]) -> None:
    from sparedof.report import format_table

    print(f"{name}: {sf.description}")
    print(format_table(summary))
    if sf.format_report is not None:
        for run in summary:
            if "report" in summary[run]:
                print(sf.format_report(run, summary[run]["report"]))
    for p in written:
        print(f"wrote {p}")


def _save_outputs(
    sf: Any,
    logs: Mapping[str, Any],
    summary: dict[str, Any],
    out: Path | None,
    json_path: Path | None,
    playback: Sequence[str],
) -> list[Path]:
    """Write the runs, the summary, the figures and the page that were asked for."""
    written: list[Path] = []
    if out is not None:
        for name, log in logs.items():
            written.append(log.save(out / f"{name}.npz"))
        written.append(_write_json(out / "summary.json", summary))
        if sf.figures is not None:
            written.extend(Path(p) for p in sf.figures(logs, out))
        for name in playback:
            if name not in logs:
                continue
            written.append(_playback(logs[name], out / "playback.html"))
    if json_path is not None:
        written.append(_write_json(json_path, summary))
    return written


def _rescue(logs: Mapping[str, Any], summary: dict[str, Any]) -> str:
    """Save the runs and the summary in a new temporary folder; says where (or that it failed)."""
    import tempfile

    try:
        folder = Path(tempfile.mkdtemp(prefix="sparedof-rescue-"))
        for name, log in logs.items():
            log.save(folder / f"{name}.npz")
        _write_json(folder / "summary.json", summary)
    except OSError as exc:  # OutputError included
        return f"the results could not be saved elsewhere either ({exc})"
    return f"the runs and summary.json were saved to {folder} instead"


def check_outputs(out: Path | None, json_path: Path | None, need_bytes: int = 0) -> None:
    """Validate the output folder and the summary file before any work (OutputError)."""
    from sparedof.atomic import check_output_dir, check_output_file

    if json_path is not None:
        check_output_file(json_path, what="--json file")
    if out is not None:
        check_output_dir(out, need_bytes=need_bytes, what="--out folder")


def _playback(log: Any, path: Path) -> Path:
    """Write the standalone meshcat playback page of ``log``."""
    from sparedof.viz import write_html

    return Path(write_html(log, path))


def cmd_paper(args: argparse.Namespace) -> int:
    """``sparedof paper [--out DIR]``: both cases of tasks/paper_4dof.py, table, figures, page."""
    from sparedof.scenario import find_task_file

    path = find_task_file("paper_4dof.py")
    quiet = bool(getattr(args, "quiet", False))
    check_outputs(Path(args.out), None, need_bytes=PAPER_OUTPUT_BYTES)
    t0 = time.perf_counter()
    _execute(path, {"case": "both"}, Path(args.out), None, quiet, playback=("case2",))
    if not quiet:
        print(f"total wall time {time.perf_counter() - t0:.2f} s")
    return 0


def cmd_run(args: argparse.Namespace) -> int:
    """``sparedof run FILE [--param k=v ...] [--out DIR] [--json PATH] [--quiet] [--viz]``."""
    from sparedof.scenario import parse_assignments

    path = Path(args.file)
    if not path.is_file():
        raise ScenarioError(f"no scenario file {str(path)!r}")
    overrides = parse_assignments(args.param or [])
    out = Path(args.out) if args.out else None
    json_path = Path(args.json) if args.json else None
    check_outputs(out, json_path)
    every = getattr(args, "log_every", None)
    _execute(path, overrides, out, json_path, bool(args.quiet), viz=bool(args.viz), log_every=every)
    return 0


def cmd_play(args: argparse.Namespace) -> int:
    from sparedof.viz.cli import play_command

    return play_command(args)


def cmd_sweep(args: argparse.Namespace) -> int:
    """``sparedof sweep FILE --grid k=v1,v2 ... --out DIR``: see sparedof.sweep."""
    from sparedof.sweep.command import sweep_command

    return sweep_command(args)


def _repo_root() -> Path:
    for p in Path(__file__).resolve().parents:
        if (p / "benchmarks" / "harness.py").is_file():
            return p
    raise SparedofError(
        "the benchmarks are not installed with the package: run 'sparedof bench' from a "
        "sparedof checkout (it ships benchmarks/)"
    )


def cmd_bench(args: argparse.Namespace) -> int:
    """``sparedof bench [NAMES]``: run benchmarks/bench_<name>.py, each in its own process."""
    root = _repo_root()
    available = sorted(p.stem[len("bench_") :] for p in (root / "benchmarks").glob("bench_*.py"))
    names = list(args.names) or available
    for name in names:
        if name not in available:
            raise NameNotFound(name, available, context="benchmarks/")
    status = 0
    for name in names:
        print(f"== bench {name}", flush=True)
        result = subprocess.run([sys.executable, "-m", f"benchmarks.bench_{name}"], cwd=root)
        status = status or result.returncode
    return status
