"""The stack bounds the motion along a task's spared directions and adds its spared
excitation last (sparedof.resolve.spared_motion), both resolutions."""

from __future__ import annotations

import numpy as np
import pytest

from sparedof.limits import VelocityLimit
from sparedof.resolve import Stack
from sparedof.resolve.spared_motion import within_box
from sparedof.tasks import LinearTask, Posture, State


class SparingTask(LinearTask):
    """A linear task that spares its null space at a bounded speed, with a dither."""

    def __init__(self, J: np.ndarray, e: np.ndarray, cap: float | None, dither=None) -> None:
        _, _, Vt = np.linalg.svd(J)
        super().__init__(J, e, null_space=Vt[np.linalg.matrix_rank(J) :].T, name="sparing")
        self.cap, self.dither = cap, dither

    def spared_speed(self, state: State) -> float | None:
        return self.cap

    def spared_excitation(self, state: State) -> np.ndarray | None:
        return self.dither


@pytest.mark.parametrize("solver", ["pinv", "qp"])
def test_motion_below_is_bounded_and_the_task_above_kept(solver: str) -> None:
    rng = np.random.default_rng(3)
    J = rng.normal(size=(3, 6))
    e = rng.normal(size=3)
    state = State(0.0, np.zeros(6))
    far = Posture(6, 2.0 * np.ones(6), gain=5.0)  # wants fast motion everywhere
    free = Stack([SparingTask(J, e, None), far], solver=solver).solve(state, 0.01)
    top = SparingTask(J, e, 0.05)
    v = Stack([top, far], solver=solver).solve(state, 0.01)
    N = top.null_space(state)
    assert np.linalg.norm(N.T @ free) > 0.5  # unbounded, the posture moves a lot
    assert np.linalg.norm(N.T @ v) == pytest.approx(0.05, rel=1e-6)
    # the spared task's own command is untouched (its rows see the same velocity)
    assert np.allclose(J @ v, J @ free, atol=1e-8)
    # a zero bound holds the levels below still along N
    held = Stack([SparingTask(J, e, 0.0), far], solver=solver).solve(state, 0.01)
    assert np.linalg.norm(N.T @ held) < 1e-9


@pytest.mark.parametrize("solver", ["pinv", "qp"])
def test_spared_excitation_is_added_last_within_the_box(solver: str) -> None:
    rng = np.random.default_rng(4)
    J = rng.normal(size=(3, 5))
    e = np.zeros(3)
    state = State(0.0, np.zeros(5))
    probe = SparingTask(J, e, None)
    N = probe.null_space(state)
    d = N[:, 0] * 2.0  # 2 rad/s along the first spared direction
    below = Posture(5, np.zeros(5), gain=1.0)  # would cancel any motion along N
    v = Stack([SparingTask(J, e, None, d), below], solver=solver).solve(state, 0.01)
    assert np.allclose(v, d, atol=1e-8)
    limit = VelocityLimit(v_max=0.5 * np.ones(5))
    vb = Stack([SparingTask(J, e, None, d), below], solver=solver, limits=limit).solve(state, 0.01)
    assert np.all(np.abs(vb) <= 0.5 + 1e-9)
    assert np.allclose(vb / np.linalg.norm(vb), d / np.linalg.norm(d))  # scaled, not bent


def test_within_box() -> None:
    lb, ub = -np.ones(3), np.ones(3)
    v = np.array([0.5, 0.0, -0.5])
    out = within_box(v, np.array([1.0, 0.0, 0.0]), (lb, ub))
    assert np.allclose(out, [1.0, 0.0, -0.5])
    assert np.allclose(within_box(v, np.array([1.0, 1.0, 1.0]), None), v + 1.0)
    # already on the bound and pushing out: nothing is added
    on = np.array([1.0, 0.0, 0.0])
    assert np.allclose(within_box(on, np.array([1.0, 0.0, 0.0]), (lb, ub)), on)


@pytest.mark.parametrize("solver", ["pinv", "qp"])
def test_an_idle_adaptive_task_still_spares_only_its_null_space(solver: str) -> None:
    """A servo that sees too few points for a step commands nothing, but the levels below
    may still move only along what it spares (found on the kinova at 0.1 px: one blind
    step let the posture move all 6 joints)."""
    rng = np.random.default_rng(7)
    J = rng.normal(size=(3, 6))
    blind = SparingTask(np.zeros((3, 6)), np.zeros(3), None)
    _, _, Vt = np.linalg.svd(J)
    N = Vt[3:].T
    blind._N = N  # what it had found before going blind
    blind.idle = True
    state = State(0.0, np.zeros(6))
    v = Stack([blind, Posture(6, np.ones(6), gain=1.0)], solver=solver).solve(state, 0.01)
    assert np.linalg.norm(v - N @ (N.T @ v)) < 1e-9  # only along N
    assert np.linalg.norm(N.T @ v) > 0.1  # and the posture does use it
