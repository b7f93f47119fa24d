"""Simulation: a velocity-controlled plant, simulated sensors, scheduled events, the run loop.

The plant is kinematic, as in the paper: every control period Δt the joints move by
θ ← θ + u·Δt, with u the stack's command clipped to the robot's velocity limits.
Pinocchio is the ground truth. It simulates the sensors (:class:`FeatureSensor` is
the simulated stereo camera) and is used for reports; the controller sees only
``tasks.base.State(t, q)`` and whatever its sensors return.

Per control step k (t_k = k·Δt) the loop

1. applies the events due at t_k (:class:`TaskSwitch`, :class:`JointFault`);
2. asks the stack for a command, ``u_k = stack.solve(State(t_k, q_k), Δt)``
   (adaptive tasks update their estimators from the new measurement there);
3. records t_k, q_k, u_k and every task's ``metrics()`` (plus ``points_world`` and
   ``targets_world`` (P, 3) for visual-servo tasks, for playback) and new detections;
4. moves the plant: q_{k+1} = q_k + clip(u_k)·Δt, with faulty joints overriding
   their command.

Example::

    rig = sd.paper_rig()
    sim = sd.Simulation(rig.robot, stack, dt=0.033, q0=rig.q0)
    log = sim.run(duration=50.0)
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from sparedof.errors import (
    ConfigurationError,
    JointNotFound,
    NameNotFound,
    NotVisibleError,
    ShapeError,
    check_finite,
)
from sparedof.latch_watch import LatchWatch
from sparedof.log import Detection, Log, LogRecorder
from sparedof.tasks.base import State, Task

__all__ = [
    "FeatureSensor",
    "JointFault",
    "Progress",
    "Simulation",
    "Switchable",
    "TaskSwitch",
    "true_null_space",
]


class _Features(Protocol):
    size: int

    def value(self, q: np.ndarray) -> np.ndarray: ...


# --------------------------------------------------------------------------- sensors
class FeatureSensor:
    """The simulated camera: image features of the true robot, with optional noise.

    It computes the features from Pinocchio's forward kinematics (the truth), then
    adds zero-mean Gaussian pixel noise and rounds to a pixel grid if asked. An
    adaptive task only ever sees this output.

    Args:
        features: an ``ImageFeatures`` (``value(q) -> (m,)`` px, ``size``).
        noise_px: standard deviation of the additive pixel noise, px (0: none).
        quantize_px: pixel grid step, px (e.g. 1.0 for integer pixels); None: none.
        seed: seed of the noise generator, so runs are reproducible.

    Raises:
        ConfigurationError: ``noise_px < 0`` or ``quantize_px <= 0``.
    """

    def __init__(
        self,
        features: _Features,
        noise_px: float = 0.0,
        quantize_px: float | None = None,
        seed: int | None = 0,
    ) -> None:
        if not (math.isfinite(noise_px) and noise_px >= 0.0):
            raise ConfigurationError(f"noise_px must be a finite value >= 0 px, got {noise_px}")
        if quantize_px is not None and not (math.isfinite(quantize_px) and quantize_px > 0.0):
            raise ConfigurationError(f"quantize_px must be > 0 px or None, got {quantize_px}")
        self.features = features
        self.noise_px = float(noise_px)
        self.quantize_px = None if quantize_px is None else float(quantize_px)
        self._rng = np.random.default_rng(seed)

    @property
    def size(self) -> int:
        """Number of measured values m (2 per point per camera)."""
        return int(self.features.size)

    def __call__(self, state: Any) -> np.ndarray:
        """Measure the features at ``state.q``, px.

        Raises:
            NotVisibleError: a point is behind a camera (no pixel exists for it).
        """
        x = np.asarray(self.features.value(state.q), dtype=float)
        if not np.all(np.isfinite(x)):
            raise NotVisibleError(f"features at q={np.asarray(state.q).tolist()} are not finite")
        if self.noise_px > 0.0:
            x = x + self._rng.normal(0.0, self.noise_px, size=x.shape)
        if self.quantize_px is not None:
            x = np.round(x / self.quantize_px) * self.quantize_px
        return x


# --------------------------------------------------------------------------- events
@dataclass(frozen=True)
class TaskSwitch:
    """Switch a task on (or off) at time ``t``.

    A task that is off neither acts nor takes any room from the tasks below. The
    task must be switchable: wrap it in :class:`Switchable` when building the stack
    (or use a stack with ``set_active(name, on)``).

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
            actuator is unpowered and the joint moves at ``velocity`` (rad/s | m/s)
            whatever it is commanded (0: it rests, as an unloaded passive joint would;
            non-zero: a back-driven or runaway joint).
        velocity: the free joint's velocity, rad/s | m/s (``"free"`` only).
    """

    t: float
    joint: str | int
    mode: str = "lock"
    velocity: float = 0.0


Event = TaskSwitch | JointFault


class Switchable(Task):
    """A task that events can switch on and off (see :class:`TaskSwitch`).

    While off, it reports a zero error and a zero Jacobian of the inner task's size,
    so its level commands nothing and leaves the whole free space to the levels
    below. It keeps observing, so an adaptive task goes on learning from the motion
    the other tasks cause. Other attributes (``estimator``, ``detections`` ...) are
    the inner task's.

    Args:
        task: the task to wrap (its name, gain, weight and damping are kept).
        on: whether it starts switched on.
    """

    def __init__(self, task: Task, on: bool = True) -> None:
        super().__init__(task.name, task.gain, task.weight, task.damping)
        self.inner = task
        self.active = bool(on)
        self._zero_e: np.ndarray | None = None
        self._zero_j: np.ndarray | None = None

    def __getattr__(self, name: str) -> Any:
        if name == "inner":  # not set yet (copy, pickle): no recursion
            raise AttributeError(name)
        return getattr(self.inner, name)

    def set_active(self, on: bool) -> None:
        """Switch the task on (True) or off (False)."""
        self.active = bool(on)

    @property
    def size(self) -> int | None:
        return self.inner.size

    def observe(self, state: State) -> None:
        self.inner.observe(state)

    def error(self, state: State) -> np.ndarray:
        if self.active:
            return self.inner.error(state)
        e = self.inner.error(state)
        if self._zero_e is None or self._zero_e.shape != np.shape(e):
            self._zero_e = np.zeros(np.shape(e))
        return self._zero_e

    def jacobian(self, state: State) -> np.ndarray:
        if self.active:
            return self.inner.jacobian(state)
        j = self.inner.jacobian(state)
        if self._zero_j is None or self._zero_j.shape != np.shape(j):
            self._zero_j = np.zeros(np.shape(j))
        return self._zero_j

    def null_space(self, state: State) -> np.ndarray | None:
        # off: None lets the stack derive the free space from the zero Jacobian (all of it)
        return self.inner.null_space(state) if self.active else None

    def metrics(self) -> dict[str, Any]:
        out = dict(self.inner.metrics())
        out["active"] = 1.0 if self.active else 0.0
        return out


_FAULT_MODES = ("lock", "free")


# --------------------------------------------------------------------------- progress
class Progress:
    """A one-line progress bar on stderr, drawn only when stderr is a terminal.

    Args:
        total: number of steps.
        label: text before the bar.
        enabled: None: on when stderr is a terminal; True/False to force.
    """

    def __init__(self, total: int, label: str = "", enabled: bool | None = None) -> None:
        stream = sys.stderr
        self.enabled = bool(stream.isatty()) if enabled is None else bool(enabled)
        self.total = max(1, total)
        self.label = label
        self._stream = stream
        self._last = -1.0
        self._t0 = time.perf_counter()

    def update(self, done: int) -> None:
        """Redraw if at least 1% more is done (cheap when disabled)."""
        if not self.enabled:
            return
        frac = min(1.0, done / self.total)
        if frac - self._last < 0.01 and done < self.total:
            return
        self._last = frac
        width = 30
        filled = round(frac * width)
        elapsed = time.perf_counter() - self._t0
        bar = "#" * filled + "-" * (width - filled)
        self._stream.write(f"\r{self.label} [{bar}] {100 * frac:5.1f}% {elapsed:5.1f} s")
        self._stream.flush()

    def close(self) -> None:
        """End the line."""
        if self.enabled:
            self.update(self.total)
            self._stream.write("\n")
            self._stream.flush()


# --------------------------------------------------------------------------- simulation
class Simulation:
    """A velocity-controlled robot driven by a task stack, step by step.

    Args:
        robot: the simulated robot (a ``sparedof.Robot``: ``nv``, ``v_max``,
            ``joint_names``, ``joint_index``, ``describe()``).
        stack: the controller (``solve(state, dt) -> (n,)``, ``tasks``).
        dt: control period Δt, s.
        q0: (n,) initial joint positions, rad | m.
        events: scheduled :class:`TaskSwitch` and :class:`JointFault` events.
        viz: show the run live in meshcat (``sparedof.viz.LiveView``, on 127.0.0.1;
            its URL is printed), in real time. The view stays open after the run
            (``sim.live``) until the process exits.
        meta: extra JSON-serialisable description stored in ``log.meta``
            (the scenario name and parameters, the target path, the cameras ...).
        on_not_visible: what a point going behind a camera does: ``"raise"``
            (``NotVisibleError``), or ``"stop"``: the run ends early, the log keeps
            the steps done and ``meta["stopped"]`` says why.

    Raises:
        ConfigurationError: dt <= 0, an event of an unknown mode or time < 0, or
            an unknown ``on_not_visible``.
        ShapeError: q0 is not of length n.
        JointNotFound: a fault names an unknown joint.
        NameNotFound: a switch names a task the stack does not have.
    """

    def __init__(
        self,
        robot: Any,
        stack: Any,
        dt: float,
        q0: Sequence[float] | np.ndarray,
        events: Iterable[Event] = (),
        viz: bool = False,
        meta: Mapping[str, Any] | None = None,
        on_not_visible: str = "raise",
    ) -> None:
        if not (math.isfinite(dt) and dt > 0.0):
            raise ConfigurationError(f"dt must be a finite period > 0 s, got {dt}")
        n = int(robot.nv)
        q0 = np.array(q0, dtype=float)
        if q0.shape != (n,):
            raise ShapeError("q0", (n,), q0.shape)
        check_finite("q0", q0)
        self.robot = robot
        self.stack = stack
        self.dt = float(dt)
        self.q0 = q0
        self.n = n
        self.viz = bool(viz)
        self.live: Any = None  # the LiveView of the last run with viz=True
        self.meta: dict[str, Any] = dict(meta or {})
        if on_not_visible not in ("raise", "stop"):
            raise ConfigurationError(
                f"on_not_visible must be 'raise' or 'stop', got {on_not_visible!r}"
            )
        self.on_not_visible = on_not_visible
        self.events: list[Event] = sorted(self._check_events(events), key=lambda e: e.t)
        v_max = np.asarray(getattr(robot, "v_max", np.full(n, np.inf)), dtype=float)
        self._v_max = np.where(np.isfinite(v_max) & (v_max > 0), v_max, np.inf)

    # ------------------------------------------------------------------ checks
    @property
    def tasks(self) -> list[Any]:
        """The tasks of the stack, in priority order."""
        return list(_stack_tasks(self.stack))

    def _check_events(self, events: Iterable[Event]) -> list[Event]:
        checked: list[Event] = []
        names = [t.name for t in _stack_tasks(self.stack)]
        for ev in events:
            if not (isinstance(ev.t, (int, float)) and math.isfinite(ev.t) and ev.t >= 0):
                raise ConfigurationError(f"event time must be a finite t >= 0 s, got {ev.t!r}")
            if isinstance(ev, JointFault):
                if ev.mode not in _FAULT_MODES:
                    raise ConfigurationError(
                        f"joint fault mode {ev.mode!r} unknown; valid modes: {list(_FAULT_MODES)}"
                    )
                self._joint_index(ev.joint)
            elif isinstance(ev, TaskSwitch):
                if ev.task not in names:
                    raise NameNotFound(ev.task, names, context="the stack's tasks")
                task = next(t for t in _stack_tasks(self.stack) if t.name == ev.task)
                if not (isinstance(task, Switchable) or hasattr(self.stack, "set_active")):
                    raise ConfigurationError(
                        f"task {ev.task!r} cannot be switched: wrap it in "
                        "sparedof.sim.Switchable(task) when building the stack"
                    )
            else:
                raise ConfigurationError(
                    f"unknown event {ev!r}; expected a TaskSwitch or a JointFault"
                )
            checked.append(ev)
        return checked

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
            ConfigurationError: duration <= 0.
            NotVisibleError: a feature point went behind a camera (unless
                ``on_not_visible="stop"``).
        """
        if not (math.isfinite(duration) and duration > 0.0):
            raise ConfigurationError(f"duration must be a finite time > 0 s, got {duration}")
        steps = max(1, round(duration / self.dt))
        tasks = self.tasks
        dt = self.dt
        n = self.n
        meta = self._meta()
        rec = LogRecorder(n, steps, joint_names=list(self.robot.joint_names), meta=meta)
        bar = Progress(steps, label=str(meta.get("name", "sim")), enabled=progress)
        live = self._live_view() if self.viz else None
        self.live = live
        live_every = max(1, round(1.0 / (30.0 * dt)))

        q = self.q0.copy()
        u = np.zeros(n)
        v_max = self._v_max
        overridden = np.zeros(n, dtype=bool)  # joints whose command the plant ignores
        forced = np.zeros(n)  # their velocity
        pending = list(self.events)
        seen = {t.name: len(_detection_events(t)) for t in tasks}
        extras = [(t, _world_points_of(t)) for t in tasks]
        watch = LatchWatch(tasks, _features_of)  # the truth's view, for the report only
        wall0 = time.perf_counter()
        stopped: str | None = None
        for k in range(steps):
            t = k * dt
            while pending and pending[0].t <= t + 1e-9:
                ev = pending.pop(0)
                if isinstance(ev, JointFault):
                    j = self._joint_index(ev.joint)
                    overridden[j] = True
                    forced[j] = 0.0 if ev.mode == "lock" else ev.velocity
                else:
                    _switch(self.stack, ev.task, ev.on)
            state = State(t, q.copy())
            try:
                cmd = np.asarray(self.stack.solve(state, dt), dtype=float)
            except NotVisibleError as exc:
                if self.on_not_visible == "raise":
                    raise
                stopped = f"t = {t:.3f} s: {exc}"
                break
            if cmd.shape != (n,):
                raise ShapeError("stack command", (n,), cmd.shape)
            metrics: dict[str, dict[str, Any]] = {}
            for task, world in extras:
                m = dict(task.metrics())
                if world is not None:
                    m["points_world"] = world[0](q)
                    m["targets_world"] = world[1](t)
                metrics[task.name] = m
            rec.record(t, q, cmd, metrics)
            watch.observe(k, t, q)
            for task in tasks:
                events = _detection_events(task)
                if len(events) != seen[task.name]:
                    for ev in events[seen[task.name] :]:
                        rec.detection(
                            Detection(
                                task=task.name,
                                step=k,
                                t=t,
                                kind=str(getattr(ev, "kind", "detect")),
                                directions=np.array(getattr(ev, "directions", np.zeros((n, 0)))),
                            )
                        )
                    seen[task.name] = len(events)
            np.clip(cmd, -v_max, v_max, out=u)
            if overridden.any():
                u[overridden] = forced[overridden]
            q += u * dt
            if live is not None and k % live_every == 0:
                _live_update(live, q, extras, t)
                # a live view runs in real time: otherwise 50 s would flash past in 0.4 s
                ahead = wall0 + t + dt - time.perf_counter()
                if ahead > 0:
                    time.sleep(ahead)
            bar.update(k + 1)
        bar.close()
        log = rec.finish()
        log.meta["wall_time_s"] = time.perf_counter() - wall0
        log.meta["steps"] = len(log)
        if len(log):
            log.meta["final"] = _final_subspaces(tasks, log.q[-1], watch.results())
        if stopped is not None:
            log.meta["stopped"] = stopped
        return log

    # ------------------------------------------------------------------ helpers
    def _meta(self) -> dict[str, Any]:
        meta: dict[str, Any] = {"dt": self.dt, "q0": self.q0.tolist()}
        describe = getattr(self.robot, "describe", None)
        if callable(describe):
            meta["robot"] = describe()
        cameras = []
        for task in _stack_tasks(self.stack):
            feats = _features_of(task)
            for cam in getattr(feats, "cameras", ()) or ():
                d = getattr(cam, "describe", None)
                if callable(d):
                    desc = d()
                    if desc not in cameras:
                        cameras.append(desc)
        if cameras:
            meta["cameras"] = cameras
        meta["events"] = [
            {"type": type(e).__name__, **{k: getattr(e, k) for k in e.__dataclass_fields__}}
            for e in self.events
        ]
        meta.update(self.meta)
        return meta

    def _live_view(self) -> Any:
        from sparedof import viz

        cams: list[Any] = []
        for task in _stack_tasks(self.stack):
            cams.extend(getattr(_features_of(task), "cameras", ()) or ())
        return viz.LiveView(self.robot, cameras=cams, path=self.meta.get("path"))


# --------------------------------------------------------------------------- duck typing
def _stack_tasks(stack: Any) -> list[Any]:
    """Every task in the stack, flattening levels."""
    out: list[Any] = []
    for item in getattr(stack, "tasks", ()):
        inner = getattr(item, "tasks", None)
        if inner is not None and not hasattr(item, "error"):
            out.extend(inner)
        else:
            out.append(item)
    return out


def _features_of(task: Any) -> Any:
    """The ImageFeatures behind a visual-servo task (adaptive or model-based), or None."""
    feats = getattr(task, "features", None)
    if feats is None:
        feats = getattr(getattr(task, "sensor", None), "features", None)
    return feats if hasattr(feats, "points_world") else None


def _world_points_of(
    task: Any,
) -> tuple[Callable[[np.ndarray], np.ndarray], Callable[[float], np.ndarray]] | None:
    """(q -> points (P,3), t -> targets (P,3)) for a visual-servo task with a world target."""
    feats = _features_of(task)
    target_points = getattr(getattr(task, "target", None), "points", None)
    if feats is None or not callable(target_points):
        return None
    return feats.points_world, target_points


def _detection_events(task: Any) -> Sequence[Any]:
    """The task's detection events (its own list, else its estimator's)."""
    own = getattr(task, "detections", None)
    if isinstance(own, list):
        return own
    est = getattr(task, "estimator", None)
    return getattr(est, "detections", None) or () if est is not None else ()


def _switch(stack: Any, name: str, on: bool) -> None:
    for task in _stack_tasks(stack):
        if task.name == name and isinstance(task, Switchable):
            task.set_active(on)
            return
    stack.set_active(name, on)


def true_null_space(jacobian: np.ndarray, rtol: float = 1e-6) -> np.ndarray:
    """(n, k) orthonormal basis of null(J), from one SVD; σ < rtol·σ_max counts as zero."""
    j = np.asarray(jacobian, dtype=float)
    n = j.shape[1]
    _, s, vt = np.linalg.svd(j)
    smax = s[0] if s.size else 0.0
    rank = int(np.sum(s > rtol * smax)) if smax > 0 else 0
    return vt[rank:].T.copy() if rank < n else np.zeros((n, 0))


def _final_subspaces(
    tasks: list[Any], q: np.ndarray, watched: Mapping[str, Mapping[str, Any]]
) -> dict[str, Any]:
    """Per adaptive task: detected null space at the end, the truth, and the checks while
    latched (``sparedof.latch_watch``), for reports only."""
    out: dict[str, Any] = {}
    for task in tasks:
        est = getattr(task, "estimator", None)
        if est is None or not hasattr(est, "redundant_directions"):
            continue
        entry: dict[str, Any] = {
            "redundant_directions": np.asarray(est.redundant_directions, dtype=float).tolist()
        }
        feats = _features_of(task)
        if feats is not None and hasattr(feats, "jacobian"):
            entry["true_null_space"] = true_null_space(feats.jacobian(q)).tolist()
        entry.update(watched.get(task.name, {}))
        out[task.name] = entry
    return out


def _live_update(live: Any, q: np.ndarray, extras: list[Any], t: float) -> None:
    points = targets = directions = None
    for task, world in extras:
        if world is not None:
            points, targets = world[0](q), world[1](t)
            est = getattr(task, "estimator", None)
            directions = getattr(est, "redundant_directions", None)
            break
    live.update(q, points=points, targets=targets, directions=directions)
