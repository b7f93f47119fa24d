"""JointLimits: joint position and velocity limits as a box on v for the next step.

    max(k_lim (q_min − q)/dt, −v_max) ≤ v ≤ min(k_lim (q_max − q)/dt, v_max)

The position bounds are gain-scaled (0 < k_lim ≤ 1): one step of dt never crosses
a limit and only goes a fraction k_lim of the way to it, so the next step stays
feasible.

**Outside the limits** the box is clipped so that lb < ub always holds: a joint
beyond q_max gets ub = max(k_lim (q_max − q)/dt, −recovery·v_max) < 0 and
lb = −v_max, i.e. it *must* move back, at a speed between
min(k_lim·distance/dt, recovery·v_max) and v_max, and a joint below q_min
symmetrically. The box never degenerates to lb = ub, and a command inside it walks
the joint back into its limits.

**With ``a_max``** (rad/s²) the position part of the box is the braking bound
instead: v ≤ v_b(k_lim (q_max − q)) with v_b(d) the largest speed from which the
joint, slowing down by at most a_max·dt per step, still stops within d,
dt (v_b²/(2 a_max dt) + v_b) = d (and symmetrically below). The box then stays
compatible with an ``AccelerationLimit`` of the same a_max at every step (from any
command inside it, slowing down by a_max·dt is inside the next one), where the
gain-scaled bound may demand a stop the acceleration limit forbids. Outside a limit
the forced return speed is then at most recovery·min(v_max, a_max·dt), reachable
from rest. For small distances both bounds are k_lim·d/dt.

The pinv resolution also builds, from these limits, the soft limit-avoidance task
``sparedof.tasks.joint_limits.LimitAvoidance`` (parameters ``safe``, ``critical``,
``avoidance_gain``, ``avoidance_damping`` here).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from sparedof.checks import positive, readonly
from sparedof.errors import ConfigurationError, ShapeError
from sparedof.limits.base import BIG, Bounds, Limit, check_q


class JointLimits(Limit):
    """Joint position and velocity limits.

    Args:
        robot: a robot with ``q_min``, ``q_max``, ``v_max`` (or None with the arrays).
        q_min: (n,) lower position limits, rad | m (default ``robot.q_min``).
        q_max: (n,) upper position limits, rad | m (default ``robot.q_max``).
        v_max: (n,) velocity limits, rad/s | m/s (default ``robot.v_max``).
        gain: k_lim in (0, 1], the fraction of the distance to a limit one step may cover.
        safe: ρ₀, width of the avoidance band at each end, as a fraction of the range.
        critical: ρ₁ in (0, 1], fraction of the band after which the activation is full.
        avoidance_gain: K of the pinv avoidance task, 1/s.
        avoidance_damping: λ of the avoidance task, rad/rad.
        recovery: in (0, 1); outside a limit the joint must move back at least at
            min(k_lim·distance/dt, recovery·v_max).
        a_max: (n,) rad/s², or None: with it, the braking bound (module doc).
        name: name of the limit (and of its avoidance task).

    Raises:
        ConfigurationError: missing arrays, NaN, q_min ≥ q_max, v_max ≤ 0, or a
            parameter outside its range. ShapeError: arrays of different lengths.
    """

    def __init__(
        self,
        robot: Any = None,
        *,
        q_min: Any = None,
        q_max: Any = None,
        v_max: Any = None,
        gain: float = 0.5,
        safe: float = 0.1,
        critical: float = 0.5,
        avoidance_gain: float = 1.0,
        avoidance_damping: float = 0.1,
        recovery: float = 0.5,
        a_max: Any = None,
        name: str = "limits",
    ) -> None:
        lo, hi, vm = _arrays(name, robot, q_min, q_max, v_max)
        k = positive(f"{name}: gain", gain)
        if k > 1.0:
            raise ConfigurationError(f"{name}: gain k_lim must be in (0, 1], got {gain}")
        rho0 = positive(f"{name}: safe", safe)
        rho1 = positive(f"{name}: critical", critical)
        if rho0 >= 0.5 or rho1 > 1.0:
            raise ConfigurationError(
                f"{name}: need 0 < safe < 0.5 and 0 < critical <= 1, got {safe}, {critical}"
            )
        self.n = lo.shape[0]
        self.q_min, self.q_max, self.v_max = readonly(lo), readonly(hi), readonly(vm)
        self.gain = k
        self.safe, self.critical = rho0, rho1
        self.avoidance_gain = _non_negative(f"{name}: avoidance_gain", avoidance_gain)
        self.avoidance_damping = _non_negative(f"{name}: avoidance_damping", avoidance_damping)
        self.name = name
        self._vcap = np.minimum(vm, BIG)
        self.recovery = positive(f"{name}: recovery", recovery)
        if self.recovery >= 1.0:
            raise ConfigurationError(f"{name}: recovery must be in (0, 1), got {recovery}")
        self._vrec = self.recovery * self._vcap
        self._lb = np.zeros(self.n)
        self._ub = np.zeros(self.n)
        self._shape = (self.n,)
        self._dt, self._c = 0.0, 0.0
        self._cq_min, self._cq_max = lo, hi
        self.a_max: np.ndarray | None = None
        if a_max is not None:
            am = np.array(a_max, dtype=float)
            if am.shape != (self.n,):
                raise ShapeError(f"{name}: a_max", f"({self.n},)", am.shape)
            if np.any(np.isnan(am)) or np.any(am <= 0):
                raise ConfigurationError(f"{name}: a_max must be > 0, got {am.tolist()}")
            self.a_max = readonly(am)
            self._am = np.minimum(am, BIG)

    def bounds(self, q: np.ndarray, dt: float, v_prev: np.ndarray | None = None) -> Bounds:
        """(lb, ub) on v for the next step, rad/s; lb ≤ ub always (see module doc).

        ``v_prev`` is not used. The arrays are reused from call to call; copy them to
        keep them.
        """
        if q.shape != self._shape:
            check_q(self, q)
        if self.a_max is not None:
            return self._braking_bounds(q, dt)
        vcap, lb, ub = self._vcap, self._lb, self._ub
        if dt != self._dt:  # k_lim q_min / dt and k_lim q_max / dt, kept while dt holds
            c = self.gain / dt
            self._dt, self._c = dt, c
            self._cq_min, self._cq_max = self.q_min * c, self.q_max * c
        # k_lim (q_min − q)/dt: q is finite, so an infinite limit gives an infinite bound
        cq = q * self._c
        np.subtract(self._cq_min, cq, out=lb)
        np.subtract(self._cq_max, cq, out=ub)
        np.maximum(lb, -vcap, out=lb)
        np.minimum(ub, vcap, out=ub)
        # outside a limit: the bound that forces the way back is at most recovery·v_max,
        # so the joint keeps an interval [recovery·v_max, v_max] of return speeds
        np.minimum(lb, self._vrec, out=lb)
        np.maximum(ub, -self._vrec, out=ub)
        return lb, ub

    def _braking_bounds(self, q: np.ndarray, dt: float) -> Bounds:
        """The box with the braking bound (module doc), rad/s."""
        h = self._am * dt  # the speed change allowed in one step
        k = self.gain
        lb, ub = self._lb, self._ub
        with np.errstate(invalid="ignore", over="ignore"):
            d_up = k * (self.q_max - q)
            d_dn = k * (q - self.q_min)
            ub[:] = _braking_speed(d_up, h, dt)
            lb[:] = -_braking_speed(d_dn, h, dt)
        rec = self.recovery * np.minimum(self._vcap, h)
        out_up, out_dn = d_up < 0.0, d_dn < 0.0
        ub[out_up] = np.maximum(d_up[out_up] / dt, -rec[out_up])
        lb[out_dn] = np.minimum(-d_dn[out_dn] / dt, rec[out_dn])
        np.minimum(ub, self._vcap, out=ub)
        np.maximum(lb, -self._vcap, out=lb)
        lb[out_up] = -self._vcap[out_up]
        ub[out_dn] = self._vcap[out_dn]
        return lb, ub

    def violation(
        self, q: np.ndarray, v: np.ndarray | None = None, dt: float | None = None
    ) -> float:
        """Largest violation of a position (and, with v, velocity) limit, rad | rad/s."""
        worst = float(max(np.max(self.q_min - q), np.max(q - self.q_max), 0.0))
        if v is not None:
            worst = max(worst, float(np.max(np.abs(v) - self.v_max)))
        return worst

    def __repr__(self) -> str:
        return f"JointLimits(n={self.n}, gain={self.gain})"


def _braking_speed(d: np.ndarray, h: np.ndarray, dt: float) -> np.ndarray:
    """v_b with dt (v_b²/(2h) + v_b) = d, rad/s (d ≥ 0 rad, h = a_max dt rad/s), in the
    form that stays exact as h → ∞ (then v_b = d/dt); 0 where d ≤ 0."""
    d = np.maximum(d, 0.0)
    out: np.ndarray = (2.0 * d / dt) / (1.0 + np.sqrt(1.0 + 2.0 * d / (h * dt)))
    return out


def _non_negative(name: str, value: Any) -> float:
    """``value`` as a finite float ≥ 0, else ConfigurationError."""
    if isinstance(value, (int, float)) and not isinstance(value, bool) and value == 0:
        return 0.0
    x: float = positive(name, value)
    return x


def _arrays(
    name: str, robot: Any, q_min: Any, q_max: Any, v_max: Any
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(q_min, q_max, v_max) as checked float arrays (see JointLimits for the errors)."""

    def pick(value: Any, attr: str) -> np.ndarray:
        if value is None:
            if robot is None:
                raise ConfigurationError(f"{name}: give a robot or {attr}")
            value = getattr(robot, attr)
        return np.array(value, dtype=float)

    lo, hi, vm = pick(q_min, "q_min"), pick(q_max, "q_max"), pick(v_max, "v_max")
    if lo.ndim != 1:
        raise ShapeError(f"{name}: q_min", "(n,)", lo.shape)
    n = lo.shape[0]
    for label, a in (("q_max", hi), ("v_max", vm)):
        if a.shape != (n,):
            raise ShapeError(f"{name}: {label}", f"({n},)", a.shape)
    if np.any(np.isnan(lo)) or np.any(np.isnan(hi)) or np.any(np.isnan(vm)):
        raise ConfigurationError(f"{name}: limits hold NaN")
    if np.any(lo >= hi):
        bad = np.flatnonzero(lo >= hi).tolist()
        raise ConfigurationError(f"{name}: q_min must be < q_max, not at joints {bad}")
    if np.any(vm <= 0):
        raise ConfigurationError(f"{name}: v_max must be > 0, got {vm.tolist()}")
    return lo, hi, vm
