"""The sweep's figure: one outcome of every run against the first grid parameter."""

from __future__ import annotations

import math
import statistics
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

__all__ = ["outcome_figure"]


def _positions(values: Sequence[Any]) -> tuple[list[float], list[str] | None]:
    """Numeric x when every value is a number, else one slot per distinct value."""
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
        return [float(v) for v in values], None
    labels = list(dict.fromkeys(str(v) for v in values))
    return [float(labels.index(str(v))) for v in values], labels


def outcome_figure(
    rows: Sequence[Mapping[str, Any]], x_name: str, metric: str, path: Path
) -> Path | None:
    """Every run's ``metric`` (dots) and its median per x value (line), per scenario run.

    Returns the written PNG, or None when matplotlib is missing or no row has the
    metric as a number.
    """
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return None
    usable = [
        r
        for r in rows
        if isinstance(r.get(metric), (int, float))
        and not isinstance(r.get(metric), bool)
        and math.isfinite(r[metric])
        and r.get(x_name) is not None
    ]
    if not usable:
        return None
    xs, labels = _positions([r[x_name] for r in usable])
    fig, ax = plt.subplots(figsize=(6.0, 4.0), dpi=100)
    for run in dict.fromkeys(str(r.get("run")) for r in usable):
        pairs = [(x, r[metric]) for x, r in zip(xs, usable, strict=True) if str(r["run"]) == run]
        (dots,) = ax.plot([p[0] for p in pairs], [p[1] for p in pairs], "o", alpha=0.35, ms=4)
        med_x = sorted({p[0] for p in pairs})
        med_y = [statistics.median(y for x, y in pairs if x == mx) for mx in med_x]
        ax.plot(med_x, med_y, "-", lw=2, color=dots.get_color(), label=f"{run} (median)")
    if labels is not None:
        ax.set_xticks(range(len(labels)), labels, rotation=30, ha="right")
    ax.set_xlabel(x_name)
    ax.set_ylabel(metric)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    from sparedof.atomic import atomic_open

    with atomic_open(path, "wb") as fh:
        fig.savefig(fh, format=Path(path).suffix.lstrip(".") or "png")
    plt.close(fig)
    return path
