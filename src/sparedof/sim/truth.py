"""Ground truth the simulator records about a task: for logs and reports, never for control.

A controller never sees any of this. The scenario says, per task, which true
features and which world target stand behind it (:class:`TaskTruth`); the simulator
then records the feature and target points in the world at every step (playback),
the cameras (``log.meta["cameras"]``) and, at the end of the run, the true null
space beside the detected one (``log.meta["final"]``, the reports' null-space angle).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from sparedof.errors import ConfigurationError, NameNotFound
from sparedof.subspace import null_space, rank
from sparedof.tasks.base import State, Task

__all__ = ["FEASIBLE_RATIO", "TRUE_NULL_RTOL", "TaskTruth", "TrueFeatures", "TrueTarget"]

#: a singular value of the true Jacobian below this fraction of the largest counts as zero
TRUE_NULL_RTOL = 1e-6
#: a task is feasible while its level keeps σ_r above this fraction of the task's own
FEASIBLE_RATIO = 0.1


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


def spared_by_levels(controller: Any) -> dict[str, tuple[np.ndarray, np.ndarray, float]]:
    """``{task name: (free space after its level (n, r), the level's singular values,
    its damping)}`` from the controller's last solve (a Stack's ``levels`` and
    ``report``); {} for another controller. Only single-task levels are listed."""
    levels = getattr(controller, "levels", None) or []
    reports = {rep.name: rep for rep in getattr(controller, "report", None) or []}
    out: dict[str, tuple[np.ndarray, np.ndarray, float]] = {}
    for level in levels:
        rep = reports.get(level.name)
        if rep is not None and len(level.tasks) == 1:
            sv = np.asarray(rep.singular_values, float)
            room = np.asarray(rep.free_space, float)
            out[level.tasks[0].name] = (room, sv, float(level.damping))
    return out


def final_subspaces(
    tasks: Sequence[Task],
    truth: dict[str, TaskTruth],
    state: State,
    spared: dict[str, tuple[np.ndarray, np.ndarray, float]] | None = None,
    moving: np.ndarray | None = None,
) -> dict[str, Any]:
    """Per task that reports a null space: the detected one and, if known, the true one.

    ``{name: {"redundant_directions": (n, k) list, "true_null_space": (n, t) list,
    "feasible": bool, "true_feasible": bool}}`` (JSON lists).

    - ``redundant_directions``: what the task spares to the levels below, as the
      stack applied it (``spared``: its null space within the room left by the levels
      above, e.g. without a held joint); the task's own null space otherwise.
    - ``feasibility`` (with ``spared``): σ_r of the task's level over σ_r of the
      task's own Jacobian (r: the directions it needs, n minus its own null space,
      at most its rank), in [0, 1]; ``feasible``: it is at least
      FEASIBLE_RATIO (False: the joints left cannot meet the task, e.g. a held joint
      that the task needs).
    - ``true_null_space`` (with a TaskTruth that has features): null(J_true(q))
      restricted to the ``moving`` joints (those that move as commanded: (n,) bool,
      None for all), zero on the others; ``true_feasible``: J_true restricted to them
      keeps the rank of J_true.
    """
    out: dict[str, Any] = {}
    for task in tasks:
        detected = task.null_space(state)
        if detected is None:
            continue
        entry: dict[str, Any] = {}
        if spared is not None and task.name in spared:
            _, level_sv, damping = spared[task.name]
            J_task = np.asarray(task.jacobian(state), float)
            needs = J_task.shape[1] - np.shape(detected)[1]
            entry.update(_feasibility(J_task, needs, level_sv, damping))
        if spared is not None and task.name in spared:
            detected = spared[task.name][0]
        entry["redundant_directions"] = np.asarray(detected, float).tolist()
        features = truth[task.name].features if task.name in truth else None
        if features is not None:
            J = np.asarray(features.jacobian(state.q), float)
            entry.update(_true_subspace(J, moving))
        out[task.name] = entry
    return out


def _feasibility(J: np.ndarray, needs: int, level_sv: np.ndarray, damping: float) -> dict[str, Any]:
    """``feasibility`` and ``feasible`` of a task of Jacobian J that needs ``needs``
    directions (n minus its own null space; only those with σ above the level's
    ``damping``, which its damped solve uses) and whose level, in the room the levels
    above left, has the singular values ``level_sv``."""
    sv = np.linalg.svd(J, compute_uv=False)
    r = min(needs, rank(sv, TRUE_NULL_RTOL, max(1e-9, damping)))
    if r == 0:
        return {"feasibility": 1.0, "feasible": True}
    reached = float(level_sv[r - 1]) if level_sv.size >= r else 0.0
    ratio = min(1.0, reached / float(sv[r - 1]))
    return {"feasibility": ratio, "feasible": bool(ratio >= FEASIBLE_RATIO)}


def with_features(tasks: Sequence[Task], truth: Mapping[str, TaskTruth]) -> list[tuple[Task, Any]]:
    """(task, its true features) for each task whose truth has features, in stack order."""
    return [
        (task, truth[task.name].features)
        for task in tasks
        if task.name in truth and truth[task.name].features is not None
    ]


def true_null_space(J: np.ndarray, moving: np.ndarray | None = None) -> np.ndarray:
    """(n, t) orthonormal basis of {v : J v = 0, v_j = 0 for the joints not moving}:
    null(J) restricted to the ``moving`` joints ((n,) bool; None: all), zero on the
    others."""
    if moving is None or bool(np.all(moving)):
        return null_space(J, rtol=TRUE_NULL_RTOL)
    cols = np.flatnonzero(moving)
    if not cols.size:
        return np.zeros((J.shape[1], 0))
    inner = null_space(J[:, cols], rtol=TRUE_NULL_RTOL)
    N = np.zeros((J.shape[1], inner.shape[1]))
    N[cols] = inner
    return N


def _true_subspace(J: np.ndarray, moving: np.ndarray | None) -> dict[str, Any]:
    """``true_null_space`` of J restricted to the moving joints, and ``true_feasible``."""
    N = true_null_space(J, moving)
    if moving is None or bool(np.all(moving)):
        return {"true_null_space": N.tolist(), "true_feasible": True}
    cols = np.flatnonzero(moving)
    full = rank(np.linalg.svd(J, compute_uv=False), TRUE_NULL_RTOL, 0.0)
    left = (
        rank(np.linalg.svd(J[:, cols], compute_uv=False), TRUE_NULL_RTOL, 0.0) if cols.size else 0
    )
    return {"true_null_space": N.tolist(), "true_feasible": bool(left >= full)}
