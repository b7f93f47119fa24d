"""Implementations of the ``sparedof`` sub-commands (kept apart from argument parsing)."""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from sparedof.errors import NameNotFound, ScenarioError, SparedofError


def _write_json(path: Path, data: Any) -> Path:
    """Write JSON atomically (temp file then rename)."""
    import os
    import tempfile

    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)  # mkstemp's 0600 would make the summary private
    try:
        with os.fdopen(fd, "w") as fh:
            json.dump(_finite(data), fh, indent=2, allow_nan=False, default=_json_default)
            fh.write("\n")
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def _finite(obj: Any) -> Any:
    """NaN and inf become null, so the file is strict JSON."""
    import math

    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite(v) for v in obj]
    return obj


def _json_default(obj: Any) -> Any:
    import numpy as np

    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    return str(obj)


def _execute(
    scenario_path: Path,
    overrides: Mapping[str, Any],
    out: Path | None,
    json_path: Path | None,
    quiet: bool,
    playback: Sequence[str] = (),
    viz: bool = False,
) -> tuple[dict[str, Any], list[Path]]:
    """Build and run every run of a scenario file; save what was asked. Returns (summary, files)."""
    from sparedof.report import format_table, summarize
    from sparedof.scenario import load_scenario

    sf = load_scenario(scenario_path)
    scenario = sf.build(overrides)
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
    written: list[Path] = []
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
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
    if not quiet:
        print(f"{scenario.name}: {sf.description}")
        print(format_table(summary))
        if sf.format_report is not None:
            for name in summary:
                if "report" in summary[name]:
                    print(sf.format_report(name, summary[name]["report"]))
        for p in written:
            print(f"wrote {p}")
    return summary, written


def _playback(log: Any, path: Path) -> Path:
    """Write the standalone meshcat playback page of ``log``."""
    from sparedof.viz import write_html

    return Path(write_html(log, path))


def cmd_paper(args: argparse.Namespace) -> int:
    """``sparedof paper [--out DIR]``: both cases of tasks/paper_4dof.py, table, figures, page."""
    from sparedof.scenario import find_task_file

    path = find_task_file("paper_4dof.py")
    quiet = bool(getattr(args, "quiet", False))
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
    _execute(path, overrides, out, json_path, bool(args.quiet), viz=bool(args.viz))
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
