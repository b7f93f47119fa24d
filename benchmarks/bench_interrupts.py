"""Kills and Ctrl-Cs of ``sparedof paper --out D`` into a folder that holds a complete run.

    python -m benchmarks.bench_interrupts                # 20 kills + 10 Ctrl-Cs (~5 min)
    python -m benchmarks.bench_interrupts --kills 3 --ints 2

A first run fills D. Then each interrupted run is stopped at a random moment (uniform
over the first run's wall time, so every phase is hit: imports, simulations, logs,
summary, figures, page) with SIGKILL or SIGINT. After each one, every file in D must
be a complete version (a log that ``Log.load`` reads, strict JSON, a PNG that decodes
and ends with its IEND chunk, a page that holds its playback data and ends with
``</html>``): the old one or a new one, never a part. After a Ctrl-C no temporary file
may remain; after a kill one may (the writer had no chance), and the next run into the
folder must remove it. A last full run must leave D complete and without temporary
files. Prints the tally; exits 1 on any violation. Nothing is written to RESULTS.md.

:func:`complete`, :func:`temporaries` and :func:`start` are also used by
tests/test_interrupts.py.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TEMP_MARKERS = (".sparedof-tmp", ".tmp")
PNG_END = b"IEND\xaeB`\x82"


def temporaries(folder: Path) -> list[Path]:
    """Temporary files of any writer (this one's and the old mkstemp ones) in ``folder``."""
    return sorted(p for p in folder.iterdir() if p.name.startswith(".") and
                  p.name.endswith(TEMP_MARKERS))  # fmt: skip


def complete(path: Path) -> str | None:
    """None if ``path`` is a complete file of its kind, else what is wrong with it."""
    try:
        if path.suffix == ".npz":
            from sparedof.log import Log

            Log.load(path)
        elif path.suffix == ".json":
            if not isinstance(json.loads(path.read_text()), dict):
                return "not a JSON object"
        elif path.suffix == ".png":
            from PIL import Image

            if not path.read_bytes().endswith(PNG_END):
                return "no IEND chunk at the end"
            with Image.open(path) as img:
                img.load()
        elif path.suffix == ".html":
            from sparedof.viz import read_page_data

            text = path.read_text()
            if not text.rstrip().endswith("</html>"):
                return "does not end with </html>"
            read_page_data(text)
    except Exception as exc:  # any failure to read it is the finding
        return f"{type(exc).__name__}: {exc}"
    return None


def digest(folder: Path) -> dict[str, str]:
    """sha256 of each file in ``folder`` that is not a temporary."""
    temps = set(temporaries(folder))
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.iterdir()) if p.is_file() and p not in temps}  # fmt: skip


def command(out: Path, argv: list[str]) -> list[str]:
    """The command line of one run into ``out`` (``sparedof paper`` by default)."""
    return [sys.executable, "-m", "sparedof.cli", *argv, "--out", str(out), "--quiet"]


def environment() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT / "src"), env.get("PYTHONPATH", "")])
    return env


def _default_sigint() -> None:
    # a shell without job control starts background jobs with SIGINT ignored, and Python
    # then keeps ignoring it: give the run the default, so Ctrl-C reaches it
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def start(out: Path, argv: list[str]) -> subprocess.Popen[bytes]:
    """Start one run into ``out`` in its own session, silent, with Ctrl-C delivered."""
    return subprocess.Popen(command(out, argv), env=environment(), stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True,
                            preexec_fn=_default_sigint)  # fmt: skip


def check(out: Path, expected: set[str], after_ctrl_c: bool) -> list[str]:
    """What is wrong in ``out`` after a run (empty: nothing)."""
    problems = []
    names = {p.name for p in out.iterdir() if p not in set(temporaries(out))}
    if names != expected:
        problems.append(f"files {sorted(names ^ expected)} appeared or disappeared")
    for name in sorted(names):
        why = complete(out / name)
        if why is not None:
            problems.append(f"{name}: {why}")
    if after_ctrl_c and temporaries(out):
        problems.append(f"temporaries left after Ctrl-C: {[p.name for p in temporaries(out)]}")
    return problems


def campaign(out: Path, kills: int, ints: int, argv: list[str], seed: int = 0) -> int:
    """Run the campaign described in the module docstring; returns the number of violations."""
    rng = random.Random(seed)
    env = environment()
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    subprocess.run(command(out, argv), env=env, check=True)
    full = time.perf_counter() - t0
    expected = set(digest(out))
    old = digest(out)
    print(f"first run: {full:.1f} s, {len(expected)} files: {sorted(expected)}")
    signals = [signal.SIGKILL] * kills + [signal.SIGINT] * ints
    rng.shuffle(signals)
    violations = replaced = temps_after_kill = 0
    for i, sig in enumerate(signals):
        delay = rng.uniform(0.0, full)
        proc = start(out, argv)
        time.sleep(delay)
        proc.send_signal(sig)
        status = proc.wait()
        problems = check(out, expected, after_ctrl_c=sig == signal.SIGINT)
        now = digest(out)
        replaced += sum(now[k] != old.get(k) for k in now)
        old = now
        temps = temporaries(out)
        temps_after_kill += bool(temps) and sig == signal.SIGKILL
        name = "kill" if sig == signal.SIGKILL else "Ctrl-C"
        verdict = "ok" if not problems else "; ".join(problems)
        print(
            f"{i + 1:2d} {name:6s} at {delay:5.2f} s: exit {status}, {len(temps)} temp, {verdict}"
        )
        violations += len(problems)
    subprocess.run(command(out, argv), env=env, check=True)
    problems = check(out, expected, after_ctrl_c=True)
    print(f"last full run: {problems or 'ok'}")
    print(f"{len(signals)} interruptions ({kills} kills, {ints} Ctrl-Cs): {violations} violations; "
          f"{replaced} file versions replaced by newer complete ones; {temps_after_kill} kills "
          f"left a temporary (removed by the next run: {not temporaries(out)})")  # fmt: skip
    return violations + len(problems)


def main(args: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--kills", type=int, default=20)
    parser.add_argument("--ints", type=int, default=10)
    parser.add_argument("--out", default="out/bench/interrupts")
    parser.add_argument("--seed", type=int, default=0)
    ns = parser.parse_args(args)
    bad = campaign(Path(ns.out), ns.kills, ns.ints, ["paper"], seed=ns.seed)
    return 1 if bad else 0


if __name__ == "__main__":
    raise SystemExit(main())
