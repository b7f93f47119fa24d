"""Every ``Task`` subclass in sparedof: its Jacobian against finite differences of its error.

The harness finds the task types itself (every subclass of ``tasks.base.Task`` defined
in a ``sparedof`` module), so a new task type is checked without a new test: it only
needs an entry in ``FACTORIES`` (by class name) saying how to build it on a real
robot. A task type without one fails here, with a message saying so.

The contract checked (docs/architecture.md, "tasks/"): e = x_d − x and J = dx/dq, so
the central difference (e(q − h uᵢ) − e(q + h uᵢ)) / 2h is column i of J. Each
evaluation is a new control step (``observe`` then ``error``, at a new time; the
factories use targets that hold still, so only q changes). A task whose error is a
velocity reference rather than a function of q (``Probe``: K e is the joint velocity
it asks for) is built with ``kind="velocity"``: its error must not depend on q, and
its Jacobian is checked at fixed t against a second evaluation.

Also, for every task type: ``error``, ``jacobian`` and ``null_space`` return read-only
arrays that a later call at another state leaves as they were.
"""

from __future__ import annotations

import importlib
import pkgutil
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import numpy as np
import pytest

import sparedof
from sparedof.robot import Robot
from sparedof.tasks.base import State, Task

H = 1e-6  # rad | m, finite-difference step
T_STEP = 1.0  # s between evaluations (a whole number of every dither period below)


@dataclass(frozen=True)
class Case:
    """How to build one task type: ``build(robots) -> (task, q)`` at which to check it.

    kind: ``"position"`` (e is a function of q: J = −de/dq) or ``"velocity"`` (e is a
    velocity reference: independent of q). ``readonly_owner``: the branch that still
    has to make the task's returned arrays read-only (an expected failure until then).
    """

    build: Callable[[Robots], tuple[Task, np.ndarray]]
    kind: Literal["position", "velocity"] = "position"
    readonly_owner: str | None = None


class Robots:
    """The real robots the factories build on (loaded once)."""

    def __init__(self, arm4dof: Robot, panda: Robot) -> None:
        from sparedof.features import paper_rig

        self.arm4dof = arm4dof
        self.panda = panda
        self.rig = paper_rig()
        #: a Panda configuration away from singularities and limits, rad
        self.panda_q = np.array([0.3, -0.6, 0.2, -2.0, 0.4, 1.7, 0.5])
        #: the paper rig's start, slightly moved so that no derivative is special there
        self.rig_q = np.asarray(self.rig.q0) + np.array([0.05, -0.03, 0.04, -0.02])


# ----------------------------------------------------------------- factories
def _linear(r: Robots) -> tuple[Task, np.ndarray]:
    from sparedof.tasks import LinearTask

    A = np.random.default_rng(1).normal(size=(3, 7))
    b = np.array([0.1, -0.2, 0.3])
    return LinearTask(lambda s: A, lambda s: b - A @ s.q, name="linear"), r.panda_q


def _posture(r: Robots) -> tuple[Task, np.ndarray]:
    from sparedof.tasks import Posture

    return Posture(r.panda, {"panda_joint2": 0.1, "panda_joint4": -1.5}), r.panda_q


def _frame_pose(r: Robots) -> tuple[Task, np.ndarray]:
    from sparedof.tasks import FrameTask

    # log₃(R* Rᵀ) has derivative −ω exactly where R = R*: the target is the pose at q,
    # moved 2 cm (the rotation error stays zero, the position error does not)
    T = np.array(r.panda.frame_placement(r.panda_q, "panda_hand").homogeneous)
    T[:3, 3] += (0.02, -0.01, 0.015)
    return FrameTask(r.panda, "panda_hand", T, mode="pose"), r.panda_q


def _model_servo(r: Robots) -> tuple[Task, np.ndarray]:
    from sparedof.tasks import ModelVisualServo

    x_d = r.rig.features.value(r.rig.q0)  # a target that holds still, px
    return ModelVisualServo(r.rig.features, x_d), r.rig_q


def _adaptive_servo(r: Robots) -> tuple[Task, np.ndarray]:
    from sparedof.sim import FeatureSensor
    from sparedof.tasks import AdaptiveVisualServo

    # the estimate starts at the true Jacobian at q: the error's derivative is −Ĵ there
    J0 = r.rig.features.jacobian(r.rig_q)
    x_d = r.rig.features.value(r.rig.q0)
    return AdaptiveVisualServo(FeatureSensor(r.rig.features), x_d, J0=J0, detector=None), r.rig_q


def _probe(r: Robots) -> tuple[Task, np.ndarray]:
    from sparedof.estimation import JacobianEstimator
    from sparedof.tasks import Probe

    est = JacobianEstimator(100.0 * np.vstack([np.eye(4)] * 2), detector="gap")
    return Probe(est, amplitude=0.05), r.rig_q


def _dither(r: Robots) -> tuple[Task, np.ndarray]:
    from sparedof.tasks import AlternatingDither, Posture

    # dt divides T_STEP an even number of times: every evaluation has the same sign
    return AlternatingDither(Posture(r.arm4dof, {"joint3": -1.0}), 0.05, 0.01), r.rig_q


def _switchable(r: Robots) -> tuple[Task, np.ndarray]:
    from sparedof.tasks import FrameTask, Switchable

    target = r.panda.frame_position(r.panda_q, "panda_hand") + np.array([0.01, 0.02, -0.01])
    return Switchable(FrameTask(r.panda, "panda_hand", target), on=True), r.panda_q


def _limit_avoidance(r: Robots) -> tuple[Task, np.ndarray]:
    from sparedof.tasks import JointLimits
    from sparedof.tasks.joint_limits import LimitAvoidance

    limits = JointLimits(r.panda)
    # joint 1 past its critical boundary (activation 1), joint 4 in its safe zone: the
    # activation is constant around q there (in the band between, J holds it as a
    # weight and drops its derivative, by design)
    q = r.panda_q.copy()
    q[0] = r.panda.q_max[0] - 0.01
    return LimitAvoidance(limits), q


def _joint_guard(r: Robots) -> tuple[Task, np.ndarray]:
    from sparedof.tasks import JointGuard

    guard = JointGuard(r.arm4dof, probe=0.05)
    q = r.rig_q.copy()
    for k in range(12):  # joint 2 commanded but never moving: held (its probe is e)
        guard.observe(State(-10.0 + 0.01 * k, q))
        guard.commanded(np.array([0.0, 0.5, 0.0, 0.0]))
    assert guard.stuck.tolist() == [False, True, False, False]
    return guard, q


#: by class name (a task type that moves to another module keeps its entry)
FACTORIES: dict[str, Case] = {
    "LinearTask": Case(_linear),
    "Posture": Case(_posture),
    "FrameTask": Case(_frame_pose),
    "ModelVisualServo": Case(_model_servo),
    "AdaptiveVisualServo": Case(_adaptive_servo),
    "Probe": Case(_probe, kind="velocity"),
    "AlternatingDither": Case(_dither),
    "Switchable": Case(_switchable),
    "LimitAvoidance": Case(_limit_avoidance),
    "JointGuard": Case(_joint_guard, kind="velocity"),
}


# ----------------------------------------------------------------- discovery
def _import_all() -> None:
    """Import every sparedof module (but the browser viewers), so every task type exists."""
    for info in pkgutil.walk_packages(sparedof.__path__, "sparedof."):
        if not info.name.startswith(("sparedof.viz", "sparedof.plots")):
            importlib.import_module(info.name)


def task_types() -> list[type[Task]]:
    """Every subclass of Task defined in a sparedof module."""
    _import_all()
    found: list[type[Task]] = []
    todo: list[type[Task]] = [Task]
    while todo:
        cls = todo.pop()
        for sub in cls.__subclasses__():
            todo.append(sub)
            if sub.__module__.startswith("sparedof.") and sub not in found:
                found.append(sub)
    return sorted(found, key=_key)


def _key(cls: type) -> str:
    return f"{cls.__module__}.{cls.__qualname__}"


@pytest.fixture(scope="module")
def robots(arm4dof: Robot, panda: Robot) -> Robots:
    return Robots(arm4dof, panda)


def _case(cls: type[Task]) -> Case:
    twins = [_key(c) for c in task_types() if c.__name__ == cls.__name__]
    if len(twins) > 1:
        pytest.fail(f"two task types are called {cls.__name__}: {twins}; rename one")
    case = FACTORIES.get(cls.__name__)
    if case is None:
        pytest.fail(
            f"no factory for the task type {_key(cls)}: add an entry "
            f"{cls.__name__!r} to FACTORIES in tests/test_task_jacobians.py "
            "(how to build it on a real robot, and at which q)"
        )
    return case


def _step(task: Task, t: float, q: np.ndarray) -> tuple[State, np.ndarray]:
    """One control step as the stack runs it: observe, then the error."""
    state = State(t, np.array(q, dtype=float))
    task.observe(state)
    return state, np.array(task.error(state), dtype=float)


# ----------------------------------------------------------------- checks
def test_every_task_type_is_found() -> None:
    names = {c.__name__ for c in task_types()}
    assert {"Posture", "FrameTask", "Probe", "AdaptiveVisualServo", "Switchable"} <= names
    stale = sorted(set(FACTORIES) - names)
    assert not stale, f"FACTORIES has entries for task types that no longer exist: {stale}"


def finite_differences(task: Task, q: np.ndarray, kind: str) -> tuple[np.ndarray, np.ndarray]:
    """(J at q, (e(q − h uᵢ) − e(q + h uᵢ)) / 2h column by column)."""
    state, e0 = _step(task, 0.0, q)
    J = np.array(task.jacobian(state), dtype=float)
    n = q.shape[0]
    assert J.shape == (e0.shape[0], n), f"J is {J.shape}, e is {e0.shape}"
    assert np.isfinite(e0).all()
    fd = np.zeros_like(J)
    t = 0.0
    for i in range(n):
        du = np.zeros(n)
        du[i] = H
        # a position task: each evaluation a new step; a velocity reference: the same t
        t_minus, t_plus = (t + T_STEP, t + 2 * T_STEP) if kind == "position" else (0.0, 0.0)
        _, e_minus = _step(task, t_minus, q - du)
        _, e_plus = _step(task, t_plus, q + du)
        t += 2 * T_STEP
        fd[:, i] = (e_minus - e_plus) / (2 * H)
    return J, fd


def _agrees(J: np.ndarray, fd: np.ndarray) -> bool:
    return bool(np.allclose(J, fd, rtol=1e-5, atol=1e-6 * max(1.0, float(np.abs(J).max()))))


@pytest.mark.parametrize("cls", task_types(), ids=_key)
def test_jacobian_matches_finite_differences(cls: type[Task], robots: Robots) -> None:
    case = _case(cls)
    task, q = case.build(robots)
    assert type(task) is cls
    J, fd = finite_differences(task, q, case.kind)
    if case.kind == "position":
        worst = float(np.abs(J - fd).max())
        assert _agrees(J, fd), f"{_key(cls)}: |J − FD| up to {worst:.3g}\nJ={J}\nFD={fd}"
    else:
        np.testing.assert_array_equal(fd, 0.0, err_msg=f"{_key(cls)}: e depends on q")
        again = State(0.0, np.array(q + 1e-3))
        np.testing.assert_array_equal(task.jacobian(again), J, err_msg=f"{_key(cls)}: J(q)")


def test_the_harness_catches_a_wrong_jacobian(robots: Robots) -> None:
    from sparedof.tasks import LinearTask

    A = np.random.default_rng(2).normal(size=(2, 7))
    right = LinearTask(A, lambda s: -A @ s.q)
    flipped = LinearTask(-A, lambda s: -A @ s.q)  # the sign convention got wrong
    one_off = LinearTask(A + np.eye(2, 7) * 1e-3, lambda s: -A @ s.q)
    assert _agrees(*finite_differences(right, robots.panda_q, "position"))
    assert not _agrees(*finite_differences(flipped, robots.panda_q, "position"))
    assert not _agrees(*finite_differences(one_off, robots.panda_q, "position"))


@pytest.mark.parametrize("cls", task_types(), ids=_key)
def test_returned_arrays_are_read_only_and_kept(cls: type[Task], robots: Robots) -> None:
    case = _case(cls)
    if case.readonly_owner is not None:
        pytest.xfail(f"{_key(cls)} still returns writable buffers ({case.readonly_owner}'s file)")
    task, q = case.build(robots)
    s0 = State(0.0, np.array(q, dtype=float))
    task.observe(s0)
    first = {"error": task.error(s0), "jacobian": task.jacobian(s0)}
    N = task.null_space(s0)
    if N is not None:
        first["null_space"] = N
    kept = {k: np.array(v) for k, v in first.items()}
    s1 = State(T_STEP, np.array(q, dtype=float) + 0.01 * np.arange(1, q.shape[0] + 1))
    task.observe(s1)
    task.error(s1), task.jacobian(s1), task.null_space(s1)
    for name, value in first.items():
        assert isinstance(value, np.ndarray), f"{_key(cls)}.{name} returned {type(value)}"
        assert not value.flags.writeable, f"{_key(cls)}.{name} returned a writable array"
        np.testing.assert_array_equal(value, kept[name], err_msg=f"{_key(cls)}.{name} changed")


def test_a_task_type_without_a_factory_fails_with_a_message(robots: Robots) -> None:
    class Unlisted(Task):
        pass

    with pytest.raises(pytest.fail.Exception, match="add an entry 'Unlisted' to FACTORIES"):
        _case(Unlisted)
