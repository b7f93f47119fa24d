"""What happens along the directions an adaptive task spares, after every level.

An adaptive task's null space N is a statement made from data at the configuration
it was made at; the null space of a nonlinear plant turns as the plant moves along
it (on the paper's arm by up to 30° per rad). Two things follow, both applied to the
command of the whole hierarchy:

- **speed**: a task that knows how far its statement carries reports
  ``spared_speed`` (rad/s, a bound on ‖Nᵀ v‖); the contribution of the levels below
  it, v − v_k (v_k the command after its level), is scaled by one factor into that
  bound. The result is a convex combination of v_k and v, so every level above and
  every limit box still hold;
- **excitation**: a task that keeps exciting what it spares (to renew its statement)
  reports ``spared_excitation``, a velocity inside N; it is added last, because the
  levels below act in N and would cancel it, scaled (≥ 0) so the command stays in the
  limits' box.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from sparedof.limits import Bounds
from sparedof.resolve.level import Level
from sparedof.resolve.resolution import Resolution
from sparedof.tasks.base import State


def level_speed_cap(level: Level, state: State) -> tuple[np.ndarray, float] | None:
    """(N, cap rad/s) of the level's first task that bounds its spared speed, or None."""
    for task in level.tasks:
        cap = task.spared_speed(state)
        if cap is None:
            continue
        N = task.null_space(state)
        if N is not None and N.ndim == 2 and N.shape[1]:
            return np.asarray(N, dtype=float), max(float(cap), 0.0)
    return None


def cap_spared_speed(levels: Sequence[Level], out: Resolution, state: State) -> Resolution:
    """``out`` with the motion below each capped level scaled into its bound."""
    v, reports = out.v, list(out.reports)
    for i, level in enumerate(levels[: len(reports) - 1]):
        capped = level_speed_cap(level, state)
        if capped is None:
            continue
        N, cap = capped
        vk = reports[i].velocity
        tail = v - vk
        along = float(np.linalg.norm(N.T @ tail))
        if along <= cap or not math.isfinite(along):
            continue
        s = cap / along
        v = vk + s * tail
        for j in range(i + 1, len(reports)):
            vj = reports[j].velocity
            reports[j] = reports[j]._replace(velocity=vk + s * (vj - vk))
    return out if v is out.v else Resolution(v, reports, out.saturation)


def within_box(v: np.ndarray, d: np.ndarray, bounds: Bounds | None) -> np.ndarray:
    """v + s d with the largest s in [0, 1] that keeps lb ≤ v + s d ≤ ub (v inside)."""
    if bounds is None:
        return v + d
    lb, ub = bounds
    s = 1.0
    up, down = d > 0.0, d < 0.0
    if up.any():
        s = min(s, float(np.min((ub[up] - v[up]) / d[up])))
    if down.any():
        s = min(s, float(np.min((lb[down] - v[down]) / d[down])))
    return v + max(s, 0.0) * d


def spared_motion(
    levels: Sequence[Level], out: Resolution, state: State, bounds: Bounds | None
) -> Resolution:
    """The speed caps, then every task's spared excitation (module doc)."""
    out = cap_spared_speed(levels, out, state)
    v = out.v
    for level in levels:
        for task in level.tasks:
            d = task.spared_excitation(state)
            if d is not None:
                v = within_box(v, np.asarray(d, dtype=float), bounds)
    return out if v is out.v else Resolution(v, out.reports, out.saturation)


__all__ = ["cap_spared_speed", "level_speed_cap", "spared_motion", "within_box"]
