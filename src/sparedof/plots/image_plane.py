"""What the robot sees: each camera's image plane, features, targets and their trails.

One panel per camera, in pixels (u right, v down, the image rectangle drawn):
each feature point's trail (solid), its target's trail (dashed, same colour),
the start (hollow circle) and end (filled circle) of each, and a cross on the
feature trail where the task first detected a redundancy.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from sparedof.atomic import atomic_open
from sparedof.errors import LogFormatError, NameNotFound

__all__ = ["image_plane_figure", "image_plane_png", "servo_task"]

_COLORS = ("tab:blue", "tab:green", "tab:purple", "tab:cyan", "tab:olive", "tab:brown")


def servo_task(log: Any, task: str | None = None) -> str:
    """The task whose image features to draw: ``task``, else the first with ``x`` and ``x_d``.

    Raises:
        NameNotFound: ``task`` is not in the log, or no task recorded ``x`` and ``x_d``.
    """
    candidates = [n for n, q in log.tasks.items() if "x" in q and "x_d" in q]
    if task is None:
        if not candidates:
            raise NameNotFound("(a task with 'x' and 'x_d')", sorted(log.tasks), "this log's tasks")
        return candidates[0]
    if task not in candidates:
        raise NameNotFound(task, candidates, "this log's visual-servo tasks")
    return task


def _camera_boxes(log: Any, cameras: Sequence[Mapping[str, Any]] | None) -> list[dict[str, Any]]:
    descs = list(cameras if cameras is not None else log.meta.get("cameras") or [])
    if not descs:
        raise LogFormatError(
            "the image-plane figure needs the cameras (log.meta['cameras'], a list of "
            "PinholeCamera.describe() dicts, or cameras=...)"
        )
    return [
        {
            "name": str(d.get("name", f"camera {i + 1}")),
            "width": float(d.get("width", 640)),
            "height": float(d.get("height", 480)),
        }
        for i, d in enumerate(descs)
    ]


def image_plane_figure(
    log: Any,
    task: str | None = None,
    cameras: Sequence[Mapping[str, Any]] | None = None,
    size: tuple[float, float] | None = None,
) -> Any:
    """The image planes of a run as a matplotlib ``Figure`` (Agg canvas).

    Args:
        log: the run; its task records ``x`` and ``x_d`` (K, m) in px, camera-major,
            then point, then (u, v).
        task: the visual-servo task (default: the first that recorded ``x``, ``x_d``).
        cameras: camera descriptions (default ``log.meta["cameras"]``): name, width, height.
        size: figure size, inches.

    Raises:
        NameNotFound, LogFormatError: no such task, no cameras, or ``x`` of a size
            that is not 2 × cameras × points.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    name = servo_task(log, task)
    x = np.asarray(log.tasks[name]["x"], dtype=float)
    xd = np.asarray(log.tasks[name]["x_d"], dtype=float)
    boxes = _camera_boxes(log, cameras)
    c = len(boxes)
    m = x.shape[1]
    if x.shape != xd.shape or m % (2 * c):
        raise LogFormatError(
            f"task {name!r}: x {x.shape} and x_d {xd.shape} must be (K, 2 × {c} cameras × P)"
        )
    p = m // (2 * c)
    # the first detection only: later re-detections (after a release) would clutter
    det_steps = [d.step for d in log.detections if d.task == name and d.kind == "detect"][:1]

    fig = Figure(figsize=size or (5.2 * c, 4.4), dpi=110, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, c, squeeze=False)[0]
    for ci, (ax, box) in enumerate(zip(axes, boxes, strict=True)):
        w, h = box["width"], box["height"]
        ax.plot([0, w, w, 0, 0], [0, 0, h, h, 0], color="0.3", lw=1.0)
        for pi in range(p):
            col = _COLORS[pi % len(_COLORS)]
            k = 2 * (ci * p + pi)
            u, v = x[:, k], x[:, k + 1]
            ud, vd = xd[:, k], xd[:, k + 1]
            ax.plot(u, v, color=col, lw=1.2, label=f"feature {pi + 1}", gid=f"feature-{ci}-{pi}")
            ax.plot(ud, vd, color=col, lw=1.0, ls="--", alpha=0.8, label=f"target {pi + 1}",
                    gid=f"target-{ci}-{pi}")  # fmt: skip
            ax.plot(u[0], v[0], "o", mfc="none", color=col, ms=6)
            ax.plot(u[-1], v[-1], "o", color=col, ms=6)
            ax.plot(ud[-1], vd[-1], "s", mfc="none", color=col, ms=7)
            for s in det_steps:
                if 0 <= s < len(u):
                    ax.plot(u[s], v[s], "x", color="k", ms=8, mew=1.5)
        ax.set_xlim(-0.05 * w, 1.05 * w)
        ax.set_ylim(1.05 * h, -0.05 * h)  # v grows downwards, as in the image
        ax.set_aspect("equal")
        ax.set_title(box["name"])
        ax.set_xlabel("u (px)")
        ax.set_ylabel("v (px)")
    axes[0].legend(loc="upper left", fontsize=7, ncol=2)
    span = f"{float(log.t[0]):.1f} to {float(log.t[-1]):.1f} s" if len(log) else "empty run"
    fig.suptitle(f"What the robot sees ({name}, {span}); x: redundancy first detected", fontsize=10)
    return fig


def image_plane_png(
    log: Any,
    path: str | os.PathLike[str],
    task: str | None = None,
    cameras: Sequence[Mapping[str, Any]] | None = None,
) -> Path:
    """Write :func:`image_plane_figure` as a PNG file. Returns the path written."""
    fig = image_plane_figure(log, task, cameras)
    out = Path(path)
    with atomic_open(out, "wb") as fh:
        fig.savefig(fh, format="png")
    return out
