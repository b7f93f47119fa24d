"""Designed excitation: the extra rows an adaptive task adds to move along candidates.

An estimator that certifies redundancy (``sparedof.estimation.CertifiedEstimator``)
asks, through ``excitation_request()``, for motion along the joint directions it has
not decided yet, with an amplitude each (rad | m). This helper turns the request
into rows of the task: ``g Dᵀ`` with the error ``g u / K`` (K the task gain), so the
stack's K e asks for the joint velocity u along D, on top of the task's own command:

    u_i(k) = a_i (s_i(k+1) − s_i(k)) / Δt,   s_i(k) = ±1 at random (seeded),

a random ±a_i position offset along D_i, new at every step: every direction is
excited independently of the others and of the task's own (smoother) motion, at the
highest frequency, which the task's error feedback cannot cancel and the evidence
fit resolves best (docs/notes/discovery.md). The rows are scaled by
g = max(ROW_SCALE, σ₁ of the task's Jacobian), far above any damping.

Directions inside what the task already spares (the estimator's latched redundancy,
kept under excitation so the statement can be renewed) get no rows: the levels
below act in that room and would cancel the signal. Their velocity,
``spared_velocity``, is added by the stack after every level
(``Task.spared_excitation``, ``sparedof.resolve.spared_motion``).
"""

from __future__ import annotations

from typing import Any

import numpy as np

#: Smallest scale of the excitation rows (task units per rad), against a damping of ~20.
ROW_SCALE = 1000.0


class Excitation:
    """Rows of designed excitation for one adaptive task.

    Args:
        n: joints.
        seed: seed of the random signs.
    """

    def __init__(self, n: int, seed: int = 0) -> None:
        self.n = n
        self._rng = np.random.default_rng(seed)
        self._signs = np.ones(n)
        self._rows = np.zeros((0, n))
        self._err = np.zeros(0)
        self.velocity = np.zeros(n)
        self.spared_velocity = np.zeros(n)
        #: (n,) the joint displacement this step's velocity is designed to make, rad | m
        self.displacement = np.zeros(n)

    def plan(self, estimator: Any, J: np.ndarray, gain: float, dt: float | None) -> None:
        """Read the estimator's request and build this step's rows (none without one)."""
        request = getattr(estimator, "excitation_request", None)
        if request is None or dt is None or dt <= 0.0 or gain <= 0.0:
            self._still()
            return
        D, amps = request()
        j = D.shape[1]
        if j == 0:
            self._still()
            return
        new = self._rng.choice((-1.0, 1.0), size=self.n)
        step = amps * (new[:j] - self._signs[:j])
        u = step / dt
        self._signs = new
        # directions inside what the task spares are moved after the whole stack (the
        # levels below would otherwise cancel the signal in the room they are given)
        N = getattr(estimator, "redundant_directions", None)
        inside = np.zeros(j, dtype=bool)
        if N is not None and np.ndim(N) == 2 and np.shape(N)[1]:
            inside = np.linalg.norm(np.asarray(N).T @ D, axis=0) > 1.0 - 1e-6
        s1 = float(np.linalg.norm(J, 2)) if J.size else 0.0
        g = max(ROW_SCALE, s1)
        out = ~inside
        self._rows = g * D[:, out].T
        self._err = g * u[out] / gain
        self.velocity = D @ u
        self.spared_velocity = D[:, inside] @ u[inside]
        self.displacement = D @ step

    def _still(self) -> None:
        """No request: no rows and no designed motion this step."""
        self._rows = np.zeros((0, self.n))
        self._err = np.zeros(0)
        self.velocity = np.zeros(self.n)
        self.spared_velocity = np.zeros(self.n)
        self.displacement = np.zeros(self.n)

    def stack(self, J: np.ndarray, e: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(J, e) with this step's excitation rows below (the same arrays without)."""
        if self._rows.shape[0] == 0:
            return J, e
        return np.vstack([J, self._rows]), np.concatenate([e, self._err])
