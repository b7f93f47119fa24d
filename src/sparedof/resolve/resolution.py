"""The one interface both resolutions share (pinv and qp are peers behind it).

    resolution.solve(levels, state, dt, bounds) -> Resolution(v, reports, saturation)

``levels`` are the stack's priority levels, highest first; ``bounds`` the
intersection of the stack's limits for this step (None: no limits), a box
lb ≤ v ≤ ub on the joint velocity, rad/s.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple, Protocol

import numpy as np

from sparedof.limits import Bounds
from sparedof.resolve.level import Level, LevelReport
from sparedof.tasks.base import State


class Resolution(NamedTuple):
    """The result of one solve.

    Attributes:
        v: the joint velocity command, (n,), rad/s | m/s.
        reports: one LevelReport per level, highest first.
        saturation: the factor ≤ 1 the command was scaled by to meet the limits
            (1: none).
    """

    v: np.ndarray
    reports: list[LevelReport]
    saturation: float = 1.0


class Resolver(Protocol):
    """What a resolution method provides (see the module doc)."""

    name: str

    def solve(
        self, levels: Sequence[Level], state: State, dt: float, bounds: Bounds | None
    ) -> Resolution: ...
