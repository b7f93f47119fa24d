"""sparedof: adaptive task-priority control for robots with many degrees of freedom.

Tasks that estimate their own Jacobian online (recursive least squares with
Bierman's UD covariance), find out for themselves which joint directions they
do not need, and spare those directions to the tasks below them.

Everything a user builds a run from is here, under one flat name (``sd.Stack``,
``sd.AdaptiveVisualServo``, ``sd.TaskTruth`` ...); every submodule is reachable as
an attribute too (``sd.features``, ``sd.subspace`` ...). Names load lazily: ``import
sparedof`` costs almost nothing, and Pinocchio, qpsolvers (scipy), meshcat and
matplotlib load only when something that needs them is first used. Type checkers
see the real classes (the imports under ``TYPE_CHECKING`` below).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

if TYPE_CHECKING:  # the same names as _LAZY, for type checkers and IDEs
    from sparedof import (
        atomic,
        camera,
        checks,
        cli,
        commands,
        errors,
        estimation,
        features,
        kernels,
        log,
        pipeline,
        placement,
        plots,
        report,
        resolve,
        robot,
        scenario,
        sim,
        subspace,
        sweep,
        tasks,
        trajectories,
        viz,
    )
    from sparedof.camera import PinholeCamera, StereoRig
    from sparedof.errors import SparedofError
    from sparedof.estimation import GapDetector, JacobianEstimator, PivotDetector
    from sparedof.features import FramePoints, ImageFeatures, ImageTarget, PaperRig, paper_rig
    from sparedof.log import Detection, Log
    from sparedof.placement import Placement, place_stereo
    from sparedof.resolve import Level, LevelReport, Stack
    from sparedof.robot import Robot
    from sparedof.scenario import load_scenario
    from sparedof.sim import FeatureSensor, JointFault, Simulation, TaskSwitch, TaskTruth
    from sparedof.sweep import run_sweep
    from sparedof.tasks import (
        AdaptiveVisualServo,
        AlternatingDither,
        FrameTask,
        JointGuard,
        JointLimits,
        LinearTask,
        ModelVisualServo,
        Posture,
        Probe,
        State,
        Switchable,
        Task,
    )
    from sparedof.trajectories import Circle, ParametricPath

# public name -> module that defines it (grouped by floor, ground first)
_LAZY: dict[str, str] = {
    "SparedofError": "sparedof.errors",
    "Circle": "sparedof.trajectories",
    "ParametricPath": "sparedof.trajectories",
    # the robot world: model, cameras, features, camera placement
    "Robot": "sparedof.robot",
    "PinholeCamera": "sparedof.camera",
    "StereoRig": "sparedof.camera",
    "FramePoints": "sparedof.features",
    "ImageFeatures": "sparedof.features",
    "ImageTarget": "sparedof.features",
    "PaperRig": "sparedof.features",
    "paper_rig": "sparedof.features",
    "Placement": "sparedof.placement",
    "place_stereo": "sparedof.placement",
    # estimation
    "JacobianEstimator": "sparedof.estimation",
    "GapDetector": "sparedof.estimation",
    "PivotDetector": "sparedof.estimation",
    # tasks
    "State": "sparedof.tasks",
    "Task": "sparedof.tasks",
    "LinearTask": "sparedof.tasks",
    "AdaptiveVisualServo": "sparedof.tasks",
    "ModelVisualServo": "sparedof.tasks",
    "Posture": "sparedof.tasks",
    "FrameTask": "sparedof.tasks",
    "JointLimits": "sparedof.tasks",
    "JointGuard": "sparedof.tasks",
    "Probe": "sparedof.tasks",
    "AlternatingDither": "sparedof.tasks",
    "Switchable": "sparedof.tasks",
    # the stack
    "Stack": "sparedof.resolve",
    "Level": "sparedof.resolve",
    "LevelReport": "sparedof.resolve",
    # simulation and its log
    "Simulation": "sparedof.sim",
    "FeatureSensor": "sparedof.sim",
    "TaskSwitch": "sparedof.sim",
    "JointFault": "sparedof.sim",
    "TaskTruth": "sparedof.sim",
    "Log": "sparedof.log",
    "Detection": "sparedof.log",
    # scenario files (tasks/*.py), and sweeps of them
    "load_scenario": "sparedof.scenario",
    "run_sweep": "sparedof.sweep",
}
_SUBMODULES = (
    "atomic", "camera", "checks", "cli", "commands", "errors", "estimation", "features",
    "kernels", "log", "pipeline", "placement", "plots", "report", "resolve", "robot",
    "scenario", "sim", "subspace", "sweep", "tasks", "trajectories", "viz",
)  # fmt: skip

__all__ = [  # the names of _LAZY and _SUBMODULES (tests/test_package.py checks)
    "AdaptiveVisualServo",
    "AlternatingDither",
    "Circle",
    "Detection",
    "FeatureSensor",
    "FramePoints",
    "FrameTask",
    "GapDetector",
    "ImageFeatures",
    "ImageTarget",
    "JacobianEstimator",
    "JointFault",
    "JointGuard",
    "JointLimits",
    "Level",
    "LevelReport",
    "LinearTask",
    "Log",
    "ModelVisualServo",
    "PaperRig",
    "ParametricPath",
    "PinholeCamera",
    "PivotDetector",
    "Placement",
    "Posture",
    "Probe",
    "Robot",
    "Simulation",
    "SparedofError",
    "Stack",
    "State",
    "StereoRig",
    "Switchable",
    "Task",
    "TaskSwitch",
    "TaskTruth",
    "atomic",
    "camera",
    "checks",
    "cli",
    "commands",
    "errors",
    "estimation",
    "features",
    "kernels",
    "load_scenario",
    "log",
    "paper_rig",
    "pipeline",
    "place_stereo",
    "placement",
    "plots",
    "report",
    "resolve",
    "robot",
    "run_sweep",
    "scenario",
    "sim",
    "subspace",
    "sweep",
    "tasks",
    "trajectories",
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
    return [*__all__, "__version__"]
