"""Simulation: the run loop of a velocity-controlled plant driven by a task stack.

Per control step k (t_k = k·Δt) the loop

1. applies the events due at t_k (:class:`~sparedof.sim.events.TaskSwitch`,
   :class:`~sparedof.sim.events.JointFault`);
2. asks the stack for a command, ``u_k = stack.solve(State(t_k, q_k), Δt)``
   (adaptive tasks update their estimators from the new measurement there);
3. records t_k, q_k, u_k, every task's ``metrics()`` (plus ``points_world`` and
   ``targets_world`` (P, 3) for the tasks with a :class:`~sparedof.sim.truth.TaskTruth`)
   and every task's new ``detections``;
4. moves the plant: q_{k+1} = q_k + clip(u_k)·Δt, faulty joints overriding their command.

The controller sees ``State(t, q)`` and whatever its sensors return, nothing else.

Example::

    rig = sd.paper_rig()
    truth = [sd.TaskTruth("servo", rig.features, rig.target)]
    log = sd.Simulation(rig.robot, stack, dt=0.033, q0=rig.q0, truth=truth).run(50.0)
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterable, Mapping, Sequence
from typing import TYPE_CHECKING, Any, Literal, Protocol

import numpy as np

from sparedof.checks import positive
from sparedof.errors import (
    ConfigurationError,
    JointNotFound,
    NotVisibleError,
    ShapeError,
    check_finite,
)
from sparedof.log import Detection, Log, LogRecorder
from sparedof.sim.events import Event, JointFault, JointRepair, Schedule, describe, pop_due
from sparedof.sim.latch_watch import LatchWatch
from sparedof.sim.null_turn import NullTurn
from sparedof.sim.plant import Plant
from sparedof.sim.progress import Progress
from sparedof.sim.truth import (
    TaskTruth,
    cameras_of,
    check_truth,
    final_subspaces,
    spared_by_levels,
)
from sparedof.tasks.base import State, Task

if TYPE_CHECKING:
    from sparedof.robot import Robot

__all__ = ["Controller", "NotVisiblePolicy", "Simulation"]

NotVisiblePolicy = Literal["raise", "stop"]


class Controller(Protocol):
    """What the simulator drives: a :class:`~sparedof.resolve.Stack` is one."""

    @property
    def tasks(self) -> Sequence[Task]: ...  # every task, highest priority first

    def solve(self, state: State, dt: float) -> np.ndarray: ...  # (n,) rad/s | m/s


class Simulation:
    """A velocity-controlled robot driven by a task stack, step by step.

    Args:
        robot: the simulated robot (its ``nv``, ``v_max``, ``joint_names``,
            ``joint_index`` and ``describe()`` are used).
        stack: the controller (a ``Stack``: ``solve(state, dt) -> (n,)``, ``tasks``).
        dt: control period Δt, s.
        q0: (n,) initial joint positions, rad | m.
        events: scheduled ``TaskSwitch`` and ``JointFault`` events.
        truth: the ground truth behind the tasks, for the log and the reports only
            (:class:`TaskTruth`: true features, world target). Without it the log
            has no world points, no cameras and no true null space.
        viz: show the run live in meshcat (``sparedof.viz.LiveView``, on 127.0.0.1;
            its URL is printed), in real time. The view stays open after the run
            (``sim.live``) until the process exits.
        meta: extra JSON-serialisable description stored in ``log.meta``
            (the scenario name and parameters, the target path ...).
        on_not_visible: what a point going behind a camera does: ``"raise"``
            (``NotVisibleError``), or ``"stop"``: the run ends early, the log keeps
            the steps done and ``meta["stopped"]`` says why.
        log_every: keep one step in ``log_every`` in the log (a positive integer; the
            tasks' metrics are computed on those steps only). However long the run, the
            log is held in bounded memory (``sparedof.log.LogRecorder`` spools a large
            one to disk); a run whose log fits neither is refused at its first step.

    Attributes:
        robot, stack, dt, q0, n, meta, on_not_visible, log_every: as given (q0 a
            checked copy).
        events: the events, checked, earliest first.
        truth: ``{task name: TaskTruth}``, in stack order.
        live: the ``LiveView`` of the last run with ``viz=True`` (None before).

    Raises:
        ConfigurationError: dt <= 0, log_every not a positive integer, an event of an
            unknown mode or time < 0, a switch of a task that is not ``Switchable``,
            an unknown ``on_not_visible``, or a truth entry that is not a TaskTruth.
        ShapeError: q0 is not of length n.
        NonFiniteError: q0 holds NaN or inf.
        JointNotFound: a fault names an unknown joint.
        NameNotFound: a switch or a truth entry names a task the stack does not have.
    """

    def __init__(
        self,
        robot: Robot,
        stack: Controller,
        dt: float,
        q0: Sequence[float] | np.ndarray,
        events: Iterable[Event] = (),
        truth: Iterable[TaskTruth] = (),
        viz: bool = False,
        meta: Mapping[str, Any] | None = None,
        on_not_visible: NotVisiblePolicy = "raise",
        log_every: int = 1,
    ) -> None:
        if not (math.isfinite(dt) and dt > 0.0):
            raise ConfigurationError(f"dt must be a finite period > 0 s, got {dt}")
        n = int(robot.nv)
        q0 = np.array(q0, dtype=float)
        if q0.shape != (n,):
            raise ShapeError("q0", (n,), q0.shape)
        check_finite("q0", q0)
        if on_not_visible not in ("raise", "stop"):
            raise ConfigurationError(
                f"on_not_visible must be 'raise' or 'stop', got {on_not_visible!r}"
            )
        self.robot = robot
        self.stack = stack
        self.dt = float(dt)
        self.q0 = q0
        self.n = n
        self.viz = bool(viz)
        self.live: Any = None  # the LiveView of the last run with viz=True
        self.meta: dict[str, Any] = dict(meta or {})
        self.on_not_visible = on_not_visible
        self.log_every = positive("log_every", log_every, integer=True)
        self.truth = check_truth(truth, self.tasks)
        self._schedule = Schedule(events, self.tasks, self._joint_index)
        self.events: list[Event] = self._schedule.events

    @property
    def tasks(self) -> list[Task]:
        """The tasks of the stack, in priority order."""
        return list(self.stack.tasks)

    def _joint_index(self, joint: str | int) -> int:
        if isinstance(joint, str):
            return int(self.robot.joint_index(joint))
        if isinstance(joint, (int, np.integer)) and 0 <= int(joint) < self.n:
            return int(joint)
        raise JointNotFound(str(joint), list(self.robot.joint_names), context="the robot")

    # ------------------------------------------------------------------ run
    def run(self, duration: float, progress: bool | None = None) -> Log:
        """Simulate ``duration`` seconds and return the recorded :class:`Log`.

        Each call starts the plant again at ``q0``, but the tasks keep their state
        (an adaptive task's estimate, its latched redundancy): build a new stack to
        start afresh, or call again to see what a trained controller does.

        Args:
            duration: simulated time, s; the run has round(duration / dt) steps.
            progress: None: a progress bar on stderr when it is a terminal;
                False: none; True: always.

        Raises:
            ConfigurationError: duration <= 0 or shorter than one period dt; at the
                first step, a log that fits neither memory nor the spool disk.
            NotVisibleError: a feature point went behind a camera (unless
                ``on_not_visible="stop"``).
            ShapeError: the stack's command is not (n,).
        """
        if not (math.isfinite(duration) and duration > 0.0):
            raise ConfigurationError(f"duration must be a finite time > 0 s, got {duration}")
        if duration < self.dt:
            raise ConfigurationError(
                f"duration {duration:g} s is shorter than one control period dt = {self.dt:g} s"
            )
        steps = max(1, round(duration / self.dt))
        tasks, dt = self.tasks, self.dt
        meta = self._meta()
        names = list(self.robot.joint_names)
        rec = LogRecorder(self.n, steps, joint_names=names, meta=meta, every=self.log_every)
        bar = Progress(steps, label=str(meta.get("name", "sim")), enabled=progress)
        self.live = live = self._live_view() if self.viz else None
        live_every = max(1, round(1.0 / (30.0 * dt)))
        plant = self._plant()
        queue = self._schedule.pending()
        seen = {t.name: len(t.detections) for t in tasks}
        watch = LatchWatch(tasks, self.truth)  # the truth's view while latched, reports only
        turn = NullTurn(tasks, self.truth)  # how fast the truth's null space turns, reports only
        wall0 = time.perf_counter()
        stopped: str | None = None
        for k in range(steps):
            t = k * dt
            self._apply(pop_due(queue, t), plant)
            try:
                cmd = self._command(State(t, plant.q.copy()))
            except NotVisibleError as exc:
                if self.on_not_visible == "raise":
                    raise
                stopped = f"t = {t:.3f} s: {exc}"
                break
            metrics = self._metrics(tasks, plant.q, t) if rec.next_kept else None
            rec.record(t, plant.q, cmd, metrics)
            _record_detections(rec, tasks, seen, k, t)
            now = State(t, plant.q)  # the truth's views, for reports only
            self._watch(watch, k, now, plant)
            turn.observe(k, now, ~plant.faulty if plant.any_faulty else None)
            plant.move(cmd, dt)
            if live is not None and k % live_every == 0:
                self._show(live, plant.q, t)
                # a live view runs in real time: otherwise 50 s would flash past in 0.4 s
                ahead = wall0 + t + dt - time.perf_counter()
                if ahead > 0:
                    time.sleep(ahead)
            bar.update(k + 1)
        bar.close()
        return self._finish(rec, tasks, wall0, stopped, (watch, turn), plant.faulty)

    # ------------------------------------------------------------------ one step
    def _apply(self, due: list[Event], plant: Plant) -> None:
        for ev in due:
            if isinstance(ev, JointFault):
                j = self._joint_index(ev.joint)
                if ev.mode == "free" and ev.velocity == 0.0 and plant.can_unpower:
                    plant.unpower(j, ev.friction)
                else:
                    plant.fault(j, 0.0 if ev.mode == "lock" else ev.velocity)
            elif isinstance(ev, JointRepair):
                plant.repair(self._joint_index(ev.joint))
            else:
                self._schedule.switch(ev)

    def _watch(self, watch: LatchWatch, k: int, state: State, plant: Plant) -> None:
        """The truth's check of the latched directions (after a fault: on the joints
        that move, against what the stack spares)."""
        if not plant.any_faulty:
            watch.observe(k, state)
            return
        spared = {name: room for name, (room, _, _) in spared_by_levels(self.stack).items()}
        watch.observe(k, state, moving=~plant.faulty, spared=spared)

    def _plant(self) -> Plant:
        """The plant, with the dynamics of unpowered joints when a fault may need them."""
        v_max = np.asarray(getattr(self.robot, "v_max", np.full(self.n, np.inf)))
        dynamics = None
        free = any(isinstance(e, JointFault) and e.mode == "free" for e in self.events)
        if free and hasattr(self.robot, "model"):
            from sparedof.sim.unpowered import UnpoweredDynamics

            dynamics = UnpoweredDynamics(self.robot)
        return Plant(self.q0, v_max, dynamics)

    def _command(self, state: State) -> np.ndarray:
        cmd = np.asarray(self.stack.solve(state, self.dt), dtype=float)
        if cmd.shape != (self.n,):
            raise ShapeError("stack command", (self.n,), cmd.shape)
        return cmd

    def _metrics(self, tasks: list[Task], q: np.ndarray, t: float) -> dict[str, dict[str, Any]]:
        out: dict[str, dict[str, Any]] = {}
        for task in tasks:
            m = dict(task.metrics())
            truth = self.truth.get(task.name)
            if truth is not None:
                m.update(truth.world(q, t))
            out[task.name] = m
        return out

    def _finish(
        self,
        rec: LogRecorder,
        tasks: list[Task],
        wall0: float,
        stopped: str | None,
        truth_views: tuple[LatchWatch, NullTurn],
        faulty: np.ndarray,
    ) -> Log:
        log = rec.finish()
        log.meta["wall_time_s"] = time.perf_counter() - wall0
        log.meta["steps"] = rec.steps  # control steps (the log keeps 1 in log_every)
        if len(log):
            last = State(float(log.t[-1]), log.q[-1])
            log.meta["final"] = final_subspaces(
                tasks, self.truth, last, spared=spared_by_levels(self.stack), moving=~faulty
            )
            for view in truth_views:
                for name, checks in view.results().items():
                    log.meta["final"].setdefault(name, {}).update(checks)
        if stopped is not None:
            log.meta["stopped"] = stopped
        return log

    # ------------------------------------------------------------------ helpers
    def _meta(self) -> dict[str, Any]:
        meta: dict[str, Any] = {"dt": self.dt, "q0": self.q0.tolist()}
        describe_robot = getattr(self.robot, "describe", None)
        if callable(describe_robot):
            meta["robot"] = describe_robot()
        cameras: list[Any] = []
        for cam in cameras_of(self.truth.values()):
            d = getattr(cam, "describe", None)
            desc = d() if callable(d) else None
            if desc is not None and desc not in cameras:
                cameras.append(desc)
        if cameras:
            meta["cameras"] = cameras
        meta["events"] = [describe(e) for e in self.events]
        meta.update(self.meta)
        return meta

    def _live_view(self) -> Any:
        from sparedof import viz

        cams = cameras_of(self.truth.values())
        return viz.LiveView(self.robot, cameras=cams, path=self.meta.get("path"))

    def _show(self, live: Any, q: np.ndarray, t: float) -> None:
        """Draw q and the first task with features and a target (its detected directions)."""
        for name, truth in self.truth.items():
            if truth.features is not None and truth.target is not None:
                world = truth.world(q, t)
                task = next(task for task in self.tasks if task.name == name)
                directions = task.null_space(State(t, q.copy()))
                live.update(
                    q,
                    points=world["points_world"],
                    targets=world["targets_world"],
                    directions=directions,
                )
                return
        live.update(q, points=None, targets=None, directions=None)


def _record_detections(
    rec: LogRecorder, tasks: list[Task], seen: dict[str, int], k: int, t: float
) -> None:
    """Log the detection events the tasks made this step, stamped with step k and time t."""
    for task in tasks:
        events = task.detections
        if len(events) == seen[task.name]:
            continue
        for ev in events[seen[task.name] :]:
            rec.detection(
                Detection(
                    task=task.name,
                    step=k,
                    t=t,
                    kind=str(ev.kind),
                    directions=np.array(ev.directions),
                )
            )
        seen[task.name] = len(events)
