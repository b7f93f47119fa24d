"""A scenario's simulation stepped by hand, as the simulator steps it, for timing.

The plant is q ← q + dt·clip(v, ±v_max) (no plant noise, no log), and the scenario's
task switches are applied at their times. ``bench_scaling`` warms its stacks with it;
``against`` steps two trees in lockstep with it.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np


class HandStepped:
    """One simulation's closed loop, one control step per :meth:`step`.

    Args:
        sim: a ``sparedof.sim.Simulation`` (a scenario run's ``simulation``).
        state_type: the ``State`` class of the package the simulation was built with.

    Attributes:
        q: (n,) the plant's configuration, rad | m; k: steps taken; start: the time
        the last task switch is due, s (0 without switches).
    """

    def __init__(self, sim: Any, state_type: Any) -> None:
        self.stack, self.dt, self.v_max = sim.stack, sim.dt, sim.robot.v_max
        self.State = state_type
        self.on = {e.task: e.t for e in sim.events}
        self.start = max(self.on.values()) if self.on else 0.0
        self.q = np.array(sim.q0, dtype=float)
        self.k = 0

    def step(self) -> float:
        """One control step; returns the time ``stack.solve`` took, s."""
        t = self.k * self.dt
        for task in self.stack.tasks:  # the scenario's TaskSwitch events, applied by hand
            if task.name in self.on and t >= self.on[task.name] - 1e-9:
                task.set_active(True)
        state = self.State(t, self.q)
        t0 = time.perf_counter()
        v = self.stack.solve(state, self.dt)
        elapsed = time.perf_counter() - t0
        self.q = self.q + self.dt * np.clip(v, -self.v_max, self.v_max)
        self.k += 1
        return elapsed
