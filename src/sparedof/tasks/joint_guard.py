"""JointGuard: the stack's top level, taking stuck joints out of every task's use.

It reads only the joint encoders (``state.q``) and the stack's own command (the
stack hands it over through :meth:`JointGuard.commanded`), and feeds a
:class:`~sparedof.estimation.stuck_joints.StuckJointDetector` with the
(commanded, measured) displacement of each step. While joint j is stuck the guard
is the task "v_j = probe" (Jacobian row e_jᵀ), so every level below solves without
column j and the room it spares is span(N) ∩ {v : v_j = 0}; the probe, a small
±``probe`` rad/s on alternate steps, tells when the joint moves again, and then the
guard lets it go. With nothing stuck the guard is :attr:`idle` and the stack skips it
(a healthy run is the same as without the guard). Measurements:
docs/notes/joint-faults.md.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from sparedof.checks import as_vector, non_negative, readonly
from sparedof.errors import ConfigurationError
from sparedof.estimation.stuck_joints import JointEvent, StuckJointDetector
from sparedof.tasks.base import State, Task

__all__ = ["JointGuard"]


class JointGuard(Task):
    """Top-priority hold of the joints whose measured motion does not follow the command.

    ``Stack([JointGuard(robot), servo, posture])``.

    Args:
        robot: a robot (its ``nv`` and ``v_max``, the actuators' rated speeds) or the
            number of joints n.
        probe: velocity of the alternating probe on a stuck joint, rad/s | m/s (0: none,
            then a stuck joint is never taken back).
        estimators: estimators whose detection pauses while a joint is held (their
            ``pause_detection(bool)``: the servo's ``JacobianEstimator`` or
            ``CertifiedEstimator``, ``servo.estimator``).
        v_max: (n,) rated speeds, rad/s | m/s, to which a command is clipped before it
            is compared with the motion (default: the robot's; none for an n).
        name: task name.
        **detector_options: for the :class:`StuckJointDetector` (``window``,
            ``stuck_ratio``, ``release_ratio``, ``min_step``).

    Attributes:
        detector: the StuckJointDetector.
        events: its :class:`JointEvent` list, with :attr:`event_times` (s).

    Raises:
        ConfigurationError: a bad n, probe or detector option, an estimator without
            ``pause_detection``.
        ShapeError: v_max not (n,).
    """

    def __init__(
        self,
        robot: Any,
        probe: float = 0.05,
        *,
        estimators: Sequence[Any] = (),
        v_max: Any = None,
        name: str = "joint_guard",
        **detector_options: Any,
    ) -> None:
        super().__init__(name, gain=1.0, weight=1.0, damping=1e-6)
        if isinstance(robot, (int, np.integer)) and not isinstance(robot, bool):
            n = int(robot)
            rated = None
        elif hasattr(robot, "nv"):
            n = int(robot.nv)
            rated = getattr(robot, "v_max", None)
        else:
            raise ConfigurationError(f"{name}: expected a robot or a joint count, got {robot!r}")
        self.detector = StuckJointDetector(n, **detector_options)
        self.n = n
        self.probe = non_negative(f"{name}: probe", probe)
        limit = rated if v_max is None else v_max
        lim = np.full(n, np.inf)
        if limit is not None:
            lim = np.array(as_vector(f"{name}: v_max", limit, n, finite=False))
        self._v_max = np.where(np.isfinite(lim) & (lim > 0), lim, np.inf)
        self._neg_v_max = -self._v_max
        self._u = np.zeros(n)  # the last command, rad/s | m/s
        self._q_prev: np.ndarray | None = None
        self._t_prev = 0.0
        self._J = readonly(np.zeros((n, n)))
        self._e = readonly(np.zeros(n))
        self._sign = 1.0
        self._held_any = False
        self.event_times: list[float] = []
        self.estimators = list(estimators)
        for est in self.estimators:
            if not callable(getattr(est, "pause_detection", None)):
                raise ConfigurationError(
                    f"{name}: estimator {type(est).__name__} has no pause_detection(bool); "
                    "give only estimators that do (a JacobianEstimator or CertifiedEstimator)"
                )

    @property
    def size(self) -> int:
        return self.n

    @property
    def events(self) -> list[JointEvent]:
        """The stuck / moving events so far, oldest first."""
        return self.detector.events

    @property
    def stuck(self) -> np.ndarray:
        """(n,) bool: the joints held now."""
        return self.detector.stuck

    @property
    def idle(self) -> bool:
        """True when no joint is held: the level constrains nothing (the stack skips it)."""
        return not self._held_any

    def commanded(self, velocity: np.ndarray) -> None:
        """The stack's command of this step, (n,) rad/s | m/s (called by the stack)."""
        u = self._u
        np.minimum(velocity, self._v_max, out=u)
        np.maximum(u, self._neg_v_max, out=u)

    def observe(self, state: State) -> None:
        """Compare the motion since the last step with the command given then."""
        q = state.q
        news: list[JointEvent] = []
        if self._q_prev is not None and state.t > self._t_prev:
            dt = state.t - self._t_prev
            news = self.detector.update(self._u * dt, q - self._q_prev)
            self.event_times.extend(float(state.t) for _ in news)
            if news:
                held = self.detector.stuck
                self._held_any = bool(held.any())
                self._J = readonly(np.diag(held.astype(float)))
                for est in self.estimators:
                    est.pause_detection(bool(held.any()))
        if self._q_prev is None or state.t > self._t_prev:
            self._q_prev = q.copy()
            self._t_prev = float(state.t)
            self._sign = -self._sign
            if news or not self.idle:
                self._e = readonly(np.diag(self._J) * (self._sign * self.probe))
            self._u.fill(0.0)

    def error(self, state: State) -> np.ndarray:
        """The probe velocity on the held joints, 0 elsewhere, rad/s | m/s."""
        return self._e

    def jacobian(self, state: State) -> np.ndarray:
        """diag(held): the rows e_jᵀ of the held joints, zero rows elsewhere."""
        return self._J

    def metrics(self) -> dict[str, Any]:
        """``stuck``: (n,) 1.0 for a held joint, 0.0 otherwise."""
        return {"stuck": np.diag(self._J).copy()}
