"""What a certified detector's evidence said over a run, from its log (PNG, PDF or SVG).

One column per run, four panels sharing the time axis:

- the next candidate's upper confidence bound of ‖J N‖ against the threshold it must
  stay under (px/rad, log scale): where the bound is under the threshold the longest
  fit certifies the candidate (a detection also needs a second fit and ``confirm``
  checks in a row: :mod:`sparedof.estimation.certified`);
- the directions spared (the count latched);
- why nothing (more) is spared: the status reason at each step
  (``sparedof.estimation.STATUS_REASONS``, only those that occur);
- σ̂, the noise the longest fit saw (px): camera noise, plus the model error of a fit
  that cannot follow the plant along its window.

Detections are dotted lines, releases dash-dotted. The data are the servo's metrics
(``AdaptiveVisualServo.metrics``: ``detection_reason``, ``evidence_noise``,
``evidence_upper``, ``evidence_threshold``, ``rank``); a log without them (a task with
the paper's gap detector) has nothing to draw.
"""

from __future__ import annotations

import textwrap
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from sparedof.estimation.certified import STATUS_REASONS
from sparedof.log import Log
from sparedof.plots import style

__all__ = ["EvidenceSeries", "evidence_figure", "evidence_series"]


@dataclass(frozen=True)
class EvidenceSeries:
    """A certified detector's logged evidence, per logged step.

    Attributes:
        t: (K,) time, s.
        upper: (K,) upper bound of ‖J N‖ of the next candidate, px/rad (NaN: none).
        threshold: (K,) what ``upper`` must stay under, px/rad (NaN: none).
        count: (K,) directions latched.
        reason: (K,) index in ``STATUS_REASONS``.
        noise: (K,) σ̂ of the longest fit, px (0 before the first fit).
    """

    t: np.ndarray
    upper: np.ndarray
    threshold: np.ndarray
    count: np.ndarray
    reason: np.ndarray
    noise: np.ndarray


def evidence_series(log: Log, task: str) -> EvidenceSeries | None:
    """The evidence ``task`` logged, or None if it logged none (no certified detector).

    Raises:
        NameNotFound: ``task`` is not in the log (the valid names are listed).
    """
    data = log.task(task)
    if "detection_reason" not in data or not len(log):
        return None
    K, n = len(log), log.q.shape[1]

    def column(key: str) -> np.ndarray:
        return np.asarray(data[key], dtype=float).reshape(K)

    return EvidenceSeries(
        t=np.asarray(log.t, dtype=float),
        upper=column("evidence_upper"),
        threshold=column("evidence_threshold"),
        count=n - column("rank"),
        reason=column("detection_reason").astype(int),
        noise=column("evidence_noise"),
    )


def _events(ax: Any, log: Log, task: str, label: bool) -> None:
    """Detections (dotted) and releases (dash-dotted) as vertical lines."""
    seen: set[str] = set()
    for d in log.detections_of(task):
        detect = d.kind == "detect"
        text = "detection" if detect else "release"
        ax.axvline(
            d.t,
            color="k" if detect else "0.5",
            linestyle=":" if detect else "-.",
            linewidth=1.0,
            label=text if label and text not in seen else None,
        )
        seen.add(text)


def _bound_panel(ax: Any, s: EvidenceSeries) -> None:
    ax.plot(s.t, s.upper, color="C3", linewidth=0.9, label="upper bound of ‖J N‖")
    ax.plot(s.t, s.threshold, color="C0", linestyle="--", linewidth=0.9, label="threshold")
    both = np.concatenate([s.upper, s.threshold])
    both = both[np.isfinite(both) & (both > 0)]
    if both.size:
        style.log_axis(ax)
        ax.set_ylim(float(both.min()) / 2, float(both.max()) * 6)  # room for the legend


def _reason_panel(ax: Any, s: EvidenceSeries) -> None:
    used = sorted(set(s.reason.tolist()))
    row = {code: i for i, code in enumerate(used)}
    ax.step(s.t, [row[c] for c in s.reason.tolist()], where="post", color="C2", linewidth=1.0)
    names = [textwrap.fill(STATUS_REASONS[c], 14) for c in used]  # a narrow margin
    ax.set_yticks(range(len(used)), names, fontsize=6.5)
    ax.set_ylim(-0.5, len(used) - 0.5)


def evidence_figure(
    logs: Mapping[str, Log],
    path: Path,
    formats: Sequence[str] = ("png",),
    task: str = "servo",
) -> list[Path]:
    """Write the evidence figure of the runs whose ``task`` has a certified detector
    (module doc); returns the files written, none if no run has one.

    Raises:
        OutputError: a file cannot be written.
    """
    runs = {name: s for name, log in logs.items() if (s := evidence_series(log, task))}
    if not runs:
        return []
    from matplotlib.ticker import MaxNLocator

    cols = len(runs)
    with style.context():
        fig, axes = style.figure(
            4, cols, size=(4.2 * cols + 1.4, 7.6), sharex=True,
            margins=(0.22 if cols == 1 else 0.12, 0.98, 0.07, 0.96), space=(0.35, 0.3),
            height_ratios=(3, 1.4, 2, 1.6),
        )  # fmt: skip
        for c, (name, s) in enumerate(runs.items()):
            log = logs[name]
            bound, count, reason, noise = axes[:, c]
            _bound_panel(bound, s)
            count.step(s.t, s.count, where="post", color="k", linewidth=1.0)
            count.yaxis.set_major_locator(MaxNLocator(integer=True))
            _reason_panel(reason, s)
            noise.plot(s.t, s.noise, color="C4", linewidth=0.9)
            label = str((log.meta.get("report") or {}).get("label") or name)
            style.title(bound, f"{label}: next candidate, longest fit")
            style.title(count, "directions spared")
            style.title(reason, "why nothing (more) is spared")
            style.title(noise, "σ̂ of the longest fit")
            noise.set_xlabel("time t (s)")
            for ax in (bound, count, reason, noise):
                _events(ax, log, task, label=ax is bound)
            bound.legend(loc="upper right", fontsize=7)
        axes[0, 0].set_ylabel("px/rad")
        axes[1, 0].set_ylabel("k")
        axes[3, 0].set_ylabel("px")
        return style.save(fig, path, formats)
