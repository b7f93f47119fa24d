"""The pinv resolution's soft limit-avoidance level, built from the stack's limits."""

from __future__ import annotations

from collections.abc import Sequence

from sparedof.limits import JointLimits, Limit
from sparedof.resolve.level import Level
from sparedof.tasks.base import State
from sparedof.tasks.joint_limits import LimitAvoidance


class AvoidanceLevel(Level):
    """One LimitAvoidance task per JointLimits, as one level named "limits"; idle while
    every joint is in its safe zone."""

    def __init__(self, tasks: Sequence[LimitAvoidance]) -> None:
        super().__init__(tasks, name="limits")
        self.avoidance: tuple[LimitAvoidance, ...] = tuple(tasks)

    def idle(self, state: State) -> bool:
        engaged = False
        for task in self.avoidance:
            engaged = task.engaged(state.q) or engaged  # every task updates
        return not engaged


def build_avoidance_level(limits: Sequence[Limit]) -> AvoidanceLevel | None:
    """The avoidance level of the position limits among ``limits`` (None if there are none)."""
    tasks = [LimitAvoidance(lim) for lim in limits if isinstance(lim, JointLimits)]
    return AvoidanceLevel(tasks) if tasks else None
