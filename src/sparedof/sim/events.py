"""Scheduled events of a simulation: task switches and actuator faults."""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, fields
from typing import Any, Literal

from sparedof.errors import ConfigurationError, NameNotFound
from sparedof.tasks.base import Task
from sparedof.tasks.switchable import Switchable

__all__ = [
    "FAULT_MODES",
    "Event",
    "FaultMode",
    "JointFault",
    "JointRepair",
    "Schedule",
    "TaskSwitch",
]

FaultMode = Literal["lock", "free"]
FAULT_MODES: tuple[FaultMode, ...] = ("lock", "free")


@dataclass(frozen=True)
class TaskSwitch:
    """Switch a task on (or off) at time ``t``.

    A task that is off neither acts nor takes any room from the tasks below. The
    task must be wrapped in :class:`~sparedof.tasks.Switchable` in the stack.

    Attributes:
        t: time of the switch, s.
        task: name of the task in the stack.
        on: True to switch it on, False to switch it off.
    """

    t: float
    task: str
    on: bool = True


@dataclass(frozen=True)
class JointFault:
    """An actuator fault at time ``t``: from then on the plant ignores the joint's command.

    Attributes:
        t: time of the fault, s.
        joint: joint name or index into q.
        mode: ``"lock"``, the joint is braked and stays where it is; ``"free"``, the
            actuator is unpowered: with ``velocity`` 0 the joint moves under the
            arm's dynamics (gravity, the healthy joints' motion) against a viscous
            ``friction`` (``sim.unpowered``, a robot with a Pinocchio model; a robot
            without one: it rests); a non-zero ``velocity`` forces a runaway joint
            to it instead, rad/s | m/s.
        velocity: the free joint's forced velocity, rad/s | m/s (``"free"`` only).
        friction: the unpowered joint's viscous friction, N·m·s/rad (``"free"`` only).
    """

    t: float
    joint: str | int
    mode: FaultMode = "lock"
    velocity: float = 0.0
    friction: float = 50.0


@dataclass(frozen=True)
class JointRepair:
    """The end of a joint's fault at time ``t``: from then on it follows its command again.

    Attributes:
        t: time of the repair, s.
        joint: joint name or index into q.
    """

    t: float
    joint: str | int


Event = TaskSwitch | JointFault | JointRepair


def describe(event: Event) -> dict[str, Any]:
    """The event as JSON: ``{"type": "JointFault", "t": ..., ...}``."""
    return {"type": type(event).__name__, **{f.name: getattr(event, f.name) for f in fields(event)}}


class Schedule:
    """The events of a run, checked and sorted by time, handed out as they fall due.

    Args:
        events: the :class:`TaskSwitch`, :class:`JointFault` and :class:`JointRepair` events.
        tasks: the stack's tasks (a switch must name a :class:`Switchable` one).
        joint_index: joint name or index -> index into q; raises ``JointNotFound``.

    Raises:
        ConfigurationError: an event time that is not a finite t >= 0 s, an unknown
            fault mode, a switch of a task that is not Switchable, or not an event.
        NameNotFound: a switch names a task the stack does not have.
        JointNotFound: a fault names an unknown joint.
    """

    def __init__(
        self,
        events: Iterable[Event],
        tasks: Sequence[Task],
        joint_index: Callable[[str | int], int],
    ) -> None:
        self._switchable = {t.name: t for t in tasks if isinstance(t, Switchable)}
        self._names = [t.name for t in tasks]
        self._joint_index = joint_index
        self.events: list[Event] = sorted((self._check(ev) for ev in events), key=lambda e: e.t)

    def _check(self, ev: Event) -> Event:
        if not (isinstance(ev, (TaskSwitch, JointFault, JointRepair))):
            raise ConfigurationError(
                f"unknown event {ev!r}; expected a TaskSwitch, a JointFault or a JointRepair"
            )
        if not (isinstance(ev.t, (int, float)) and math.isfinite(ev.t) and ev.t >= 0):
            raise ConfigurationError(f"event time must be a finite t >= 0 s, got {ev.t!r}")
        if isinstance(ev, JointFault):
            if ev.mode not in FAULT_MODES:
                raise ConfigurationError(
                    f"joint fault mode {ev.mode!r} unknown; valid modes: {list(FAULT_MODES)}"
                )
            if not (isinstance(ev.friction, (int, float)) and 0.0 <= ev.friction < math.inf):
                raise ConfigurationError(
                    "joint fault friction must be a finite value >= 0 N·m·s/rad, "
                    f"got {ev.friction!r}"
                )
            self._joint_index(ev.joint)
        elif isinstance(ev, JointRepair):
            self._joint_index(ev.joint)
        elif ev.task not in self._names:
            raise NameNotFound(ev.task, self._names, context="the stack's tasks")
        elif ev.task not in self._switchable:
            raise ConfigurationError(
                f"task {ev.task!r} cannot be switched: wrap it in "
                "sparedof.Switchable(task) when building the stack"
            )
        return ev

    def pending(self) -> list[Event]:
        """A fresh queue of every event, earliest first (one per run)."""
        return list(self.events)

    def switch(self, ev: TaskSwitch) -> None:
        """Apply a task switch."""
        self._switchable[ev.task].set_active(ev.on)


def pop_due(queue: list[Event], t: float) -> list[Event]:
    """Remove and return the events of ``queue`` due at time ``t`` s (1e-9 s slack)."""
    due: list[Event] = []
    while queue and queue[0].t <= t + 1e-9:
        due.append(queue.pop(0))
    return due
