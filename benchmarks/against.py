"""Paired step cost against another commit, in one process.

    python -m benchmarks.against REV                 # the Panda swap-in, 21 rounds
    python -m benchmarks.against REV --rounds 5 --param urdf=ur5 --param tool_frame=tool0
    python -m benchmarks.against REV --record        # a section of benchmarks/RESULTS.md

REV's ``src/sparedof`` and ``tasks/urdf_swap.py`` are taken out of git (``git archive``)
into a temporary folder, as a package renamed ``sparedof_rev``; both trees build the
same scenario in this process and are stepped in lockstep (which of the two steps first
alternates), every ``stack.solve`` timed (``time.perf_counter``). Per round, new/old is
the ratio of the two trees' median step over two windows: the identification (the
first ``--ident-steps`` steps after the servo starts) and the steady state (from
``--settle`` s after it to the end). Reported: the median and the quartiles of the
per-round ratios, each tree's median step, and whether the two trajectories agree at
the end (if they do not, the two trees did different work and the ratio also measures
that). A change that touches the control step records this ratio before and after.
"""

from __future__ import annotations

import argparse
import importlib
import re
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

from benchmarks.stepping import HandStepped

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = "tasks/urdf_swap.py"
RENAMED = "sparedof_rev"


def extract(rev: str, dest: Path) -> Path:
    """REV's package and scenario under ``dest``, the package renamed; returns the
    scenario file. Raises SystemExit with git's message for an unknown REV."""
    archive = dest / "rev.tar"
    done = subprocess.run(
        ["git", "-C", str(ROOT), "archive", "-o", str(archive), rev, "src/sparedof", SCENARIO],
        capture_output=True,
        text=True,
    )
    if done.returncode:
        raise SystemExit(f"benchmarks.against: git archive {rev!r}: {done.stderr.strip()}")
    with tarfile.open(archive) as tar:
        tar.extractall(dest, filter="data")
    (dest / "src" / "sparedof").rename(dest / RENAMED)
    # the renamed package imports itself: every `sparedof` module reference is rewritten
    word = re.compile(r"\bsparedof(?=[.\s])")
    for path in [*(dest / RENAMED).rglob("*.py"), dest / SCENARIO]:
        path.write_text(word.sub(RENAMED, path.read_text()))
    return dest / SCENARIO


def hand_stepped(package: str, scenario: Path, params: dict[str, str]) -> HandStepped:
    """The scenario built by ``package`` (``sparedof`` or the renamed copy), stepped by hand."""
    scen: ModuleType = importlib.import_module(f"{package}.scenario")
    state: Any = importlib.import_module(f"{package}.tasks").State
    (run,) = scen.load_scenario(scenario).build(params).runs
    return HandStepped(run.simulation, state)


def one_round(
    old: HandStepped, new: HandStepped, duration: float, ident: int, settle: float
) -> dict:
    """Step both to ``duration`` s after the servo starts; the round's figures."""
    steps = int((old.start + duration) / old.dt)
    times = np.zeros((2, steps))
    for i in range(steps):
        order = (0, 1) if i % 2 == 0 else (1, 0)
        for j in order:
            times[j, i] = (old, new)[j].step()
    first = int(old.start / old.dt)
    windows = {"identification": slice(first, first + ident)}
    windows["steady"] = slice(first + int(settle / old.dt), steps)
    out: dict[str, Any] = {"same": bool(np.allclose(old.q, new.q, atol=1e-9))}
    for name, w in windows.items():
        a, b = float(np.median(times[0, w])), float(np.median(times[1, w]))
        out[name] = (a, b, b / a)
    return out


def parse(argv: list[str] | None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("rev", help="the commit to compare the working tree with (e.g. HEAD~1)")
    ap.add_argument("--rounds", type=int, default=21, help="paired rounds (default 21)")
    ap.add_argument("--duration", type=float, default=8.0, help="s after the servo starts")
    ap.add_argument("--ident-steps", type=int, default=60, help="steps of the first window")
    ap.add_argument("--settle", type=float, default=6.0, help="s before the steady window")
    ap.add_argument("--param", action="append", default=[], help="scenario parameter k=v")
    ap.add_argument("--record", action="store_true", help="write benchmarks/RESULTS.md")
    args = ap.parse_args(argv)
    if args.rounds < 1 or not args.settle < args.duration:
        ap.error("--rounds must be >= 1 and --settle below --duration")
    bad = [p for p in args.param if "=" not in p]
    if bad:
        ap.error(f"--param takes k=v, got {bad}")
    return args


def main(argv: list[str] | None = None) -> list[dict]:
    """Run the comparison (module doc); returns the rounds' figures."""
    import os

    from benchmarks.harness import Bench

    args = parse(argv)
    if args.record:
        os.environ["SPAREDOF_BENCH_RECORD"] = "1"
    params = dict(p.split("=", 1) for p in args.param)
    rounds = []
    with tempfile.TemporaryDirectory() as tmp:
        scenario = extract(args.rev, Path(tmp))
        sys.path.insert(0, tmp)
        try:
            for r in range(args.rounds):
                old = hand_stepped(RENAMED, scenario, params)
                new = hand_stepped("sparedof", ROOT / SCENARIO, params)
                res = one_round(old, new, args.duration, args.ident_steps, args.settle)
                rounds.append(res)
                cells = ", ".join(f"{k} {v[2]:.3f}" for k, v in res.items() if k != "same")
                print(f"round {r}: new/old {cells}; same trajectory: {res['same']}", flush=True)
        finally:
            sys.path.remove(tmp)
            for name in [m for m in sys.modules if m.split(".")[0] == RENAMED]:
                del sys.modules[name]
    bench = Bench("against", f"Paired step cost: the working tree against {args.rev}")
    bench.notes = (__doc__ or "").split("\n\n", 2)[2].strip()
    for window in ("identification", "steady"):
        ratios = np.array([r[window][2] for r in rounds])
        q1, med, q3 = np.percentile(ratios, [25, 50, 75])
        note = f"new/old per round: median {med:.3f} (IQR {q1:.3f}–{q3:.3f}), {len(rounds)} rounds"
        old_s = float(np.median([r[window][0] for r in rounds]))
        new_s = float(np.median([r[window][1] for r in rounds]))
        bench.add(f"{args.rev}", old_s, group=window, baseline=True)
        bench.add("working tree", new_s, group=window, note=note)
    same = sum(r["same"] for r in rounds)
    print(f"same trajectory in {same} of {len(rounds)} rounds")
    print(f"wrote {bench.write()}")
    return rounds


if __name__ == "__main__":
    main()
