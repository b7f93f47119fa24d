"""A small benchmark harness: medians over repeats, ratios to a baseline run in the
same process, and a Markdown table per benchmark.

Where the table goes: ``out/bench/RESULTS.md`` (or ``$SPAREDOF_BENCH_OUT/RESULTS.md``)
by default; the tracked ``benchmarks/RESULTS.md`` only when recording
(``SPAREDOF_BENCH_RECORD=1``, what ``sparedof bench --record`` sets). A quick smoke
run (``--quick`` on the command line, or ``SPAREDOF_BENCH_QUICK=1``) takes a few
repeats only: its numbers show that the benchmark runs, not how fast.

Usage::

    from benchmarks.harness import Bench
    bench = Bench("estimator", "One estimator step, 8-row J")
    bench.time("plain P, n=7", fn_plain, baseline=True)    # the reference of the group
    bench.time("UD, n=7", fn_ud)                            # reported as a ratio to it
    bench.write()                                           # replaces this bench's section

Each measurement calls ``fn`` in batches of ``number`` calls, ``repeat`` times, and
reports the median time per call (and the spread between quartiles). Ratios are
against the latest ``baseline=True`` row of the same group.
"""

from __future__ import annotations

import gc
import os
import platform
import statistics
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path

RESULTS = Path(__file__).with_name("RESULTS.md")
"""The tracked results, written only when recording."""

ROOT = Path(__file__).resolve().parents[1]


def recording() -> bool:
    """True when the results go to the tracked ``benchmarks/RESULTS.md``."""
    return os.environ.get("SPAREDOF_BENCH_RECORD", "") == "1"


def quick() -> bool:
    """True for a smoke run: ``--quick`` on the command line or ``SPAREDOF_BENCH_QUICK=1``."""
    return "--quick" in sys.argv[1:] or os.environ.get("SPAREDOF_BENCH_QUICK", "") == "1"


def out_root() -> Path:
    """The benchmarks' output folder: ``$SPAREDOF_BENCH_OUT`` or ``out/bench`` (never the
    tracked tree, even with ``--record``)."""
    return Path(os.environ.get("SPAREDOF_BENCH_OUT") or str(ROOT / "out" / "bench"))


def results_path() -> Path:
    """Where :meth:`Bench.write` writes by default (see the module docstring)."""
    if recording():
        return RESULTS
    return out_root() / "RESULTS.md"


@dataclass
class Row:
    group: str
    label: str
    median_s: float
    q1_s: float
    q3_s: float
    baseline_s: float | None
    note: str = ""

    @property
    def ratio(self) -> float | None:
        return None if self.baseline_s is None else self.median_s / self.baseline_s


def measure(
    fn: Callable[[], object], repeat: int = 25, number: int | None = None, budget_s: float = 0.4
) -> tuple[float, float, float]:
    """Median, first and third quartile of the time of one call of ``fn``, s.

    A quick run (:func:`quick`) takes at most 3 repeats of a 20 ms budget.
    """
    if quick():
        repeat, budget_s = min(repeat, 3), min(budget_s, 0.02)
        number = None if number is None else min(number, 10)
    fn()  # warm up (imports, caches, first allocation)
    if number is None:
        t0 = time.perf_counter()
        fn()
        once = max(time.perf_counter() - t0, 1e-7)
        number = max(1, min(10_000, int(budget_s / repeat / once)))
    samples = []
    gc_was_enabled = gc.isenabled()
    gc.disable()
    try:
        for _ in range(repeat):
            t0 = time.perf_counter()
            for _ in range(number):
                fn()
            samples.append((time.perf_counter() - t0) / number)
    finally:
        if gc_was_enabled:
            gc.enable()
    q = statistics.quantiles(samples, n=4) if len(samples) > 1 else [samples[0]] * 3
    return statistics.median(samples), q[0], q[2]


def interleaved(
    fns: dict[str, Callable[[], object]],
    rounds: int = 21,
    warmup: int = 20,
    batch_s: float = 0.01,
) -> dict[str, list[float]]:
    """Time several cases in interleaved rounds (every case, then again), s per call.

    A burst of load on a shared machine then hits every case alike, so per-round
    ratios between cases stay meaningful where absolute medians do not. Each case is
    warmed up ``warmup`` calls, then called in batches of about ``batch_s`` seconds.
    A quick run (:func:`quick`) takes 3 rounds of small batches.
    """
    if quick():
        rounds, warmup, batch_s = min(rounds, 3), min(warmup, 3), min(batch_s, 0.002)
    numbers = {}
    for label, fn in fns.items():
        for _ in range(warmup):
            fn()
        t0 = time.perf_counter()
        for _ in range(10):
            fn()
        once = max((time.perf_counter() - t0) / 10, 1e-7)
        numbers[label] = max(1, int(batch_s / once))
    times: dict[str, list[float]] = {label: [] for label in fns}
    gc_was_enabled = gc.isenabled()
    gc.disable()
    try:
        for _ in range(rounds):
            for label, fn in fns.items():
                t0 = time.perf_counter()
                for _ in range(numbers[label]):
                    fn()
                times[label].append((time.perf_counter() - t0) / numbers[label])
    finally:
        if gc_was_enabled:
            gc.enable()
    return times


def paired_ratio(times: list[float], baseline: list[float]) -> float:
    """Median of the per-round ratios of two interleaved cases."""
    return statistics.median(a / b for a, b in zip(times, baseline, strict=True))


def _fmt(seconds: float) -> str:
    if seconds < 1e-3:
        return f"{seconds * 1e6:.1f} µs"
    if seconds < 1.0:
        return f"{seconds * 1e3:.2f} ms"
    return f"{seconds:.2f} s"


class Bench:
    """A named set of measurements that writes one section of RESULTS.md."""

    def __init__(self, name: str, title: str, notes: str = "") -> None:
        self.name = name
        self.title = title
        self.notes = notes
        self.rows: list[Row] = []
        self._baselines: dict[str, float] = {}

    def time(
        self,
        label: str,
        fn: Callable[[], object],
        *,
        group: str = "",
        baseline: bool = False,
        repeat: int = 25,
        number: int | None = None,
        note: str = "",
    ) -> Row:
        """Measure ``fn`` and add a row. Prints the row as it goes."""
        med, q1, q3 = measure(fn, repeat=repeat, number=number)
        return self.add(label, med, q1, q3, group=group, baseline=baseline, note=note)

    def add(
        self,
        label: str,
        median_s: float,
        q1_s: float | None = None,
        q3_s: float | None = None,
        *,
        group: str = "",
        baseline: bool = False,
        note: str = "",
    ) -> Row:
        """Add a row measured elsewhere (e.g. the wall time of a whole run)."""
        if baseline:
            self._baselines[group] = median_s
        row = Row(
            group,
            label,
            median_s,
            q1_s if q1_s is not None else median_s,
            q3_s if q3_s is not None else median_s,
            self._baselines.get(group),
            note,
        )
        self.rows.append(row)
        ratio = f"  x{row.ratio:.2f}" if row.ratio is not None else ""
        print(
            f"[{self.name}] {group + ': ' if group else ''}{label}: {_fmt(median_s)}{ratio}",
            flush=True,
        )
        return row

    def markdown(self) -> str:
        lines = [f"## {self.title}", "", _machine(), ""]
        if quick():
            lines += ["**Quick smoke run (--quick): few repeats, not a measurement.**", ""]
        if self.notes:
            lines += [self.notes.strip(), ""]
        lines += [
            "| group | case | median | IQR | ratio to baseline | note |",
            "|---|---|---:|---:|---:|---|",
        ]
        for r in self.rows:
            ratio = (
                "baseline"
                if r.baseline_s == r.median_s and r.ratio == 1.0
                else (f"{r.ratio:.2f}" if r.ratio is not None else "")
            )
            lines.append(
                f"| {r.group} | {r.label} | {_fmt(r.median_s)} | "
                f"{_fmt(r.q1_s)}–{_fmt(r.q3_s)} | {ratio} | {r.note} |"
            )
        return "\n".join(lines) + "\n"

    def write(self, path: Path | None = None) -> Path:
        """Replace (or append) this bench's section of a results file; returns the file.

        What the section holds between ``<!-- history:NAME -->`` and
        ``<!-- /history:NAME -->`` was written by hand (what earlier runs measured,
        and why they changed). It is kept, after the new tables; the rest of the
        section is replaced.

        Args:
            path: the file (default: :func:`results_path`: ``out/bench/RESULTS.md``
                unless recording).
        """
        path = results_path() if path is None else Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        begin, end = f"<!-- bench:{self.name} -->", f"<!-- /bench:{self.name} -->"
        text = (
            path.read_text()
            if path.exists()
            else (
                "# Benchmark results\n\nWritten by `sparedof bench` "
                "(the scripts in `benchmarks/`). "
                "Medians over repeats; ratios are against the baseline row of the same group, "
                "measured in the same process.\n\n"
            )
        )
        if begin in text and end in text:
            head, rest = text.split(begin, 1)
            old, tail = rest.split(end, 1)
            text = head + f"{begin}\n{self.markdown()}{self._history(old)}{end}" + tail
        else:
            text = text.rstrip("\n") + f"\n\n{begin}\n{self.markdown()}{end}\n"
        tmp = path.with_name(f".{path.name}.tmp")
        tmp.write_text(text)
        os.replace(tmp, path)
        print(f"[{self.name}] wrote {path}", flush=True)
        return path

    def _history(self, section: str) -> str:
        """The hand-written part of an old section, markers included ("" if none)."""
        begin, end = f"<!-- history:{self.name} -->", f"<!-- /history:{self.name} -->"
        _, opened, after = section.partition(begin)
        kept, closed, _ = after.partition(end)
        return f"\n{begin}{kept}{end}\n" if opened and closed else ""


#: The installed packages whose versions change the numbers (their linear algebra, the
#: models, the solver): a re-run on another install is compared knowing them.
PACKAGES = ("numpy", "scipy", "pin", "example-robot-data", "osqp", "qpsolvers")


def package_versions() -> str:
    """``numpy 2.4.6, pin 4.1.0, ...`` for :data:`PACKAGES` (``-`` where not installed)."""
    found = []
    for name in PACKAGES:
        try:
            found.append(f"{name} {metadata.version(name)}")
        except metadata.PackageNotFoundError:
            found.append(f"{name} -")
    return ", ".join(found)


def _machine() -> str:
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    return (
        f"Machine: {platform.machine()}, {os.cpu_count()} cores, Python "
        f"{platform.python_version()}, {time.strftime('%Y-%m-%d')}, load average "
        f"{load:.1f} when written. Packages: {package_versions()}."
    )
