"""The paper's figures from two run logs (``case1``, ``case2``), as PNG files.

- ``fig2.png``: image error of camera 1, feature 1, u coordinate (x₁ − x₁d), px,
  over time, both cases (the paper's Fig. 2);
- ``fig3.png``: θ₃ over time, both cases, −π/3 marked and the detection times
  drawn (the paper's Fig. 3);
- ``detection.png``: what the detector saw: the information pivots 1/d_j of the UD
  covariance and the singular values of Ĵ over time, per case, detection times drawn.

matplotlib is imported inside the functions, with the Agg canvas (no display, no
change of the global backend).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from sparedof.atomic import atomic_open
from sparedof.log import Log

__all__ = ["detection_figure", "fig2", "fig3", "paper_figures"]

_COLORS = {"case1": "tab:blue", "case2": "tab:red"}
_TASK = "servo"


def _figure(
    rows: int = 1, cols: int = 1, size: tuple[float, float] = (7.0, 3.6), sharey: Any = False
) -> Any:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, dpi=120, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(rows, cols, squeeze=False, sharey=sharey)
    return fig, axes


def _label(name: str, log: Log) -> str:
    spec = log.meta.get("report") or {}
    return str(spec.get("description") or name)


def _color(name: str, i: int) -> str:
    return _COLORS.get(name, f"C{i}")


def _detect_times(log: Log, task: str) -> list[float]:
    return [d.t for d in log.detections_of(task) if d.kind == "detect"]


def _draw_detections(ax: Any, log: Log, task: str, color: str, label: bool = True) -> None:
    for i, t in enumerate(_detect_times(log, task)):
        ax.axvline(
            t,
            color=color,
            linestyle=":",
            linewidth=1.2,
            label=f"redundancy found ({t:.2f} s)" if label and i == 0 else None,
        )


def _primary(log: Log) -> str:
    spec = log.meta.get("report") or {}
    return str(spec.get("primary") or (next(iter(log.tasks)) if log.tasks else _TASK))


def fig2(logs: Mapping[str, Log], path: Path, feature: int = 0) -> Path:
    """Image error x₁ − x₁d (camera 1, point 1, u), px, over time, one line per run."""
    fig, axes = _figure()
    ax = axes[0, 0]
    for i, (name, log) in enumerate(logs.items()):
        data = log.task(_primary(log))
        if "x" in data and "x_d" in data:
            err = data["x"][:, feature] - data["x_d"][:, feature]
        else:
            err = -data["error"][:, feature]
        after = log.t >= 1.0
        rms = float(np.sqrt(np.mean(err[after] ** 2))) if after.any() else float("nan")
        # the cases overlap when the spared direction costs the servo nothing: draw
        # the first wide and pale, the others thin and dashed on top
        style = {"linewidth": 3.0, "alpha": 0.45} if i == 0 else {"linewidth": 1.0, "ls": "--"}
        ax.plot(
            log.t,
            err,
            color=_color(name, i),
            label=f"{_label(name, log)}; RMS of x₁ − x₁d after 1 s {rms:.2f} px",
            **style,
        )
    ax.axhline(0.0, color="0.6", linewidth=0.6)
    ax.set_xlabel("time t (s)")
    ax.set_ylabel("x₁ − x₁d (px)")
    ax.set_title("Fig. 2: image error, camera 1, feature 1, u coordinate")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper right", fontsize=8)
    return _save(fig, path)


def fig3(
    logs: Mapping[str, Log], path: Path, joint: str = "joint3", goal: float = -math.pi / 3
) -> Path:
    """θ₃ over time, one line per run, the goal −π/3 and detection times marked."""
    fig, axes = _figure()
    ax = axes[0, 0]
    for i, (name, log) in enumerate(logs.items()):
        j = log.joint_names.index(joint) if joint in log.joint_names else 2
        color = _color(name, i)
        ax.plot(log.t, log.q[:, j], color=color, linewidth=1.2, label=_label(name, log))
        _draw_detections(ax, log, _primary(log), color)
    ax.axhline(goal, color="k", linestyle="--", linewidth=0.9, label="goal θ₃ = −π/3")
    ax.set_xlabel("time t (s)")
    ax.set_ylabel("θ₃ (rad)")
    ax.set_title("Fig. 3: joint 3 displacement θ₃")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    return _save(fig, path)


def detection_figure(logs: Mapping[str, Log], path: Path) -> Path:
    """Per run: the pivots 1/d_j (top) and the singular values of Ĵ (bottom), over time."""
    names = list(logs)
    fig, axes = _figure(2, len(names), size=(5.0 * len(names), 6.0), sharey="row")
    floor = 1e-2  # px/rad: a truncated (zero) singular value is drawn here
    for c, name in enumerate(names):
        log = logs[name]
        task = _primary(log)
        data = log.task(task)
        color = _color(name, c)
        top, bottom = axes[0, c], axes[1, c]
        if "d" in data:
            with np.errstate(divide="ignore"):
                pivots = 1.0 / np.asarray(data["d"], dtype=float)
            for j in range(pivots.shape[1]):
                top.semilogy(log.t, pivots[:, j], linewidth=0.9, label=f"1/d{j + 1}")
            top.legend(loc="upper right", fontsize=7, ncol=2)
        else:
            top.text(0.5, 0.5, "no UD pivots recorded", ha="center", transform=top.transAxes)
        top.set_title(f"{_label(name, log)}\ninformation pivots 1/d_j", fontsize=9)
        top.set_ylabel("1/d_j (rad²)")
        if "sigma" in data:
            sigma = np.asarray(data["sigma"], dtype=float)
            for j in range(sigma.shape[1]):
                bottom.semilogy(
                    log.t, np.maximum(sigma[:, j], floor), linewidth=0.9, label=f"σ{j + 1}"
                )
            if np.any(sigma < floor):
                bottom.text(
                    0.98,
                    0.04,
                    "σ at the bottom edge: 0 (truncated after the latch)",
                    ha="right",
                    fontsize=7,
                    transform=bottom.transAxes,
                )
            # headroom above σ1 for the legend, so it hides no curve
            top_s = float(np.nanmax(sigma)) if np.isfinite(sigma).any() else 1.0
            bottom.set_ylim(floor / 2, max(top_s, floor) * 30.0)
            bottom.legend(loc="upper right", fontsize=7, ncol=4)
        bottom.set_title("singular values of the estimate Ĵ", fontsize=9)
        bottom.set_ylabel("σ_j (px/rad)")
        bottom.set_xlabel("time t (s)")
        for ax in (top, bottom):
            ax.grid(True, alpha=0.3)
            _draw_detections(ax, log, task, color if name != "case2" else "k", label=ax is top)
        if _detect_times(log, task):
            top.legend(loc="upper right", fontsize=7, ncol=2)
    fig.suptitle("What the detector sees: pivots of the UD covariance and σ of Ĵ", fontsize=11)
    return _save(fig, path)


def paper_figures(
    logs: Mapping[str, Log], out: Path | str, names: Sequence[str] = ("case1", "case2")
) -> list[Path]:
    """Write fig2.png, fig3.png and detection.png into ``out``; returns their paths."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    chosen = {n: logs[n] for n in names if n in logs} or dict(logs)
    return [
        fig2(chosen, out / "fig2.png"),
        fig3(chosen, out / "fig3.png"),
        detection_figure(chosen, out / "detection.png"),
    ]


def _save(fig: Any, path: Path) -> Path:
    """Save ``fig`` atomically (:mod:`sparedof.atomic`), in the format of the suffix."""
    path = Path(path)
    with atomic_open(path, "wb") as fh:
        fig.savefig(fh, format=path.suffix.lstrip(".") or "png")
    return path
