"""The playback page's own parts: the player bar, the legend, the image-plane inset.

The page is meshcat's viewer (inlined) with, over it:

- a bar at the bottom: play/pause, a time slider with the run's detection and
  release events marked on it (a click seeks there), the current run time;
- a banner announcing each event when playback reaches it;
- a legend (top left) of what the scene actually draws, with the redundancy held
  at the current time and toggles for the ghosts and the cameras;
- the cameras' image planes (bottom right), zoomed to the trails, drawn up to
  the current time with a cursor on each feature and target.

The behaviour is in ``page.js`` and the look in ``page.css`` next to this module.
"""

from __future__ import annotations

import html
from importlib import resources
from typing import Any

import numpy as np

from sparedof.viz import scene

__all__ = ["INSET_JSON_ID", "inset_data", "overlay", "script", "style"]

INSET_JSON_ID = "sparedof-inset"
"""``id`` of the JSON block holding the image-plane trails (absent: no inset)."""


def _css_color(color: int) -> str:
    return f"#{color:06x}"


def script() -> str:
    """The player's JavaScript (runs after meshcat's viewer is built)."""
    return resources.files("sparedof.viz").joinpath("page.js").read_text(encoding="utf-8")


def style() -> str:
    """The player's CSS."""
    return resources.files("sparedof.viz").joinpath("page.css").read_text(encoding="utf-8")


def inset_data(log: Any, steps: np.ndarray) -> dict[str, Any] | None:
    """The image-plane trails at the page's frames, or None if the log has none.

    Returns:
        ``task``, ``cameras`` (name, width, height in px), ``points`` per camera,
        ``t`` (F,) s, ``x`` and ``xd`` (F, m) px rounded to 0.01 (None where not
        finite), ``detect_frame`` (the frame of the first detection, or None), and
        the colours of features and targets.
    """
    from sparedof.errors import LogFormatError, NameNotFound
    from sparedof.plots.image_plane import camera_boxes, servo_task

    try:
        task = servo_task(log)
        boxes = camera_boxes(log, None)
    except (NameNotFound, LogFormatError):
        return None
    x = np.asarray(log.tasks[task]["x"], dtype=float)[steps]
    xd = np.asarray(log.tasks[task]["x_d"], dtype=float)[steps]
    if x.shape != xd.shape or x.shape[1] % (2 * len(boxes)):
        return None
    first = [d.step for d in log.detections if d.task == task and d.kind == "detect"][:1]
    detect_frame = int(np.searchsorted(steps, first[0])) if first else None
    if detect_frame is not None and detect_frame >= len(steps):
        detect_frame = None

    def rows(a: np.ndarray) -> list[list[float | None]]:
        r = np.round(a, 2)
        return [[float(v) if np.isfinite(v) else None for v in row] for row in r]

    return {
        "task": task,
        "cameras": boxes,
        "points": x.shape[1] // (2 * len(boxes)),
        "t": [round(float(v), 4) for v in np.asarray(log.t, dtype=float)[steps]],
        "x": rows(x),
        "xd": rows(xd),
        "detect_frame": detect_frame,
        "feature_colors": [_css_color(c) for c in scene.FEATURE_COLORS],
        "target_colors": [_css_color(c) for c in scene.TARGET_COLORS],
    }


def _swatch(color: int, round_: bool = True, opacity: float = 1.0) -> str:
    cls = "sw round" if round_ else "sw"
    return f'<span class="{cls}" style="background:{_css_color(color)};opacity:{opacity}"></span>'


def _legend(playback: Any) -> str:
    rows = ['<div class="row"><b>robot</b>: the run, as recorded</div>']
    k = playback.ghost_directions
    if k:
        ghosts = "".join(
            _swatch(scene.GHOST_COLORS[d], False, 0.6) + (f"{d + 1} " if k > 1 else "")
            for d in range(k)
        )
        what = "direction" if k == 1 else f"directions 1 to {k}"
        # one pair of faint ghosts leaves the robot visible; more would bury it: off at first
        checked = " checked" if k == 1 else ""
        rows.append(
            f'<div class="row"><label><input type="checkbox"{checked} data-sparedof-group='
            f'"{scene.GHOST_PATH}"> {ghosts}ghosts</label>: the robot at q ± '
            f"{scene.GHOST_ANGLE} rad along the detected redundant {what}</div>"
        )
    drawn = set(playback.drawn)
    if "features" in drawn:
        rows.append(
            '<div class="row">'
            + "".join(_swatch(c) for c in scene.FEATURE_COLORS[:2])
            + "feature points "
            + "".join(_swatch(c, opacity=0.6) for c in scene.TARGET_COLORS[:2])
            + ("their targets" if "targets" in drawn else "")
            + "</div>"
        )
    if "path" in drawn:
        rows.append(f'<div class="row">{_swatch(scene.PATH_COLOR, False)}target path</div>')
    if "cameras" in drawn:
        rows.append(
            '<div class="row"><label><input type="checkbox" checked data-sparedof-group='
            f'"{scene.CAMERA_PATH}"> cameras</label> (frustum and name)</div>'
        )
    rows.append('<div id="sparedof-status"></div>')
    return '<div id="sparedof-legend">' + "".join(rows) + "</div>\n"


def overlay(playback: Any, has_inset: bool) -> str:
    """The HTML over the 3-D view: legend, banner, player bar and (optionally) the inset."""
    bar = (
        '<div id="sparedof-bar">'
        '<button id="sparedof-play" type="button" aria-pressed="false">\u25b6 play</button>'
        '<div id="sparedof-track"><div id="sparedof-marks"></div>'
        '<input id="sparedof-slider" type="range" min="0" max="1" step="0.001" value="0" '
        'aria-label="run time, s"></div>'
        '<span id="sparedof-time">t = 0.00 s</span></div>\n'
    )
    out = _legend(playback) + '<div id="sparedof-banner" role="status"></div>\n' + bar
    if has_inset:
        key = "solid: feature trail, dashed: its target; dot: feature now, square: target now" + (
            "; \u00d7: redundancy found" if playback.events else ""
        )
        out += (
            '<div id="sparedof-planes"><canvas id="sparedof-planes-canvas" '
            'aria-label="what the cameras see"></canvas>'
            f'<div class="key">{html.escape(key)}</div></div>\n'
        )
    return out
