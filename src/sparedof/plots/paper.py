"""The paper's figures from two run logs (``case1``, ``case2``), in PNG, PDF or SVG.

- ``fig2``: image error of camera 1, feature 1, u coordinate (x₁ − x₁d), px, over
  time, one panel per case on a shared scale (the paper's Fig. 2; the two cases'
  errors nearly coincide, so one panel would hide case 1 under case 2);
- ``fig3``: θ₃ over time, both cases, −π/3 marked and the detection times drawn
  (the paper's Fig. 3);
- ``detection``: what the detector saw: the information pivots 1/d_j of the UD
  covariance and the singular values of Ĵ over time, per case, detection times drawn.

No figure carries a title unless asked (``titles=True``): a caption belongs to
the document that shows it. The style is :mod:`sparedof.plots.style`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from sparedof.log import Log
from sparedof.plots import style

__all__ = ["detection_figure", "fig2", "fig3", "paper_figures"]

_COLORS = {"case1": "#1f77b4", "case2": "#d62728"}
_TASK = "servo"


def _label(name: str, log: Log) -> str:
    spec = log.meta.get("report") or {}
    return str(spec.get("label") or name).replace("case", "case ")


def _long_label(name: str, log: Log) -> str:
    spec = log.meta.get("report") or {}
    return str(spec.get("description") or _label(name, log))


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


def _image_error(log: Log, feature: int) -> np.ndarray:
    data = log.task(_primary(log))
    if "x" in data and "x_d" in data:
        return np.asarray(data["x"][:, feature] - data["x_d"][:, feature], dtype=float)
    return -np.asarray(data["error"][:, feature], dtype=float)


def fig2(
    logs: Mapping[str, Log],
    path: Path,
    feature: int = 0,
    formats: Sequence[str] = ("png",),
    titles: bool = False,
) -> list[Path]:
    """Image error x₁ − x₁d (camera 1, point 1, u), px, over time: one panel per run."""
    with style.context():
        fig, axes = style.figure(
            len(logs), 1, size=(7.0, 1.2 + 1.5 * len(logs)), sharex=True, sharey=True,
            margins=(0.09, 0.98, 0.2 / len(logs) + 0.03, 0.97 if not titles else 0.9),
            space=(0.2, 0.15),
        )  # fmt: skip
        errors = {name: _image_error(log, feature) for name, log in logs.items()}
        for i, (name, log) in enumerate(logs.items()):
            ax = axes[i, 0]
            err = errors[name]
            after = log.t >= 1.0
            rms = float(np.sqrt(np.mean(err[after] ** 2))) if after.any() else float("nan")
            ax.plot(log.t, err, color=_color(name, i), linewidth=1.0)
            ax.axhline(0.0, color="0.5", linewidth=0.6)
            ax.set_ylabel("x₁ − x₁d (px)")
            note = f"{_label(name, log)}: RMS after 1 s {rms:.2f} px"
            note += _difference(logs, errors, name)
            ax.text(
                0.99, 0.93, note,
                transform=ax.transAxes, ha="right", va="top", fontsize=8,
                bbox={"facecolor": "white", "edgecolor": "none", "alpha": 0.8, "pad": 1.5},
            )  # fmt: skip
        axes[-1, 0].set_xlabel("time t (s)")
        if titles:
            fig.suptitle("Fig. 2: image error, camera 1, feature 1, u coordinate")
        return style.save(fig, path, formats)


def _difference(logs: Mapping[str, Log], errors: Mapping[str, np.ndarray], name: str) -> str:
    """``; differs from case 1 by at most … px`` for the runs after the first (same length)."""
    first = next(iter(errors))
    if name == first or len(errors[name]) != len(errors[first]):
        return ""
    gap = float(np.max(np.abs(errors[name] - errors[first])))
    return f"; differs from {_label(first, logs[first])} by at most {gap:.2f} px"


def fig3(
    logs: Mapping[str, Log],
    path: Path,
    joint: str = "joint3",
    goal: float = -math.pi / 3,
    formats: Sequence[str] = ("png",),
    titles: bool = False,
) -> list[Path]:
    """θ₃ over time, one line per run, the goal −π/3 and detection times marked."""
    with style.context():
        fig, axes = style.figure(margins=(0.09, 0.98, 0.15, 0.97 if not titles else 0.9))
        ax = axes[0, 0]
        dashes = ["-", "--", "-.", ":"]
        for i, (name, log) in enumerate(logs.items()):
            j = log.joint_names.index(joint) if joint in log.joint_names else 2
            color = _color(name, i)
            ax.plot(
                log.t, log.q[:, j], color=color, linestyle=dashes[i % 4],
                label=_long_label(name, log),
            )  # fmt: skip
            _draw_detections(ax, log, _primary(log), color)
        ax.axhline(goal, color="k", linestyle="--", linewidth=0.9, label="goal θ₃ = −π/3")
        ax.set_xlabel("time t (s)")
        ax.set_ylabel("θ₃ (rad)")
        ax.legend(loc="center right", fontsize=7.5)
        if titles:
            fig.suptitle("Fig. 3: joint 3 displacement θ₃")
        return style.save(fig, path, formats)


def _pivots_panel(ax: Any, log: Log, data: Mapping[str, np.ndarray]) -> None:
    if "d" not in data:
        ax.text(0.5, 0.5, "no UD pivots recorded", ha="center", transform=ax.transAxes)
        return
    with np.errstate(divide="ignore"):
        pivots = 1.0 / np.asarray(data["d"], dtype=float)
    for j in range(pivots.shape[1]):
        ax.plot(log.t, pivots[:, j], linewidth=0.9, label=f"1/d{j + 1}")
    style.log_axis(ax)


def _sigma_panel(ax: Any, log: Log, data: Mapping[str, np.ndarray], floor: float) -> None:
    if "sigma" not in data:
        return
    sigma = np.asarray(data["sigma"], dtype=float)
    for j in range(sigma.shape[1]):
        ax.plot(log.t, np.maximum(sigma[:, j], floor), linewidth=0.9, label=f"σ{j + 1}")
    style.log_axis(ax)
    if np.any(sigma < floor):
        ax.text(
            0.98, 0.04, "σ at the bottom edge: 0 (truncated after the latch)",
            ha="right", fontsize=7, transform=ax.transAxes,
        )  # fmt: skip
    # headroom above σ1 for the legend, so it hides no curve
    top_s = float(np.nanmax(sigma)) if np.isfinite(sigma).any() else 1.0
    ax.set_ylim(floor / 2, max(top_s, floor) * 30.0)


def detection_figure(
    logs: Mapping[str, Log],
    path: Path,
    formats: Sequence[str] = ("png",),
    titles: bool = False,
) -> list[Path]:
    """Per run: the pivots 1/d_j (top) and the singular values of Ĵ (bottom), over time."""
    names = list(logs)
    floor = 1e-2  # px/rad: a truncated (zero) singular value is drawn here
    with style.context():
        fig, axes = style.figure(
            2, len(names), size=(3.6 * len(names) + 0.6, 5.2), sharey="row", sharex=True,
            margins=(0.1, 0.98, 0.09, 0.93 if not titles else 0.88), space=(0.08, 0.22),
        )  # fmt: skip
        for c, name in enumerate(names):
            log = logs[name]
            task = _primary(log)
            data = log.task(task)
            top, bottom = axes[0, c], axes[1, c]
            _pivots_panel(top, log, data)
            _sigma_panel(bottom, log, data, floor)
            style.title(top, f"{_label(name, log)}: information pivots 1/d_j")
            style.title(bottom, f"{_label(name, log)}: singular values of Ĵ")
            bottom.set_xlabel("time t (s)")
            for ax in (top, bottom):
                _draw_detections(ax, log, task, "k", label=ax is top)
                if ax.get_lines():
                    ax.legend(loc="upper right", fontsize=7, ncol=2 if ax is top else 4)
        axes[0, 0].set_ylabel("1/d_j (rad²)")
        axes[1, 0].set_ylabel("σ_j (px/rad)")
        if titles:
            fig.suptitle("What the detector sees: pivots of the UD covariance and σ of Ĵ")
        return style.save(fig, path, formats)


def paper_figures(
    logs: Mapping[str, Log],
    out: Path | str,
    names: Sequence[str] = ("case1", "case2"),
    formats: Sequence[str] = ("png",),
    titles: bool = False,
) -> list[Path]:
    """Write fig2, fig3 and detection into ``out``, once per format; returns their paths."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    chosen = {n: logs[n] for n in names if n in logs} or dict(logs)
    return [
        *fig2(chosen, out / "fig2.png", formats=formats, titles=titles),
        *fig3(chosen, out / "fig3.png", formats=formats, titles=titles),
        *detection_figure(chosen, out / "detection.png", formats=formats, titles=titles),
    ]
