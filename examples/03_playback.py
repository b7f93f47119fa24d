"""Play a saved run back in meshcat: a standalone page, and the live player on localhost.

    python examples/03_playback.py [RUN.npz]       # default: record a short paper run first

Without a run file it simulates the paper's case 2 (see example 01), saves it with
``Log.save`` and plays that file. It writes ``playback.html`` (one offline page you
can send to a colleague: play/pause, a time slider, the detection marked on it) and
serves the same page on 127.0.0.1 for ``SPAREDOF_EXAMPLE_SERVE_S`` seconds (default
30), then stops the server and exits by itself (``sparedof play RUN.npz`` serves
until Ctrl-C).
"""

import os
import sys
import tempfile
import time
from pathlib import Path

import sparedof as sd

out = Path(os.environ.get("SPAREDOF_EXAMPLE_OUT", tempfile.mkdtemp(prefix="sparedof-")))
serve_s = float(os.environ.get("SPAREDOF_EXAMPLE_SERVE_S", "30"))  # s

if len(sys.argv) > 1:
    run_file = Path(sys.argv[1])
else:  # record one: the paper's case 2, shortened
    duration = os.environ.get("SPAREDOF_EXAMPLE_DURATION", "15")
    paper = sd.load_scenario(sd.scenario.find_task_file("paper_4dof.py"))
    (run,) = paper.build({"case": "2", "duration": duration}).runs
    run_file = run.execute(progress=False).save(out / "case2.npz")  # atomic .npz + JSON

log = sd.Log.load(run_file)
print(f"{run_file}: {len(log)} steps, {log.t[-1]:.1f} s, joints {log.joint_names}")
for d in log.detections:
    print(f"  {d.task} {d.kind} at {d.t:.2f} s ({d.directions.shape[1]} direction(s))")

page = sd.viz.write_html(log, out / "playback.html")  # plays offline, fetches nothing
print(f"wrote {page} ({page.stat().st_size / 1e6:.1f} MB): open it in a browser")

server = sd.viz.play(log, block=False)  # the same page, served on 127.0.0.1
print(f"serving it for {serve_s:g} s, then closing")
try:
    time.sleep(serve_s)
finally:
    server.close()  # nothing outlives the example
print("server closed")
