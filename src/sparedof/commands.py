"""Implementations of the ``sparedof`` sub-commands (kept apart from argument parsing)."""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import time
from collections.abc import Mapping, Sequence
from functools import partial
from pathlib import Path
from typing import Any

from sparedof.errors import NameNotFound, OutputError, ScenarioError, SparedofError

# what ``sparedof paper`` writes (two runs, figures, the page), rounded up, bytes
PAPER_OUTPUT_BYTES = 32 << 20


def _write_json(path: Path, data: Any) -> Path:
    """Write the run summary as strict JSON, atomically (:func:`sparedof.atomic.write_json`)."""
    from sparedof.atomic import write_json

    return write_json(path, data)


def _simulate(runs: Sequence[Any], viz: bool, quiet: bool, status: Any) -> dict[str, Any]:
    """Run every run; several side by side (forked) when there is no live view. Returns logs."""
    from sparedof.pipeline import run_jobs

    if viz or len(runs) < 2:
        logs = {}
        for run in runs:
            if viz:
                run.simulation.viz = True
            logs[run.name] = run.execute(progress=False if quiet else None)
        return logs
    names = ", ".join(run.name for run in runs)
    with status.phase(f"simulating {names}"):
        return run_jobs({run.name: partial(run.execute, progress=False) for run in runs}, status)


def _hold_live_views(runs: Sequence[Any], hold_s: float | None, quiet: bool) -> None:
    """Keep the runs' live views open ``hold_s`` seconds (None: until Ctrl-C), then close them."""
    views = [v for v in (getattr(r.simulation, "live", None) for r in runs) if v is not None]
    try:
        if views and (hold_s is None or hold_s > 0):
            until = "Ctrl-C to close it" if hold_s is None else f"closing in {hold_s:g} s"
            if not quiet:
                print(
                    f"sparedof: the live view stays open at {views[-1].url} ({until})", flush=True
                )
            deadline = math.inf if hold_s is None else time.monotonic() + hold_s
            while time.monotonic() < deadline:
                time.sleep(min(0.25, max(0.0, deadline - time.monotonic())))
    except KeyboardInterrupt:
        pass
    finally:
        for view in views:
            view.close()


def _figures(sf: Any, logs: Mapping[str, Any], out: Path, formats: Sequence[str]) -> list[Path]:
    """The scenario file's figures, in ``formats`` when its ``figures`` takes them."""
    import inspect

    if sf.figures is None:
        return []
    if "formats" in inspect.signature(sf.figures).parameters:
        return [Path(p) for p in sf.figures(logs, out, formats=tuple(formats))]
    return [Path(p) for p in sf.figures(logs, out)]


def _outputs(
    sf: Any,
    logs: Mapping[str, Any],
    out: Path,
    playback: Sequence[str],
    formats: Sequence[str],
    status: Any,
) -> list[Path]:
    """Figures and playback pages, side by side (figures in a forked child). Returns the files."""
    from sparedof.pipeline import run_jobs

    pages = [name for name in playback if name in logs]
    jobs: dict[str, Any] = {}
    if sf.figures is not None:
        jobs["figures"] = lambda: _figures(sf, logs, out, formats)
    if pages:
        jobs["page"] = lambda: [_playback(logs[n], out / "playback.html") for n in pages]
    if not jobs:
        return []
    label = " and ".join({"figures": "figures", "page": "playback page"}[k] for k in jobs)
    with status.phase(label):
        done = run_jobs(jobs, status)
    return [p for key in jobs for p in done[key]]


def _execute(
    scenario_path: Path,
    overrides: Mapping[str, Any],
    out: Path | None,
    json_path: Path | None,
    quiet: bool,
    playback: Sequence[str] = (),
    viz: bool = False,
    log_every: int | None = None,
    formats: Sequence[str] = ("png",),
    viz_hold: float | None = 0.0,
) -> tuple[dict[str, Any], list[Path]]:
    """Build and run every run of a scenario file; save what was asked. Returns (summary, files).

    Progress goes to stderr on a terminal (nothing with ``quiet``); the table and the
    files written go to stdout (nothing with ``quiet``).
    """
    from sparedof.checks import positive
    from sparedof.pipeline import Status
    from sparedof.report import summarize
    from sparedof.scenario import load_scenario

    status = Status(enabled=False if quiet else None)
    with status.phase(f"loading {scenario_path.name}"):
        sf = load_scenario(scenario_path)
        scenario = sf.build(overrides)
    if log_every is not None:
        every = positive("--log-every", log_every, integer=True)
        for run in scenario.runs:
            run.simulation.log_every = every
    try:
        logs = _simulate(scenario.runs, viz, quiet, status)
    finally:
        if viz:
            _hold_live_views(scenario.runs, viz_hold, quiet)
    summary = summarize(logs)
    for name in summary:
        summary[name]["parameters"] = scenario.parameters
        summary[name]["scenario"] = scenario.name
        if sf.report is not None:
            summary[name]["report"] = sf.report(logs[name])
    try:
        written = _save_outputs(sf, logs, summary, out, json_path, playback, formats, status)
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
    formats: Sequence[str] = ("png",),
    status: Any = None,
) -> list[Path]:
    """Write the runs, the summary, the figures and the page that were asked for."""
    from sparedof.pipeline import Status

    written: list[Path] = []
    if out is not None:
        for name, log in logs.items():
            written.append(log.save(out / f"{name}.npz"))
        written.append(_write_json(out / "summary.json", summary))
        status = status if status is not None else Status(enabled=False)
        written.extend(_outputs(sf, logs, out, playback, formats, status))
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


def _formats(args: argparse.Namespace) -> tuple[str, ...]:
    from sparedof.plots.style import parse_formats

    return parse_formats(getattr(args, "format", None) or "png")


def cmd_paper(args: argparse.Namespace) -> int:
    """``sparedof paper [--out DIR] [--format png,pdf,svg] [--quiet]``: both cases, table,
    figures, page; the simulations side by side, then the figures beside the page."""
    from sparedof.scenario import find_task_file

    path = find_task_file("paper_4dof.py")
    quiet = bool(getattr(args, "quiet", False))
    formats = _formats(args)
    check_outputs(Path(args.out), None, need_bytes=PAPER_OUTPUT_BYTES)
    t0 = time.perf_counter()
    summary, _ = _execute(
        path, {"case": "both"}, Path(args.out), None, quiet, playback=("case2",), formats=formats
    )
    if not quiet:
        sims = sum(float(s.get("wall_time_s") or 0.0) for s in summary.values())
        total = time.perf_counter() - t0
        ratio = f"{total / sims:.1f}x " if sims > 0 else ""
        print(
            f"total wall time {total:.2f} s, {ratio}the simulations' {sims:.2f} s "
            "(run side by side; then the figures beside the page)"
        )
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
    formats = _formats(args)
    check_outputs(out, json_path)
    hold = getattr(args, "viz_hold", None)
    _execute(
        path,
        overrides,
        out,
        json_path,
        bool(args.quiet),
        viz=bool(args.viz),
        log_every=getattr(args, "log_every", None),
        formats=formats,
        viz_hold=None if hold is None else float(hold),
    )
    return 0


def cmd_play(args: argparse.Namespace) -> int:
    """``sparedof play RUN [--html PAGE] [--speed X]``: the run's page, served or written."""
    from sparedof.pipeline import Status
    from sparedof.viz.cli import play_command

    return play_command(args, Status())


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


BENCH_ABOUT_S = {
    "estimator": (220, 60),
    "faults": (200, 10),
    "faults_joint": (15, 9),
    "noise": (15, 8),
    "paper": (40, 8),
    "scaling": (60, 25),
    "stack": (120, 40),
}
"""About how long each benchmark takes on a quiet 2-core machine, s: (full, --quick).
The durations measured by ``sparedof bench`` (``out/bench/durations.json``) take over."""


def _bench_files() -> dict[str, Path]:
    root = _repo_root()
    return {p.stem[len("bench_") :]: p for p in sorted((root / "benchmarks").glob("bench_*.py"))}


def _about(seconds: float) -> str:
    return f"{seconds:.0f} s" if seconds < 90 else f"{seconds / 60:.0f} min"


def bench_catalogue(durations_file: Path | None = None) -> list[tuple[str, str, str]]:
    """(name, what it measures, about how long) of each benchmark in benchmarks/."""
    import ast

    measured: dict[str, Any] = {}
    if durations_file is not None and durations_file.is_file():
        try:
            measured = json.loads(durations_file.read_text())
        except ValueError:
            measured = {}
    out = []
    for name, path in _bench_files().items():
        doc = ast.get_docstring(ast.parse(path.read_text())) or ""
        what = " ".join(doc.split("\n\n")[0].split()) or "(no description)"
        full, fast = (measured.get(name, {}).get(k) for k in ("full", "quick"))
        guess = BENCH_ABOUT_S.get(name)
        full = full if full is not None else (guess[0] if guess else None)
        fast = fast if fast is not None else (guess[1] if guess else None)
        about = "duration not measured yet"
        if full is not None:
            about = f"about {_about(full)}" + (f", --quick {_about(fast)}" if fast else "")
        out.append((name, what, about))
    return out


def bench_help(durations_file: Path | None = None) -> str:
    """The benchmarks' list for ``sparedof bench --help``."""
    import textwrap

    try:
        rows = bench_catalogue(durations_file)
    except SparedofError as exc:
        return str(exc)
    lines = ["benchmarks (what each measures; about how long):"]
    for name, what, about in rows:
        lines.append(f"  {name} ({about})")
        lines += textwrap.wrap(what, 84, initial_indent="      ", subsequent_indent="      ")
    lines += [
        "",
        "Results go to OUT/RESULTS.md (default out/bench/); --record writes",
        "benchmarks/RESULTS.md instead (the tracked tables).",
    ]
    return "\n".join(lines)


def _relay(cmd: list[str], cwd: Path, env: dict[str, str], status: Any) -> int:
    """Run ``cmd``, printing its output as it comes; the status line shows it is alive."""
    import queue
    import threading

    proc = subprocess.Popen(
        cmd, cwd=cwd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
    )
    lines: queue.Queue[str | None] = queue.Queue()

    def read() -> None:
        stream = proc.stdout
        if stream is not None:
            for line in stream:
                lines.put(line.rstrip("\n"))
        lines.put(None)

    threading.Thread(target=read, daemon=True).start()
    try:
        while (line := lines.get()) is not None:
            status.print(line)
        return proc.wait()
    except BaseException:
        proc.kill()
        proc.wait()
        raise


def cmd_bench(args: argparse.Namespace) -> int:
    """``sparedof bench [NAMES] [--quick] [--record] [--out DIR]``: run benchmarks/bench_<name>.py,
    each in its own process; results to DIR/RESULTS.md (or benchmarks/RESULTS.md with --record)."""
    import os

    from sparedof.pipeline import Status

    root = _repo_root()
    available = list(_bench_files())
    names = list(args.names) or available
    for name in names:
        if name not in available:
            raise NameNotFound(name, available, context="benchmarks/")
    out = Path(getattr(args, "out", None) or "out/bench").resolve()
    out.mkdir(parents=True, exist_ok=True)
    quick, record = bool(getattr(args, "quick", False)), bool(getattr(args, "record", False))
    env = dict(os.environ, SPAREDOF_BENCH_OUT=str(out), PYTHONUNBUFFERED="1")
    env.update(SPAREDOF_BENCH_QUICK="1" if quick else "0", SPAREDOF_BENCH_RECORD="1" * record)
    status, durations = Status(), _load_durations(out / "durations.json")
    code = 0
    for name in names:
        cmd = [sys.executable, "-m", f"benchmarks.bench_{name}", *(["--quick"] * quick)]
        t0 = time.perf_counter()
        with status.phase(f"bench {name}" + " (quick)" * quick):
            result = _relay(cmd, root, env, status)
        durations.setdefault(name, {})["quick" if quick else "full"] = time.perf_counter() - t0
        code = code or result
    _write_json(out / "durations.json", durations)
    where = root / "benchmarks" / "RESULTS.md" if record else out / "RESULTS.md"
    print(f"results: {where}")
    return code


def _load_durations(path: Path) -> dict[str, dict[str, float]]:
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return {}
    return data if isinstance(data, dict) else {}
