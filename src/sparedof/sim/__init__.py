"""The simulator: a kinematic plant, simulated sensors, scheduled events, the run loop.

The plant is kinematic, as in the paper: every control period Δt the joints move by
θ ← θ + u·Δt, with u the stack's command clipped to the robot's velocity limits.
Pinocchio is the ground truth: it simulates the sensors (:class:`FeatureSensor`)
and, through the :class:`TaskTruth` a scenario passes, measures the controller for
the log and the reports. The controller sees only ``State(t, q)`` and its sensors.

Modules: ``simulation`` (the loop), ``plant``, ``sensors``, ``events``, ``truth``,
``progress``. ``Switchable`` lives with the tasks (``sparedof.tasks.Switchable``);
it is re-exported here for older scenario files.
"""

from __future__ import annotations

from sparedof.sim.events import FAULT_MODES, Event, FaultMode, JointFault, JointRepair, TaskSwitch
from sparedof.sim.plant import Plant
from sparedof.sim.progress import Progress
from sparedof.sim.sensors import FeatureSensor
from sparedof.sim.simulation import Controller, NotVisiblePolicy, Simulation
from sparedof.sim.truth import TRUE_NULL_RTOL, TaskTruth
from sparedof.tasks.switchable import Switchable

__all__ = [
    "FAULT_MODES",
    "TRUE_NULL_RTOL",
    "Controller",
    "Event",
    "FaultMode",
    "FeatureSensor",
    "JointFault",
    "JointRepair",
    "NotVisiblePolicy",
    "Plant",
    "Progress",
    "Simulation",
    "Switchable",
    "TaskSwitch",
    "TaskTruth",
]
