"""Stuck joints: actuators whose measured motion does not follow their command.

Pure numpy on (commanded, measured) joint displacement pairs, one pair per control
step: the command is what the controller asked (u·Δt, rad | m), the measurement what
the encoders saw (Δθ). Nothing else is read (no fault event, no model).

Per joint, over the last ``window`` steps, C = Σ c² (commanded) and R = Σ (m − c)²
(the part of the command that did not happen). A healthy joint has R ≈ 0; a braked
one R = C; an unpowered one, moved by the arm's dynamics, R of the order of C or
more. A joint is judged only when its commanded motion is well above the encoder
noise (RMS command per step ≥ ``min_step``):

- healthy → stuck when R > ``stuck_ratio``·C;
- stuck → moving again when R < ``release_ratio``·C, over a window made entirely
  of steps since it was found stuck (the command is then the holder's probe).

Why these numbers, and what was measured: docs/notes/joint-faults.md.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from sparedof.checks import as_vector, positive, readonly
from sparedof.errors import ConfigurationError

__all__ = ["JointEvent", "StuckJointDetector"]

JointEventKind = Literal["stuck", "moving"]


@dataclass(frozen=True)
class JointEvent:
    """A joint found stuck, or moving again.

    Attributes:
        step: the detector's update count when it was found.
        joint: index of the joint in q.
        kind: ``"stuck"`` or ``"moving"``.
    """

    step: int
    joint: int
    kind: JointEventKind


class StuckJointDetector:
    """Finds joints whose measured displacement does not follow the commanded one.

    Args:
        n: number of joints.
        window: steps in each judgement (≥ 2).
        stuck_ratio: a healthy joint is stuck when Σ(m − c)² > stuck_ratio·Σc², in (0, 1].
        release_ratio: a stuck joint moves again when Σ(m − c)² < release_ratio·Σc²,
            in (0, stuck_ratio).
        min_step: RMS commanded displacement per step below which a joint is not
            judged, rad | m (well above the encoder's noise and resolution).

    Attributes:
        events: the :class:`JointEvent` found so far, oldest first.

    Raises:
        ConfigurationError: n or window not a positive integer (window ≥ 2), ratios
            out of range, min_step not > 0.
    """

    def __init__(
        self,
        n: int,
        window: int = 8,
        stuck_ratio: float = 0.5,
        release_ratio: float = 0.1,
        min_step: float = 1e-4,
    ) -> None:
        self.n = int(positive("n", n, integer=True))
        self.window = int(positive("window", window, integer=True))
        if self.window < 2:
            raise ConfigurationError(f"window must be >= 2 steps, got {window}")
        self.stuck_ratio = float(positive("stuck_ratio", stuck_ratio))
        self.release_ratio = float(positive("release_ratio", release_ratio))
        if not (self.stuck_ratio <= 1.0 and self.release_ratio < self.stuck_ratio):
            raise ConfigurationError(
                f"need 0 < release_ratio < stuck_ratio <= 1, got {release_ratio}, {stuck_ratio}"
            )
        self.min_step = float(positive("min_step", min_step))
        self._c2 = np.zeros((self.window, self.n))  # ring buffers of c² and (m − c)²
        self._r2 = np.zeros((self.window, self.n))
        self._C = np.zeros(self.n)  # their sums over the window
        self._R = np.zeros(self.n)
        self._judge_c = self.window * self.min_step**2  # least C judged, rad²
        self._fill = np.zeros(self.n, dtype=int)  # steps in each joint's window
        self._filling = True
        self._stuck = np.zeros(self.n, dtype=bool)
        self._row = 0
        self.steps = 0
        self.events: list[JointEvent] = []

    @property
    def stuck(self) -> np.ndarray:
        """(n,) bool: the joints currently found stuck (read-only copy)."""
        return readonly(self._stuck.copy())

    def update(self, commanded: Any, measured: Any) -> list[JointEvent]:
        """Take one step's (commanded, measured) displacements (n,), rad | m.

        Returns:
            The events of this step (also appended to :attr:`events`).

        Raises:
            ShapeError, NonFiniteError: a vector of the wrong shape or not finite.
        """
        c = as_vector("commanded", commanded, self.n)
        m = as_vector("measured", measured, self.n)
        row = self._row
        c2 = c * c
        r2 = m - c
        r2 *= r2
        # running sums over the window: add this step, drop the one it replaces
        C, R = self._C, self._R
        C += c2 - self._c2[row]
        R += r2 - self._r2[row]
        self._c2[row] = c2
        self._r2[row] = r2
        self._row = (row + 1) % self.window
        self.steps += 1
        fill = self._fill
        if self._filling:
            np.minimum(fill + 1, self.window, out=fill)
            self._filling = bool((fill < self.window).any())
        judged = (fill == self.window) & (self._judge_c <= C)
        found = judged & ~self._stuck & (self.stuck_ratio * C < R)
        freed = judged & self._stuck & (self.release_ratio * C > R)
        out = [JointEvent(self.steps, int(j), "stuck") for j in np.flatnonzero(found)]
        out += [JointEvent(self.steps, int(j), "moving") for j in np.flatnonzero(freed)]
        changed = found | freed
        if changed.any():
            self._stuck ^= changed
            # judge the new state on fresh steps only
            self._fill[changed] = 0
            self._filling = True
            self._c2[:, changed] = 0.0
            self._r2[:, changed] = 0.0
            self._C[changed] = 0.0
            self._R[changed] = 0.0
            self.events.extend(out)
        return out
