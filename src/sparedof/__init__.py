"""sparedof: adaptive task-priority control for robots with many degrees of freedom.

Tasks that estimate their own Jacobian online (recursive least squares with
Bierman's UD covariance), find out for themselves which joint directions they
do not need, and spare those directions to the tasks below them.

Attributes are imported lazily: ``import sparedof`` costs almost nothing, and
Pinocchio, qpsolvers (scipy) and meshcat load only when first used.
"""

from __future__ import annotations

import importlib
from typing import Any

__version__ = "0.1.0"

# public name -> module that defines it
_LAZY: dict[str, str] = {
    # ground floor
    "SparedofError": "sparedof.errors",
    "Circle": "sparedof.trajectories",
    "ParametricPath": "sparedof.trajectories",
    # robot world
    "Robot": "sparedof.robot",
    "PinholeCamera": "sparedof.camera",
    "StereoRig": "sparedof.camera",
    "FramePoints": "sparedof.features",
    "ImageFeatures": "sparedof.features",
    "PaperRig": "sparedof.features",
    "paper_rig": "sparedof.features",
    # estimation
    "JacobianEstimator": "sparedof.estimation",
    # log, stack, simulation
    "Log": "sparedof.log",
    "State": "sparedof.tasks.base",
    "Stack": "sparedof.resolve",
    "Level": "sparedof.resolve",
    "Simulation": "sparedof.sim",
}
_SUBMODULES = {"tasks", "resolve", "estimation", "viz", "plots", "errors", "sim", "log"}

__all__ = [  # noqa: RUF022 - grouped as in _LAZY
    "Circle",
    "FramePoints",
    "ImageFeatures",
    "JacobianEstimator",
    "Level",
    "Log",
    "PaperRig",
    "ParametricPath",
    "PinholeCamera",
    "Robot",
    "Simulation",
    "SparedofError",
    "Stack",
    "State",
    "StereoRig",
    "estimation",
    "errors",
    "log",
    "paper_rig",
    "plots",
    "resolve",
    "sim",
    "tasks",
    "viz",
]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    if name in _SUBMODULES:
        module = importlib.import_module(f"sparedof.{name}")
        globals()[name] = module
        return module
    raise AttributeError(f"module 'sparedof' has no attribute {name!r}")


def __dir__() -> list[str]:
    return __all__
