"""Task types, one per file. A task is an error and a Jacobian (see ``base``).

Model-based task types (``ModelVisualServo``, ``FrameTask``) load Pinocchio only
through the robot they are given; importing this package loads none of it.
"""

from __future__ import annotations

import importlib
from typing import Any

from sparedof.tasks.adaptive_servo import AdaptiveVisualServo
from sparedof.tasks.base import LinearTask, State, Task
from sparedof.tasks.joint_limits import JointLimits
from sparedof.tasks.posture import Posture
from sparedof.tasks.switchable import Switchable

_LAZY = {
    "ModelVisualServo": "sparedof.tasks.model_servo",
    "FrameTask": "sparedof.tasks.frame",
    "Probe": "sparedof.tasks.probe",
    "AlternatingDither": "sparedof.tasks.alternating_dither",
    "JointGuard": "sparedof.tasks.joint_guard",
}

__all__ = [
    "AdaptiveVisualServo",
    "AlternatingDither",
    "FrameTask",
    "JointGuard",
    "JointLimits",
    "LinearTask",
    "ModelVisualServo",
    "Posture",
    "Probe",
    "State",
    "Switchable",
    "Task",
]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'sparedof.tasks' has no attribute {name!r}")
