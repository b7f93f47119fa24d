"""AdaptiveVisualServo: feature tracking with a Jacobian estimated online.

The task never reads a robot model. It sees a measurement function
``sensor(state) -> x`` (the simulator's projects Pinocchio points through
cameras, a real robot's reads a tracker) and the joint encoders; it feeds the
estimator with (Δθ, Δx) only. The estimator's detected redundant directions are
the task's null space: the joint directions it spares to the tasks below.

Real trackers lose points and report wrong ones (docs/notes/trackers.md):

- the sensor may return a :class:`~sparedof.measurement.Measurement` (x, valid) or
  an array with NaN for missing values. The servo works on the points it trusts:
  an untrusted point keeps its Jacobian rows at :data:`HOLD_WEIGHT` with a zero
  error (held still at low weight: not swept away, not servoed); the
  estimator learns only rows with trusted data at both ends of Δx, so a missing row
  is never evidence for or against redundancy. Fewer than ``min_points`` trusted
  points: the task is idle, commands nothing, and says so (``metrics()["idle"]``);
- each point is predicted from where it was last trusted, x̂ = x_a + Ĵ (θ − θ_a), and
  an :class:`~sparedof.estimation.robust.OutlierGate` rejects a residual the noise
  cannot explain, so one bad frame (or a burst) moves neither Ĵ nor the detector nor
  the command. A point that comes back is tested against its prediction and taken
  again (re-acquired);
- while the estimator identifies its Jacobian from nothing (Ĵ(0) = 0: no prediction
  to test against), an :class:`~sparedof.estimation.identification.IdentificationScreen`
  also tests each frame against one robust fit of all the phase's frames (from
  6 n + 8 frames on); once it finds a point the estimator was fed wrong, the estimator
  is put back to its state before the phase and the phase replayed on its verdicts.
  Where it agrees with the gate, nothing changes.

Moving targets: the stack asks the task for the velocity K e; with feed-forward
(default) the servo asks for K e + ẋ_d, with ẋ_d the target's own ``velocity(t)``
when it has one (``ImageTarget`` knows its path), else a finite difference of x_d
over the control period. ``feedforward=False`` is the paper's eq. (3) law.
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Callable
from typing import Any

import numpy as np

from sparedof.checks import as_vector, readonly
from sparedof.errors import ConfigurationError, ShapeError
from sparedof.estimation.certified import STATUS_REASONS
from sparedof.estimation.identification import IdentificationScreen
from sparedof.estimation.robust import OutlierGate
from sparedof.log import Detection
from sparedof.measurement import as_measurement
from sparedof.tasks.base import State, Task
from sparedof.tasks.excitation import Excitation

Sensor = Callable[[State], Any]
Target = Callable[[float], Any]

FEEDFORWARD = ("auto", "difference", "off")
#: Weight of an untrusted point's Jacobian rows (error 0): low enough that the trusted
#: points are servoed as without them (the paper arm: one frame lost on 1 point of 4),
#: high enough against the damping that, where the trusted rows leave joint freedom,
#: the command moves the unseen point least (chain7 at 0.3 px: with zero rows a point
#: rejected at 17.4 s was swept 1000 px off, RMS 124 px).
HOLD_WEIGHT = 0.1


class AdaptiveVisualServo(Task):
    """Image-feature servo, e = x_d(t) − x, with the Jacobian estimated from (Δθ, Δx).

    Args:
        sensor: ``sensor(state) -> x`` (m,), px (NaN: missing), or a
            ``Measurement(x, valid)``: any measurement function.
        target: ``target(t) -> x_d`` (m,), px; or a constant (m,) vector. A target
            with ``velocity(t) -> ẋ_d`` (m,), px/s, feeds its velocity forward.
        estimator: a ``JacobianEstimator`` (or anything with its interface:
            ``update(dtheta, dx)``, ``J``, ``redundant_directions``, ``rank``,
            ``detections``). If None, one is built from ``J0``, ``rho``, ``detector``.
        gain: K, 1/s.
        damping: λ of the damped least squares, px/rad. About 20 px/rad keeps a
            small singular value of a not-yet-truncated estimate from becoming a
            huge command (see ERRATA, "Damping").
        J0: (m, n) initial estimate, px/rad (when ``estimator`` is None), e.g. the
            paper's deliberately wrong 100·[I; I]. With neither ``estimator`` nor
            ``J0`` (the default), the task builds a ``CertifiedEstimator`` from a
            zero prior at its first measurement (m from the sensor, n from the
            encoders): it identifies its Jacobian by small exploratory motions first,
            then certifies its redundancy (docs/notes/discovery.md).
        rho: forgetting factor in (0, 1] (when ``estimator`` is None; None: the
            estimator's default).
        detector: with ``J0``: the estimator's redundancy detector; ``"certified"``
            (the default) builds a ``CertifiedEstimator``, ``"gap"``/``"pivot"``/None
            a ``JacobianEstimator`` with that detector.
        excite: add the estimator's designed excitation (``excitation_request``, if
            it has one) to the task's command: extra rows along the candidate
            directions (``sparedof.tasks.excitation``; none while idle). Default True.
        seed: seed of the excitation's random signs.
        weight: weight inside a level.
        name: task name.
        feedforward: ``"auto"`` or True (default): ẋ_d from ``target.velocity`` when
            the target has it, else a finite difference; ``"difference"``: always the
            finite difference; ``"off"`` or False: none (the paper's eq. (3)).
        point_size: values per tracked point (2: a pixel (u, v)); m must be a multiple.
        outlier_gate: an :class:`OutlierGate` for the m / point_size points, True
            (default: one with its defaults) or False/None (every valid point trusted).
        min_points: fewer trusted points than this and the task is idle (default 1).
        bridge: when some point is not trusted for up to this many observations, the
            estimator waits and then gets one pair over the gap on every row (the
            rows learn together); longer gaps give it row-masked steps (the rows with
            data at both ends learn alone). None (default): BRIDGE for an estimator
            whose redundancy detector reads its own recursive estimate (the gap and
            pivot detectors, which need its rows to learn together), 0 otherwise
            (docs/notes/trackers.md).

    Attributes:
        detections: the detection events seen so far, with their control time.
        idle: True when the last observation had fewer than ``min_points`` trusted points.

    Raises:
        ConfigurationError: a sensor that is not callable, both or neither of
            ``estimator`` and ``J0``, an unknown ``feedforward``, or m not a multiple
            of ``point_size``.
    """

    def __init__(
        self,
        sensor: Sensor,
        target: Target | np.ndarray | Any,
        estimator: Any = None,
        *,
        gain: float = 1.0,
        damping: float = 20.0,
        J0: Any = None,
        rho: float | None = None,
        detector: Any = "certified",
        excite: bool = True,
        seed: int = 0,
        weight: float = 1.0,
        name: str = "servo",
        feedforward: str | bool = "auto",
        point_size: int = 2,
        outlier_gate: OutlierGate | bool | None = True,
        min_points: int = 1,
        bridge: int | None = None,
    ) -> None:
        super().__init__(name, gain, weight, damping)
        if not callable(sensor):
            raise ConfigurationError(f"{name}: sensor must be callable state -> x, got {sensor!r}")
        if estimator is not None and J0 is not None:
            raise ConfigurationError(f"{name}: give an estimator or J0, not both")
        self._rho, self._detector_spec = rho, detector
        if bridge is not None and (
            isinstance(bridge, bool) or not isinstance(bridge, (int, np.integer)) or bridge < 0
        ):
            raise ConfigurationError(
                f"{name}: bridge must be an integer >= 0 observations or None, got {bridge!r}"
            )
        if estimator is None and J0 is not None:
            estimator = _make_estimator(np.asarray(J0, dtype=float), rho, detector)
        self.estimator = estimator
        self._takes_rows = estimator is not None and _takes(estimator, "rows")
        self._takes_frames = estimator is not None and _takes(estimator, "frames")
        self._takes_designed = estimator is not None and _takes(estimator, "designed")
        self.bridge = 0 if estimator is None else _bridge(bridge, estimator)
        self.m, self.n = (0, 0) if estimator is None else (int(s) for s in np.shape(estimator.J))
        self.excite = bool(excite)
        self._seed = int(seed)
        self._excitation: Excitation | None = None
        self._dt: float | None = None
        if callable(target):
            self._target: Target = target
        else:
            x_d = np.asarray(target, dtype=float)
            if estimator is not None:
                x_d = np.array(as_vector(f"{name}: target", target, self.m))
            self._target = lambda t: x_d
        self._sensor = sensor
        # public, so the simulator finds the features and world target (playback, truth)
        self.sensor = sensor
        self.target = target
        self.feedforward = _feedforward_mode(name, feedforward)
        velocity = getattr(target, "velocity", None)
        self._velocity = velocity if callable(velocity) and self.feedforward == "auto" else None
        self._bridge_option = bridge
        self._point_options = (point_size, outlier_gate, min_points)
        if estimator is not None:  # else sized by the first measurement
            self._init_points(*self._point_options)
        self.detections: list[Detection] = []
        self.step = 0
        self._q_prev: np.ndarray | None = None
        self._t_obs: float | None = None
        self._t_prev: float | None = None
        self._x = np.zeros(self.m)
        self._x_d = np.zeros(self.m)
        self._x_d_prev: np.ndarray | None = None
        self._e = np.zeros(self.m)
        self._e_ctrl = self._e
        self._n_events = 0 if estimator is None else len(estimator.detections)
        self.accepted = False
        self.idle = False

    def _build_estimator(self, state: State, first: Any) -> None:
        """The default estimator, sized by the first measurement (no prior: identify)."""
        x0 = getattr(first, "x", first) if getattr(first, "valid", None) is not None else first
        x0 = np.asarray(x0, dtype=float)
        if x0.ndim != 1 or x0.size == 0:
            raise ShapeError(f"{self.name}: sensor(state)", "(m,) with m >= 1", x0.shape)
        self.m, self.n = int(x0.shape[0]), int(state.q.shape[0])
        self.estimator = _make_estimator(np.zeros((self.m, self.n)), self._rho, self._detector_spec)
        self._takes_rows = _takes(self.estimator, "rows")
        self._takes_frames = _takes(self.estimator, "frames")
        self._takes_designed = _takes(self.estimator, "designed")
        self.bridge = _bridge(self._bridge_option, self.estimator)
        self._x = np.zeros(self.m)
        self._x_d = np.zeros(self.m)
        self._e = self._e_ctrl = np.zeros(self.m)
        self._init_points(*self._point_options)

    def _init_points(
        self, point_size: int, gate: OutlierGate | bool | None, min_points: int
    ) -> None:
        d = int(point_size)
        if d < 1 or self.m % d:
            raise ConfigurationError(
                f"{self.name}: point_size {point_size!r} must divide the {self.m} features"
            )
        self.point_size = d
        self.points = self.m // d
        if gate is True:
            gate = OutlierGate(self.points, d)
        elif gate is False:
            gate = None
        if gate is not None and (gate.points, gate.dim) != (self.points, d):
            raise ConfigurationError(
                f"{self.name}: outlier_gate is for {gate.points} points of {gate.dim}, "
                f"the sensor has {self.points} of {d}"
            )
        self.outlier_gate: OutlierGate | None = gate
        self.min_points = int(min_points)
        self.missing = np.zeros(self.points, dtype=int)  # observations with the point missing
        # observations with the point present but not trusted, the identification
        # phase's not yet in (they count by the screen's last verdicts: _rejected)
        self._distrusted = np.zeros(self.points, dtype=int)
        #: the identification phase's screen (None: no such phase, or no gate)
        self.identification_screen: IdentificationScreen | None = None
        self._identifying: bool | None = None  # decided at the first observation
        # the phase's frames (x, present, q, t, designed part), what the estimator was fed
        # of each (points trusted), and the estimator before the phase (for a replay)
        self._phase_frames: list[tuple[np.ndarray, np.ndarray, np.ndarray, float, Any]] = []
        self._phase_used: list[np.ndarray] = []
        self._phase_start: Any = None
        #: times the identification phase was replayed on the screen's verdicts (0 in a
        #: run where the screen agreed with the gate: that run is the gate's alone)
        self.identification_replays = 0
        self._reset_tracking()

    def _reset_tracking(self) -> None:
        """Forget which points were trusted when (anchors, gaps, held steps)."""
        P = self.points
        self._q_prev = None
        self._used = np.zeros(P, dtype=bool)  # trusted in the last observation
        self._rows_used = np.zeros(self.m, dtype=bool)
        self._all_used = False
        self._all_q = np.zeros(self.n)  # q and x when every point was last trusted
        self._all_x: np.ndarray | None = None
        self._since_all = 0
        # (Δθ, Δx, rows, the designed excitation's part of Δθ)
        self._held: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]] = []
        self._anchor_x = np.full(self.m, np.nan)  # last trusted value of each point
        self._anchor_q = np.zeros((P, self.n))
        self._gap = np.zeros(P, dtype=int)  # observations since the anchor (0: none)
        self._x_meas = np.full(self.m, np.nan)  # last measurement, trusted or not
        self._x_prev_used = np.full(self.m, np.nan)  # last measurement, NaN where not trusted
        self._J_used: np.ndarray | None = None

    @property
    def size(self) -> int:
        return self.m

    def _measure(self, state: State) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        x, valid = as_measurement(f"{self.name}: sensor(state)", self._sensor(state), self.m)
        x_d = self._target(state.t)
        if type(x_d) is not np.ndarray or x_d.dtype != np.float64:
            x_d = np.asarray(x_d, dtype=float)
        if x_d.shape != (self.m,):
            raise ShapeError(f"{self.name}: target(t)", f"({self.m},)", x_d.shape)
        return x, valid, x_d

    def observe(self, state: State) -> None:
        """Measure x, screen its points, feed the estimator with (Δθ, Δx), store e.

        A second call at the same time stamp does not update the estimator again.
        """
        q = state.q
        if self.estimator is None:
            self._build_estimator(state, self._sensor(state))
        if q.shape != (self.n,):
            raise ShapeError(f"{self.name}: state.q", f"({self.n},)", q.shape)
        if self._t_obs is not None and state.t == self._t_obs:
            return
        x, valid, x_d = self._measure(state)
        d = self.point_size
        present = valid if d == 1 else np.asarray(valid.reshape(self.points, d).all(axis=1))
        self.missing += ~present
        if self._identifying is None:  # the estimator exists now (it may be built lazily)
            self._identifying = self.outlier_gate is not None and bool(
                getattr(self.estimator, "identifying", False)
            )
            if self._identifying:
                self.identification_screen = IdentificationScreen(self.points, d, self.n)
        if self._identifying and not getattr(self.estimator, "identifying", False):
            self._identifying = False  # identified: the gate takes over
            self._distrusted += self._phase_distrusted()
            self._phase_frames, self._phase_used, self._phase_start = [], [], None
        if self._identifying:
            used = self._identify_frame(x, present, q, float(state.t))
        elif self._q_prev is None:
            used = present.copy()
        else:
            used = self._screen(x, present, q)
            self._learn(x, used, q, float(state.t), self._excited())
        self._remember(x, used, q)
        if not (self._identifying or self._all_used):  # (the usual frame: nothing to count)
            self._distrusted += present & ~used
        self._x_d_prev, self._t_prev = self._x_d if self.step else None, self._t_obs
        if self._t_obs is not None:
            self._dt = float(state.t) - self._t_obs
        self._t_obs = float(state.t)
        if self.excite and not self.idle:
            if self._excitation is None:
                self._excitation = Excitation(self.n, self._seed)
            self._excitation.plan(self.estimator, self.estimator.J, self.gain, self._dt)
        elif self._excitation is not None:  # idle: no designed motion either
            self._excitation.plan(None, self.estimator.J, self.gain, None)
        self._x = x
        self._x_d = x_d
        self._e = readonly(x_d - x)  # NaN on the rows without a value
        self._e_ctrl = readonly(self._control_error(state.t, x_d))
        self.step += 1

    def _screen(self, x: np.ndarray, present: np.ndarray, q: np.ndarray) -> np.ndarray:
        """The points to trust: present and, with a gate, consistent with the prediction."""
        gate = self.outlier_gate
        if gate is None:
            return present.copy()
        P, d = self.points, self.point_size
        J = _raw_jacobian(self.estimator)
        dq = q - self._q_prev
        pred1 = J.dot(dq)
        gap = self._gap
        residual = x - self._anchor_x
        residual -= pred1  # right for anchors at the previous step
        step_motion = math.sqrt(float(dq.dot(dq)))
        if self._all_used and gap is _ones(P) and gate.all_pass(residual.tolist(), step_motion):
            return present  # the usual frame: every point there and good (no NaN in x)
        fresh = gap == 1
        if fresh.all():
            motion = np.full(P, step_motion)
        else:
            old = present & (gap > 1)
            if old.any():  # points last trusted further back: predict from their anchor
                rows = np.repeat(old, d)
                Jp = J[rows].reshape(-1, d, self.n)
                ahead = np.einsum("pdn,pn->pd", Jp, q - self._anchor_q[old])
                residual[rows] = x[rows] - self._anchor_x[rows] - ahead.ravel()
            motion = np.where(fresh, step_motion, np.linalg.norm(q - self._anchor_q, axis=1))
        step = x - self._x_meas
        step -= pred1
        passed = gate.screen(residual.reshape(P, d), motion, fresh, step.reshape(P, d), step_motion)
        return present & (passed | (gap == 0))

    def _identify_frame(
        self, x: np.ndarray, present: np.ndarray, q: np.ndarray, t: float
    ) -> np.ndarray:
        """The points to trust in a frame of the identification phase; feeds the estimator.

        The gate judges as usual and the estimator learns as usual. From its first
        verdicts on (``IdentificationScreen.ready``) the phase's screen refits every
        frame; once it finds a point the estimator was fed wrong, the estimator is put
        back to its state before the phase and the whole phase is replayed on the
        screen's verdicts, which then judge the rest of the phase. While the screen
        agrees with what was fed, nothing changes."""
        screen = self.identification_screen
        if screen is None:  # (only built with a gate)
            raise ConfigurationError(f"{self.name}: no identification screen")
        first = self._q_prev is None
        if first:
            self._phase_start = self.estimator.copy()
            used, excited = present.copy(), None
        else:
            used, excited = self._screen(x, present, q), self._excited()
        screen.add(q, x, present)
        self._phase_frames.append((x, present, q, t, excited))
        self._phase_used.append(used)
        verdicts = screen.verdicts() if screen.ready else None
        if verdicts is not None and (np.array(self._phase_used) & ~verdicts).any():
            return self._replay_identification(verdicts)
        if verdicts is not None and self.identification_replays:
            used = present & verdicts[-1]
            self._phase_used[-1] = used
            self._learn_screened(x, used, q, t, excited)
        elif not first:
            self._learn(x, used, q, t, excited)
        return used

    def _replay_identification(self, verdicts: np.ndarray) -> np.ndarray:
        """Put the estimator back to its state before the phase (in place: whoever
        holds it sees the same object) and feed it the phase again on ``verdicts``
        ((F, P) bool, the screen's). Returns the last frame's points to trust (that
        frame is learnt, not yet remembered: ``observe`` does that)."""
        self.estimator.restore(self._phase_start)
        self._n_events = len(self.estimator.detections)
        self._reset_tracking()
        self.identification_replays += 1
        last = len(self._phase_frames) - 1
        used = self._used  # (replaced by the loop: the phase has this frame at least)
        for f, (xf, pf, qf, tf, ef) in enumerate(self._phase_frames):
            used = pf & verdicts[f]
            self._phase_used[f] = used
            if self._q_prev is not None:
                self._learn_screened(xf, used, qf, tf, ef)
            if f < last:
                self._remember(xf, used, qf)
        return used

    def _learn_screened(
        self, x: np.ndarray, used: np.ndarray, q: np.ndarray, t: float, excited: Any
    ) -> None:
        """:meth:`_learn` for a frame another screen judged; its one-step residuals
        (points trusted at both ends) feed the gate's scale for when it takes over."""
        gate = self.outlier_gate
        if gate is not None:
            dq = q - self._q_prev
            r = x - self._x_prev_used - _raw_jacobian(self.estimator).dot(dq)
            both = np.repeat(used & self._used, self.point_size)
            gate.learn_scale(r[both], math.sqrt(float(dq.dot(dq))))
        self._learn(x, used, q, t, excited)

    def _learn(
        self, x: np.ndarray, used: np.ndarray, q: np.ndarray, t: float, excited: Any
    ) -> None:
        """Feed the estimator: the rows trusted now and at the previous observation
        (``excited``: the designed excitation's part of the step, or None).

        After a gap (some point not trusted) of at most ``bridge`` observations, every
        point back: one pair over the gap on every row instead (the steps of the gap
        were held for it); a longer gap: the held steps, then this one, row-masked."""
        both = used & self._used
        est = self.estimator
        dq = q - self._q_prev
        dx = x - self._x_prev_used
        if both.all():  # the usual step: every point trusted now and before
            kw: dict[str, Any] = {"designed": excited} if excited is not None else {}
            self.accepted = bool(est.update(dq, dx, **kw))
            self._events(t)
            return
        gap = self._since_all  # observations since the last one with every point trusted
        every = bool(used.all())
        held = self._held
        # replayed, the identification's plant is one affine map about one configuration:
        # a pair over any gap is exact (complete frames are rare with many wrong points)
        replayed = self._identifying and self.identification_replays > 0
        bridge: float = math.inf if replayed else self.bridge
        if every and 1 <= gap <= bridge and self._all_x is not None:
            pair = (q - self._all_q, x - self._all_x)  # every point back: one pair
            kw = {"frames": gap + 1} if self._takes_frames else {}
            if excited is not None:  # the excitation's part over the whole gap
                kw["designed"] = sum((h[3] for h in held if h[3] is not None), excited)
            self.accepted = bool(est.update(*pair, **kw))
            held.clear()
        elif not every and gap + 1 <= bridge:
            held.append((dq, dx, both, excited))  # held: bridged when every point is back
            self.accepted = False
            return
        else:
            accepted = False
            for step in (*held, (dq, dx, both, excited)):
                accepted = self._masked_step(*step) or accepted
            held.clear()
            self.accepted = accepted
        self._events(t)

    def _excited(self) -> np.ndarray | None:
        """The designed excitation's part of the step just observed, rad | m, for an
        estimator that takes it (None: no such estimator, or no excitation)."""
        if not self._takes_designed or self._excitation is None:
            return None
        return self._excitation.displacement

    def _masked_step(
        self, dq: np.ndarray, dx: np.ndarray, both: np.ndarray, excited: np.ndarray | None
    ) -> bool:
        """One step on the rows of the points trusted at both ends (none: no step, but
        an estimator that takes row masks is still told the joints moved)."""
        est = self.estimator
        rows = np.repeat(both, self.point_size)
        if self._takes_rows:  # the rows without data at both ends are no evidence
            kw = {"designed": excited} if excited is not None else {}
            return bool(est.update(dq, dx, rows=rows, **kw))
        if not both.any():
            return False
        # an estimator without row masks: Δx := Ĵ Δθ there (a zero innovation)
        return bool(est.update(dq, np.where(rows, dx, _raw_jacobian(est).dot(dq))))

    def _events(self, t: float) -> None:
        """Record the estimator's new detection events (control time t, s)."""
        events = self.estimator.detections
        # a new event is rare: no slice (a new list) on the steps without one
        for ev in events[self._n_events :] if len(events) != self._n_events else ():
            self.detections.append(
                Detection(
                    task=self.name,
                    step=self.step,
                    t=t,
                    kind=str(getattr(ev, "kind", "detect")),
                    directions=np.array(ev.directions, dtype=float),
                )
            )
        self._n_events = len(events)

    def _remember(self, x: np.ndarray, used: np.ndarray, q: np.ndarray) -> None:
        d = self.point_size
        self._used = used
        self._all_used = all_used = bool(used.all())
        self._J_used = None
        self._x_meas = x
        if all_used:
            self._all_q, self._all_x, self._since_all = q.copy(), x, 0
        else:
            self._since_all += 1
        if all_used:  # the usual case: every point trusted
            self._rows_used = _all_true(self.m)
            self.idle = self.points < self.min_points
            self._x_prev_used = self._anchor_x = x
            self._anchor_q[:] = q
            self._gap = _ones(self.points)
        else:
            rows = used if d == 1 else np.repeat(used, d)
            self._rows_used = rows
            self.idle = int(used.sum()) < self.min_points
            self._x_prev_used = np.where(rows, x, np.nan)
            self._anchor_x = np.where(rows, x, self._anchor_x)
            self._anchor_q[used] = q
            self._gap = np.where(used, 1, np.where(self._gap > 0, self._gap + 1, 0))
        self._q_prev = q.copy()  # the caller may reuse its q buffer

    def _control_error(self, t: float, x_d: np.ndarray) -> np.ndarray:
        """K⁻¹ × the task velocity asked for: e (+ ẋ_d / K), on the trusted rows, 0 elsewhere."""
        if self.idle:
            return np.zeros(self.m)
        e = self._e if self._all_used else np.where(self._rows_used, self._e, 0.0)
        if self.feedforward == "off" or self.gain == 0.0:
            return e
        if self._velocity is not None:
            v = np.asarray(self._velocity(t), dtype=float)
            if v.shape != (self.m,):
                raise ShapeError(f"{self.name}: target.velocity(t)", f"({self.m},)", v.shape)
        elif self._x_d_prev is not None and self._t_prev is not None and t > self._t_prev:
            v = (x_d - self._x_d_prev) / (t - self._t_prev)
        else:
            return e
        ff = v / self.gain
        return e + (ff if self._all_used else np.where(self._rows_used, ff, 0.0))

    def error(self, state: State) -> np.ndarray:
        """K⁻¹ × the task velocity the servo asks for, px: x_d(t) − x on the trusted
        rows (plus ẋ_d / K with feed-forward), 0 on the others and when idle (measured
        at ``observe``; at another time, measured afresh, without screening)."""
        if self._t_obs is not None and state.t == self._t_obs:
            if self._excitation is not None:
                return self._excitation.stack(self._jacobian_used(), self._e_ctrl)[1]
            return self._e_ctrl
        x, valid, x_d = self._measure(state)
        return readonly(np.where(valid, x_d - x, 0.0))

    def jacobian(self, state: State) -> np.ndarray:
        """The estimate Ĵ (truncated to its latched rank after a detection), px/rad;
        the rows of an untrusted point are scaled by :data:`HOLD_WEIGHT` (its error is
        0: held still at low weight, not servoed), every row is zero when idle; with
        the designed excitation, its rows below."""
        J = self._jacobian_used()
        if self._excitation is not None and self._t_obs is not None and state.t == self._t_obs:
            return self._excitation.stack(J, self._e_ctrl)[0]
        return J

    def _jacobian_used(self) -> np.ndarray:
        J = np.asarray(self.estimator.J)
        if self._all_used and not self.idle:
            return J
        if self._J_used is None:
            # idle: zero rows (the stack leaves the levels below span(N) only); some
            # points untrusted: their rows at HOLD_WEIGHT with a zero error, so that
            # among the commands that servo the trusted points the level takes one
            # that moves the unseen ones least (docs/notes/trackers.md)
            if self.idle:
                self._J_used = readonly(np.zeros_like(J))
            else:
                w = np.where(self._rows_used, 1.0, HOLD_WEIGHT)
                self._J_used = readonly(J * w[:, None])
        return self._J_used

    def null_space(self, state: State) -> np.ndarray:
        """The detected redundant directions (n, k); n×0 before any detection."""
        N = np.asarray(self.estimator.redundant_directions)
        if N.ndim != 2:  # an estimator that reports nothing spares nothing
            return readonly(np.zeros((self.n, 0)))
        return N

    def spared_speed(self, state: State) -> float | None:
        """The estimator's ``spared_step`` (rad per pair) over the control period, rad/s;
        None when the estimator bounds nothing (e.g. the gap detector)."""
        step = getattr(self.estimator, "spared_step", None)
        if step is None or self._dt is None or self._dt <= 0.0:
            return None
        return float(step) / self._dt

    def spared_excitation(self, state: State) -> np.ndarray | None:
        """The designed excitation along the latched redundancy, (n,) rad/s (None: none).
        The stack adds it after every level (see ``sparedof.tasks.excitation``)."""
        ex = self._excitation
        if ex is None or self._t_obs is None or state.t != self._t_obs:
            return None
        v = ex.spared_velocity
        return v if v.any() else None

    def _rejected(self) -> np.ndarray:
        """(P,) frames each point was present in but not trusted: each frame once, the
        identification phase's by what the estimator was last fed of them (after a
        replay, the screen's verdicts; the gate's otherwise)."""
        return self._distrusted + self._phase_distrusted()

    def _phase_distrusted(self) -> np.ndarray:
        """(P,) frames of the identification phase so far with the point present but
        not fed to the estimator."""
        if not self._phase_used:
            return np.zeros(self.points, dtype=int)
        present = np.array([f[1] for f in self._phase_frames])
        return np.asarray((present & ~np.array(self._phase_used)).sum(axis=0), dtype=int)

    def metrics(self) -> dict[str, Any]:
        """x, x_d, error (px; NaN on rows not trusted), sigma (singular values of Ĵ),
        d (UD pivots), rank, and the tracking health: ``used`` (P,) 1 for a trusted
        point, ``idle`` (1: too few points to act), ``rejected`` (P,) frames each point
        was present in but not trusted so far (each frame once), ``missing`` (P,)
        frames it was missing;
        with a certified estimator, why nothing (more) is spared:
        ``detection_reason`` (its index in ``sparedof.estimation.STATUS_REASONS``),
        ``evidence_noise`` (σ̂ of its longest fit, px; 0 before the first fit), and the
        next candidate's ``evidence_upper`` bound of ‖J N‖ and the ``evidence_threshold``
        it must stay under (px/rad; NaN when there is no candidate)."""
        est = self.estimator
        sigma = getattr(est, "singular_values", None)
        if sigma is None:
            sigma = np.linalg.svd(np.asarray(est.J), compute_uv=False)
        e = self._e if self._all_used else np.where(self._rows_used, self._e, np.nan)
        out: dict[str, Any] = {
            "x": self._x.copy(),
            "x_d": self._x_d.copy(),
            "error": e.copy() if e is self._e else e,
            "sigma": np.array(sigma, dtype=float),
            "rank": int(est.rank),
            "used": self._used.astype(float),
            "idle": float(self.idle),
            "rejected": self._rejected().astype(float),
            "missing": self.missing.astype(float),
        }
        status = getattr(est, "status", None)
        if isinstance(status, dict):  # the certified estimator's (CertifiedEstimator.status)
            out["detection_reason"] = float(STATUS_REASONS.index(status["reason"]))
            out["evidence_noise"] = float(status.get("noise") or 0.0)
            for key in ("upper", "threshold"):
                value = status.get(key)
                out[f"evidence_{key}"] = math.nan if value is None else float(value)
        # a "plain" estimator has no UD pivots (its .d raises rather than being None)
        d = getattr(est, "d", None) if getattr(est, "covariance", "ud") == "ud" else None
        if d is not None:
            out["d"] = np.array(d, dtype=float)
        return out


def _make_estimator(J0: np.ndarray, rho: float | None, detector: Any) -> Any:
    """The estimator the servo builds: certified detection by default."""
    from sparedof.estimation import CertifiedEstimator, JacobianEstimator

    if detector == "certified":
        return CertifiedEstimator(J0) if rho is None else CertifiedEstimator(J0, rho=rho)
    return JacobianEstimator(J0, rho=0.8 if rho is None else rho, detector=detector)


def _feedforward_mode(name: str, value: str | bool) -> str:
    if value is True:
        return "auto"
    if value is False or value is None:
        return "off"
    if value not in FEEDFORWARD:
        raise ConfigurationError(
            f"{name}: feedforward must be one of {list(FEEDFORWARD)} or a bool, got {value!r}"
        )
    return str(value)


_SHARED: dict[tuple[str, int], np.ndarray] = {}


def _shared_ones(n: int, dtype: type) -> np.ndarray:
    """A shared read-only vector of n ones of ``dtype`` (built once per size)."""
    key = (dtype.__name__, n)
    a = _SHARED.get(key)
    if a is None:
        a = _SHARED[key] = np.ones(n, dtype=dtype)
        a.flags.writeable = False
    return a


def _all_true(m: int) -> np.ndarray:
    """A shared read-only all-True mask of length m."""
    return _shared_ones(m, bool)


def _ones(p: int) -> np.ndarray:
    """A shared read-only integer vector of ones (every gap 1)."""
    return _shared_ones(p, int)


def _raw_jacobian(estimator: Any) -> np.ndarray:
    """The estimator's untruncated Ĵ (``estimate``: what its update predicts with), else J."""
    raw = getattr(estimator, "estimate", None)
    return np.asarray(estimator.J if raw is None else raw)


#: Default ``bridge`` for an estimator with a gap or pivot detector, observations.
BRIDGE = 3


def _bridge(option: int | None, estimator: Any) -> int:
    """The servo's ``bridge``: the option, or its default for this estimator."""
    if option is not None:
        return int(option)
    from sparedof.estimation.detectors import Detector

    return BRIDGE if isinstance(getattr(estimator, "detector", None), Detector) else 0


def _takes(estimator: Any, keyword: str) -> bool:
    """Whether ``estimator.update`` takes ``keyword`` (``rows``, ``frames``: the
    library's estimators do)."""
    try:
        return keyword in inspect.signature(estimator.update).parameters
    except (TypeError, ValueError, AttributeError):
        return False
