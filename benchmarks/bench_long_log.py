"""Long runs in bounded memory: the log recorder over 10^7 steps, and a simulation
whose log is spooled to disk.

    python -m benchmarks.bench_long_log              # about 4 minutes
    python -m benchmarks.bench_long_log --steps 1e6  # quicker

Rows printed (nothing is written to RESULTS.md):

- ``LogRecorder`` alone, the paper arm's row (t, q, command and the servo's and the
  posture's quantities: 544 B a step), ``--steps`` records: peak resident memory
  (``ru_maxrss``) and anonymous memory at the end (``RssAnon``, what the process
  itself holds: spooled chunks are file pages the kernel may drop), the spool's size
  on disk, µs per record;
- the paper's case 2 simulated for ``--sim-steps`` steps with a 4 MB in-memory budget
  (so its log is spooled), the same figures;
- ``sparedof run tasks/paper_4dof.py --param duration=1e9``: refused at the first step,
  how long that takes and the message.
"""

from __future__ import annotations

import argparse
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def _rss_anon_mb() -> float:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("RssAnon:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def _peak_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def recorder(steps: int) -> None:
    from sparedof.log import LogRecorder

    servo = {"x": np.zeros(8), "x_d": np.zeros(8), "error": np.zeros(8), "sigma": np.zeros(4),
             "d": np.zeros(4), "points_world": np.zeros((4, 3)),
             "targets_world": np.zeros((4, 3)), "rank": np.zeros(())}  # fmt: skip
    row = {"servo": servo, "posture": {"error": np.zeros(1), "x": np.zeros(1)}}
    q = np.zeros(4)
    with tempfile.TemporaryDirectory() as spool:
        before = _rss_anon_mb()
        rec = LogRecorder(4, steps, spool_dir=spool)
        t0 = time.perf_counter()
        for k in range(steps):
            rec.record(k * 0.033, q, q, row)
        per = (time.perf_counter() - t0) / steps * 1e6
        disk = sum(p.stat().st_size for p in Path(spool).rglob("*") if p.is_file())
        log = rec.finish()
        print(f"recorder, {steps:.0e} steps: spooled {rec.spooled}, {disk / 1e9:.2f} GB on disk, "
              f"{per:.1f} us/record, RssAnon {before:.0f} -> {_rss_anon_mb():.0f} MB, "
              f"peak RSS {_peak_mb():.0f} MB; log of {len(log)} rows")  # fmt: skip


def simulation(steps: int) -> None:
    import sparedof.log as logmod
    from sparedof.scenario import load_scenario

    logmod.DEFAULT_MEMORY_BYTES = 4 << 20
    sf = load_scenario(ROOT / "tasks" / "paper_4dof.py")
    dt = 0.033
    run = sf.build({"case": "2", "duration": steps * dt}).runs[0]
    before = _rss_anon_mb()
    t0 = time.perf_counter()
    log = run.execute(progress=False)
    wall = time.perf_counter() - t0
    print(f"paper case 2, {len(log)} steps ({wall:.0f} s): RssAnon {before:.0f} -> "
          f"{_rss_anon_mb():.0f} MB, peak RSS {_peak_mb():.0f} MB; log arrays are "
          f"{type(log.q).__name__}")  # fmt: skip


def refused() -> None:
    cmd = [sys.executable, "-m", "sparedof.cli", "run", str(ROOT / "tasks" / "paper_4dof.py"),
           "--param", "case=2", "--param", "duration=1e9", "--quiet"]  # fmt: skip
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    print(f"duration=1e9: exit {proc.returncode} after {wall:.1f} s: {proc.stderr.strip()}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=float, default=1e7)
    parser.add_argument("--sim-steps", type=float, default=3e4)
    ns = parser.parse_args()
    refused()
    recorder(int(ns.steps))
    simulation(int(ns.sim_steps))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
