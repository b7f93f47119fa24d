"""JointLimits: position and velocity limits, for both resolutions.

- **qp**: hard inequalities on the joint velocity v,

  max(k_lim (q_min − q)/dt, −v_max) ≤ v ≤ min(k_lim (q_max − q)/dt, v_max).

  The position bounds are gain-scaled (0 < k_lim ≤ 1): one step of dt never
  crosses a limit and only goes a fraction k_lim of the way to it, so the next
  step stays feasible.
- **pinv**: a limit-avoidance task (``avoidance``) that the stack puts below all
  the user's levels, then a final saturation that scales the whole command so
  that |v_i| ≤ v_max_i (scaling keeps the command's direction, hence the priorities).

The avoidance task follows the safe/critical-zone idea of ViSP's joint-limit
avoidance: each joint has a safe zone [q_min + ρ₀Δ, q_max − ρ₀Δ] (Δ = q_max − q_min).
Inside it nothing happens. In the band beyond it, an activation a ∈ [0, 1] grows
smoothly (a C¹ smoothstep) and reaches 1 at the critical boundary, a fraction ρ₁ of
the band further. Row i of the task is a_i·e_iᵀ with error a_i·(q_safe,i − q_i), so
the task fades in and out continuously and pulls the joint back to its safe zone.

**Outside the limits.** Neither path crashes, and both bring the robot back.
In the QP the bounds are clipped so that lb < ub always holds: a joint beyond
q_max gets ub = max(k_lim (q_max − q)/dt, −recovery·v_max) < 0 and lb = −v_max,
i.e. it *must* move back, at a speed between min(k_lim·distance/dt, recovery·v_max)
and v_max, and a joint below q_min symmetrically. The QP stays feasible (and never
degenerates to lb = ub), and the robot walks back into its limits.
In pinv the activation is 1 beyond the critical boundary, so the avoidance task
pulls the joint back at its full gain, within the room the higher levels leave,
and the saturation caps the speed.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from sparedof.errors import ConfigurationError, ShapeError
from sparedof.tasks.base import State, Task, check_positive

_BIG = 1e10  # stands in for an infinite velocity bound, rad/s (solvers dislike inf)


class JointLimits:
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
        name: name of the avoidance task.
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
        name: str = "limits",
    ) -> None:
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
        k = check_positive(f"{name}: gain", gain)
        if k > 1.0:
            raise ConfigurationError(f"{name}: gain k_lim must be in (0, 1], got {gain}")
        rho0 = check_positive(f"{name}: safe", safe)
        rho1 = check_positive(f"{name}: critical", critical)
        if rho0 >= 0.5 or rho1 > 1.0:
            raise ConfigurationError(
                f"{name}: need 0 < safe < 0.5 and 0 < critical <= 1, got {safe}, {critical}"
            )
        self.n = n
        self.q_min, self.q_max, self.v_max = lo, hi, vm
        for a in (lo, hi, vm):
            a.flags.writeable = False
        self.gain = k
        self.safe, self.critical = rho0, rho1
        self.name = name
        self._vcap = np.minimum(vm, _BIG)
        self.recovery = check_positive(f"{name}: recovery", recovery)
        if self.recovery >= 1.0:
            raise ConfigurationError(f"{name}: recovery must be in (0, 1), got {recovery}")
        self._vrec = self.recovery * self._vcap
        self._lb = np.zeros(n)
        self._ub = np.zeros(n)
        self.avoidance = LimitAvoidance(self, avoidance_gain, avoidance_damping, name)

    def bounds(self, q: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """(lb, ub) on v for the next step, rad/s; lb ≤ ub always (see module doc).

        The arrays are reused from call to call; copy them to keep them.
        """
        if q.shape != (self.n,):
            raise ShapeError(f"{self.name}: q", f"({self.n},)", q.shape)
        c = self.gain / dt
        vcap, lb, ub = self._vcap, self._lb, self._ub
        with np.errstate(invalid="ignore"):  # inf − inf cannot happen: q is finite
            np.multiply(np.subtract(self.q_min, q, out=lb), c, out=lb)
            np.multiply(np.subtract(self.q_max, q, out=ub), c, out=ub)
        np.maximum(lb, -vcap, out=lb)
        np.minimum(ub, vcap, out=ub)
        # outside a limit: the bound that forces the way back is at most recovery·v_max,
        # so the joint keeps an interval [recovery·v_max, v_max] of return speeds
        np.minimum(lb, self._vrec, out=lb)
        np.maximum(ub, -self._vrec, out=ub)
        return lb, ub

    def violation(self, q: np.ndarray, v: np.ndarray | None = None) -> float:
        """Largest violation of a position (and, with v, velocity) limit, rad | rad/s."""
        worst = float(max(np.max(self.q_min - q), np.max(q - self.q_max), 0.0))
        if v is not None:
            worst = max(worst, float(np.max(np.abs(v) - self.v_max)))
        return worst

    def __repr__(self) -> str:
        return f"JointLimits(n={self.n}, gain={self.gain})"


class LimitAvoidance(Task):
    """The pinv path's limit-avoidance task (built by :class:`JointLimits`)."""

    def __init__(self, limits: JointLimits, gain: float, damping: float, name: str) -> None:
        super().__init__(name, gain, 1.0, damping)
        self.limits = limits
        lo, hi = limits.q_min, limits.q_max
        finite = np.isfinite(lo) & np.isfinite(hi)
        span = np.where(finite, hi - lo, 0.0)
        band = limits.safe * span
        self._finite = finite
        self._safe_lo = np.where(finite, lo + band, -np.inf)
        self._safe_hi = np.where(finite, hi - band, np.inf)
        self._width = np.where(finite, limits.critical * band, 1.0)
        n = limits.n
        self._J = np.zeros((n, n))
        self._e = np.zeros(n)
        self._a = np.zeros(n)
        # plain floats for the per-joint loop (infinite limits never activate)
        self._lo_l = self._safe_lo.tolist()
        self._hi_l = self._safe_hi.tolist()
        self._w_l = self._width.tolist()
        self._key: bytes | None = None
        self.active = False

    @property
    def size(self) -> int:
        return self.limits.n

    def _update(self, q: np.ndarray) -> None:
        """Activation, error and Jacobian at q, in one pass of plain floats (n is small)."""
        key = q.tobytes()
        if key == self._key:
            return
        a, e, J = self._a, self._e, self._J
        lo, hi, width = self._lo_l, self._hi_l, self._w_l
        values = q.tolist()
        if not self.active and all(
            l_ <= qi <= h_ for qi, l_, h_ in zip(values, lo, hi, strict=True)
        ):
            self._key = key  # still all in the safe zone: a, e and J stay zero
            return
        for i, qi in enumerate(values):
            if qi < lo[i]:
                x = (lo[i] - qi) / width[i]
                bound = lo[i]
            elif qi > hi[i]:
                x = (qi - hi[i]) / width[i]
                bound = hi[i]
            else:
                a[i] = e[i] = J[i, i] = 0.0
                continue
            if x > 1.0:
                x = 1.0
            ai = x * x * (3.0 - 2.0 * x)
            a[i] = J[i, i] = ai
            e[i] = ai * (bound - qi)
        self.active = bool(a.any())
        self._key = key

    def activation(self, q: np.ndarray) -> np.ndarray:
        """a_i ∈ [0, 1] per joint: 0 in the safe zone, 1 past the critical boundary."""
        self._update(np.asarray(q, dtype=float))
        return self._a

    def error(self, state: State) -> np.ndarray:
        """a_i·(q_safe,i − q_i), rad."""
        self._update(state.q)
        return self._e

    def jacobian(self, state: State) -> np.ndarray:
        """diag(a), (n, n)."""
        self._update(state.q)
        return self._J

    def metrics(self) -> dict[str, Any]:
        return {"activation": self._a.copy()}


def as_limits(limits: Any) -> list[JointLimits]:
    """Normalise the ``limits=`` argument of a Stack to a list of JointLimits."""
    if limits is None:
        return []
    items = [limits] if isinstance(limits, JointLimits) else list(limits)
    for item in items:
        if not isinstance(item, JointLimits):
            raise ConfigurationError(f"limits: expected JointLimits objects, got {item!r}")
    return items


__all__ = ["JointLimits", "LimitAvoidance", "as_limits"]
