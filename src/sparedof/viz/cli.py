"""``sparedof play RUN [--html out.html] [--speed x]``: play a saved run back."""

from __future__ import annotations

import argparse
import contextlib
from pathlib import Path
from typing import Any


def play_command(args: argparse.Namespace, status: Any = None) -> int:
    """Serve a saved run on 127.0.0.1 until Ctrl-C, or write it as a standalone page.

    Args:
        args: ``run`` (a saved ``.npz`` Log), ``html`` (None: serve; else the page to
            write), ``speed`` (playback speed factor), and optionally ``fps``.
        status: shows the phase while the page is built (anything with a
            ``phase(label)`` context manager, e.g. ``sparedof.pipeline.Status``).

    Returns:
        the exit status (0).
    """
    from sparedof.atomic import check_output_file
    from sparedof.checks import positive
    from sparedof.log import Log
    from sparedof.viz import playback

    speed = positive("--speed", getattr(args, "speed", 1.0))
    fps = getattr(args, "fps", None)
    fps = playback.DEFAULT_FPS if fps is None else positive("--fps", fps)
    if args.html:
        check_output_file(args.html, what="--html page")
    log = Log.load(args.run)
    phase = status.phase if status is not None else (lambda label: contextlib.nullcontext())
    with phase(f"building the playback page of {Path(args.run).name}"):
        html = playback.render(log, fps=fps, speed=speed)
    if args.html:
        out = playback.save_page(html, args.html)
        size = Path(out).stat().st_size
        print(f"sparedof: wrote {out} ({size / 1e6:.1f} MB, {len(log.frame_indices(fps))} frames)")
        return 0
    playback.serve(html, block=True)
    return 0
