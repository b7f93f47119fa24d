"""The contract every limit meets: a box on the joint velocity for the next step.

A limit says, at a configuration q (rad | m) and for a step of dt (s), which joint
velocities v (rad/s | m/s) it admits: lb ≤ v ≤ ub, with lb ≤ ub always (a limit
that cannot be met, e.g. outside a position limit, still returns a feasible box
that points back). A limit that depends on the last command (acceleration) gets it
as ``v_prev``. Both resolutions consume only this box: the QP as hard bounds on
each level, pinv through saturation in the null space. A user-defined limit
subclasses :class:`Limit` and implements :meth:`Limit.bounds`.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from typing import Any

import numpy as np

from sparedof.errors import ConfigurationError, ShapeError

BIG = 1e10  # stands in for an infinite velocity bound, rad/s (solvers dislike inf)

Bounds = tuple[np.ndarray, np.ndarray]


class Limit(ABC):
    """A constraint on the joint velocity of the next step, as a box (lb, ub).

    Subclasses set ``n`` (joint count) and ``name`` and implement :meth:`bounds`.
    """

    n: int
    name: str

    @abstractmethod
    def bounds(self, q: np.ndarray, dt: float, v_prev: np.ndarray | None = None) -> Bounds:
        """(lb, ub), each (n,), rad/s | m/s, lb ≤ ub, for a step of ``dt`` s from ``q``.

        ``v_prev`` is the command of the previous step (None: at rest). The arrays may
        be reused from call to call; copy them to keep them.
        """

    def violation(
        self, q: np.ndarray, v: np.ndarray | None = None, dt: float | None = None
    ) -> float:
        """How far the state (and with v, the command) is outside this limit, ≥ 0.

        The default: how far v is outside the box for (q, dt), rad/s (0 without v, dt).
        """
        if v is None or dt is None:
            return 0.0
        lb, ub = self.bounds(q, dt)
        return float(max(np.max(lb - v), np.max(v - ub), 0.0))


def check_q(limit: Limit, q: np.ndarray) -> None:
    """ShapeError unless q is (n,)."""
    if q.shape != (limit.n,):
        raise ShapeError(f"{limit.name}: q", f"({limit.n},)", q.shape)


def as_limits(limits: Any) -> list[Limit]:
    """Normalise a ``limits=`` argument (None, one Limit or a sequence) to a list.

    Raises:
        ConfigurationError: an item is not a Limit, or the joint counts differ.
    """
    if limits is None:
        return []
    items = [limits] if isinstance(limits, Limit) else list(limits)
    for item in items:
        if not isinstance(item, Limit):
            raise ConfigurationError(f"limits: expected Limit objects, got {item!r}")
    counts = sorted({lim.n for lim in items})
    if len(counts) > 1:
        raise ConfigurationError(f"limits: every limit needs the same joint count, got {counts}")
    return items


def combined_bounds(
    limits: Sequence[Limit], q: np.ndarray, dt: float, v_prev: np.ndarray | None = None
) -> Bounds | None:
    """The intersection of the limits' boxes, rad/s; None without limits.

    Where two boxes do not overlap, the earlier limit in the list wins: the joint's
    interval becomes the point of the earlier box nearest to the later one (put the
    position limits first). One limit returns its own arrays.
    """
    if not limits:
        return None
    lb, ub = limits[0].bounds(q, dt, v_prev)
    if len(limits) == 1:
        return lb, ub
    lb, ub = lb.copy(), ub.copy()
    for lim in limits[1:]:
        lo, hi = lim.bounds(q, dt, v_prev)
        below, above = hi < lb, lo > ub  # the later box entirely below / above
        np.maximum(lb, lo, out=lb)
        np.minimum(ub, hi, out=ub)
        if below.any() or above.any():
            ub[below] = lb[below]  # lb is still the earlier box's lower end there
            lb[above] = ub[above]  # and ub its upper end
    return lb, ub
