"""What the robot sees: each camera's image plane, features, targets and their trails.

One panel per camera, in pixels (u right, v down), zoomed to the trails (the
image's edge drawn where it is in view): each feature point's trail (solid,
coloured), its target's trail (dashed, dark), the start (hollow circle) and end
(filled circle) of each feature, and a cross on the feature trail where the task
first detected a redundancy.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from sparedof.errors import LogFormatError, NameNotFound

__all__ = ["camera_boxes", "image_plane_figure", "image_plane_png", "servo_task"]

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


def camera_boxes(log: Any, cameras: Sequence[Mapping[str, Any]] | None) -> list[dict[str, Any]]:
    """Name, width and height (px) of each camera (``cameras``, else ``log.meta["cameras"]``).

    Raises:
        LogFormatError: no camera descriptions.
    """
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
    from sparedof.plots import style

    name = servo_task(log, task)
    x = np.asarray(log.tasks[name]["x"], dtype=float)
    xd = np.asarray(log.tasks[name]["x_d"], dtype=float)
    boxes = camera_boxes(log, cameras)
    c = len(boxes)
    m = x.shape[1]
    if x.shape != xd.shape or m % (2 * c):
        raise LogFormatError(
            f"task {name!r}: x {x.shape} and x_d {xd.shape} must be (K, 2 × {c} cameras × P)"
        )
    p = m // (2 * c)
    # the first detection only: later re-detections (after a release) would clutter
    det_steps = [d.step for d in log.detections if d.task == name and d.kind == "detect"][:1]
    with style.context():
        fig, axes = style.figure(
            1, c, size=size or (3.6 * c, 3.6), margins=(0.1, 0.98, 0.22, 0.92), space=(0.3, 0.3)
        )
        for ci, (ax, box) in enumerate(zip(axes[0], boxes, strict=True)):
            _panel(ax, box, x, xd, ci, p, det_steps)
        axes[0, 0].legend(
            handles=_legend_handles(), loc="lower center", bbox_to_anchor=(0.5, 0.0),
            bbox_transform=fig.transFigure, ncol=5, fontsize=7.5,
        )  # fmt: skip
    return fig


def _legend_handles() -> list[Any]:
    from matplotlib.lines import Line2D

    return [
        Line2D([], [], color="0.2", lw=1.6, label="feature trail"),
        Line2D([], [], color="0.2", lw=1.2, ls=(0, (4, 2.5)), label="its target"),
        Line2D([], [], color="0.2", marker="o", ls="none", mfc="none", label="start"),
        Line2D([], [], color="0.2", marker="o", ls="none", label="end"),
        Line2D([], [], color="k", marker="x", ls="none", label="redundancy found"),
    ]


def _panel(
    ax: Any,
    box: Mapping[str, Any],
    x: np.ndarray,
    xd: np.ndarray,
    ci: int,
    p: int,
    det_steps: Sequence[int],
) -> None:
    """One camera: its trails zoomed to their extent (the image's edge drawn if in view)."""
    w, h = box["width"], box["height"]
    ax.plot([0, w, w, 0, 0], [0, 0, h, h, 0], color="0.6", lw=0.8)
    cols = [2 * (ci * p + pi) for pi in range(p)]
    us = np.concatenate([x[:, cols], xd[:, cols]], axis=1)
    vs = np.concatenate([x[:, [k + 1 for k in cols]], xd[:, [k + 1 for k in cols]]], axis=1)
    for pi, k in enumerate(cols):
        col = _COLORS[pi % len(_COLORS)]
        u, v, ud, vd = x[:, k], x[:, k + 1], xd[:, k], xd[:, k + 1]
        ax.plot(u, v, color=col, lw=1.6, label=f"feature {pi + 1}", gid=f"feature-{ci}-{pi}")
        ax.plot(ud, vd, color="0.15", lw=1.0, ls=(0, (4, 2.5)), label=f"target {pi + 1}",
                gid=f"target-{ci}-{pi}")  # fmt: skip
        ax.plot(u[0], v[0], "o", mfc="none", color=col, ms=6)
        ax.plot(u[-1], v[-1], "o", color=col, ms=6)
        for s in det_steps:
            if 0 <= s < len(u):
                ax.plot(u[s], v[s], "x", color="k", ms=8, mew=1.5)
    finite_u, finite_v = us[np.isfinite(us)], vs[np.isfinite(vs)]
    if finite_u.size and finite_v.size:
        pad = 0.08 * max(np.ptp(finite_u), np.ptp(finite_v), 20.0)
        ax.set_xlim(finite_u.min() - pad, finite_u.max() + pad)
        ax.set_ylim(finite_v.max() + pad, finite_v.min() - pad)  # v grows downwards
    else:
        ax.set_xlim(-0.05 * w, 1.05 * w)
        ax.set_ylim(1.05 * h, -0.05 * h)
    ax.set_aspect("equal", adjustable="box")
    ax.set_title(box["name"])
    ax.set_xlabel("u (px)")
    ax.set_ylabel("v (px)")


def image_plane_png(
    log: Any,
    path: str | os.PathLike[str],
    task: str | None = None,
    cameras: Sequence[Mapping[str, Any]] | None = None,
    formats: Sequence[str] = ("png",),
) -> Path:
    """Write :func:`image_plane_figure` (PNG by default; ``formats`` for PDF, SVG too).

    Returns:
        the first file written (``path`` with the first format's suffix).
    """
    from sparedof.plots import style

    return style.save(image_plane_figure(log, task, cameras), Path(path), formats)[0]
