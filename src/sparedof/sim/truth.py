"""Ground truth the simulator records about a task: for logs and reports, never for control.

A controller never sees any of this. The scenario says, per task, which true
features and which world target stand behind it (:class:`TaskTruth`); the simulator
then records the feature and target points in the world at every step (playback),
the cameras (``log.meta["cameras"]``) and, at the end of the run, the true null
space beside the detected one (``log.meta["final"]``, the reports' null-space angle).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from sparedof.errors import ConfigurationError, NameNotFound
from sparedof.subspace import null_space
from sparedof.tasks.base import State, Task

__all__ = ["TRUE_NULL_RTOL", "TaskTruth", "TrueFeatures", "TrueTarget"]

#: a singular value of the true Jacobian below this fraction of the largest counts as zero
TRUE_NULL_RTOL = 1e-6


class TrueFeatures(Protocol):
    """What the simulator reads of a task's true features (``ImageFeatures`` is one)."""

    @property
    def cameras(self) -> Sequence[Any]: ...  # each with describe() -> dict

    def points_world(self, q: np.ndarray) -> np.ndarray: ...  # (P, 3), m

    def jacobian(self, q: np.ndarray) -> np.ndarray: ...  # (m, n), px/rad


class TrueTarget(Protocol):
    """What the simulator reads of a task's world target (``ImageTarget`` is one)."""

    def points(self, t: float) -> np.ndarray: ...  # (P, 3), m


@dataclass(frozen=True)
class TaskTruth:
    """The ground truth behind one task of the stack.

    ``Simulation(robot, stack, dt, q0, truth=[TaskTruth("servo", rig.features, rig.target)])``

    Attributes:
        task: the name of the task in the stack (a Task is accepted: its name is used).
        features: the true features the task's sensor measures (an ``ImageFeatures``):
            the log gets ``points_world`` (K, P, 3) m for the task, their cameras go
            to ``log.meta["cameras"]``, and ``log.meta["final"][task]`` gets
            ``true_null_space``, null(J_true(q)) at the last step.
        target: the task's world target (an ``ImageTarget``): the log gets
            ``targets_world`` (K, P, 3) m, ``target.points(t)``.
    """

    task: str | Task
    features: TrueFeatures | None = None
    target: TrueTarget | None = None

    @property
    def name(self) -> str:
        """The task's name."""
        return self.task if isinstance(self.task, str) else self.task.name

    def world(self, q: np.ndarray, t: float) -> dict[str, np.ndarray]:
        """``points_world`` and ``targets_world`` (P, 3) m at (q, t), those that are known."""
        out: dict[str, np.ndarray] = {}
        if self.features is not None:
            out["points_world"] = self.features.points_world(q)
        if self.target is not None:
            out["targets_world"] = self.target.points(t)
        return out


def check_truth(truth: Iterable[TaskTruth], tasks: Sequence[Task]) -> dict[str, TaskTruth]:
    """``{task name: truth}`` in stack order.

    Raises:
        ConfigurationError: an entry is not a TaskTruth, or two name the same task.
        NameNotFound: an entry names a task the stack does not have.
    """
    names = [t.name for t in tasks]
    given: dict[str, TaskTruth] = {}
    for entry in truth:
        if not isinstance(entry, TaskTruth):
            raise ConfigurationError(f"truth entries must be TaskTruth, got {entry!r}")
        if entry.name not in names:
            raise NameNotFound(entry.name, names, context="the stack's tasks")
        if entry.name in given:
            raise ConfigurationError(f"two TaskTruth entries for task {entry.name!r}")
        given[entry.name] = entry
    return {name: given[name] for name in names if name in given}


def cameras_of(truth: Iterable[TaskTruth]) -> list[Any]:
    """The cameras behind the tasks, each once, in order."""
    out: list[Any] = []
    for entry in truth:
        for cam in entry.features.cameras if entry.features is not None else ():
            if not any(cam is c for c in out):
                out.append(cam)
    return out


def final_subspaces(
    tasks: Sequence[Task], truth: dict[str, TaskTruth], state: State
) -> dict[str, Any]:
    """Per task that reports a null space: the detected one and, if known, the true one.

    ``{name: {"redundant_directions": (n, k) list, "true_null_space": (n, t) list}}``
    (JSON lists; ``true_null_space`` only with a TaskTruth that has features).
    """
    out: dict[str, Any] = {}
    for task in tasks:
        detected = task.null_space(state)
        if detected is None:
            continue
        entry: dict[str, Any] = {"redundant_directions": np.asarray(detected, float).tolist()}
        features = truth[task.name].features if task.name in truth else None
        if features is not None:
            J = features.jacobian(state.q)
            entry["true_null_space"] = null_space(J, rtol=TRUE_NULL_RTOL).tolist()
        out[task.name] = entry
    return out
