"""Probe: excitation of the joint directions an estimator has not seen (unknown is not
redundant), and its never-finishing form, the dither."""

from __future__ import annotations

import numpy as np
import pytest

from sparedof.errors import ConfigurationError
from sparedof.estimation import JacobianEstimator
from sparedof.tasks import Probe, State

DT = 0.01  # s


def _drive(probe: Probe, est: JacobianEstimator, J: np.ndarray, steps: int, t0: float = 0.0):
    """Apply the probe's own velocity (gain 1: v = Jᵀ e for orthonormal rows) to a linear
    plant Δx = J Δθ and feed the estimator. Returns the velocities applied."""
    q = np.zeros(J.shape[1])
    vs = []
    for k in range(steps):
        state = State(t0 + k * DT, q)
        probe.observe(state)
        v = probe.jacobian(state).T @ probe.error(state)
        vs.append(v)
        q = q + v * DT
        est.update(v * DT, J @ (v * DT))
    return np.array(vs)


def test_all_mode_excites_every_direction_then_finishes(rng) -> None:
    J = rng.normal(size=(4, 5)) * 100
    est = JacobianEstimator(np.zeros((4, 5)), detector="gap")
    probe = Probe(est, amplitude=0.1, frequency=2.0, directions="all", threshold=3.0)
    vs = _drive(probe, est, J, 2000)
    assert not probe.active and probe.finished_at is not None
    assert probe.min_excitation >= 3.0
    assert np.linalg.matrix_rank(vs[: int(probe.finished_at / DT)]) == 5
    np.testing.assert_array_equal(vs[-1], 0.0)  # done: a single zero row
    assert probe.metrics()["probing"] == 0.0


def test_unexcited_mode_probes_only_what_was_not_seen(rng) -> None:
    n = 4
    J = rng.normal(size=(3, n)) * 100
    est = JacobianEstimator(np.zeros((3, n)), detector="gap")
    for k in range(200):  # rich motion in joints 1 and 2 only
        d = np.array([np.sin(0.3 * k), np.cos(0.2 * k), 0.0, 0.0]) * 1e-3
        est.update(d, J @ d)
    probe = Probe(est, amplitude=0.1, threshold=5.0)
    state = State(0.0, np.zeros(n))
    probe.observe(state)
    V = probe.jacobian(state).T
    assert V.shape == (n, 2)
    # the probed span is the never-excited joints 3 and 4
    np.testing.assert_allclose(V[:2], 0.0, atol=1e-9)


def test_dither_never_finishes(rng) -> None:
    J = rng.normal(size=(2, 3)) * 100
    est = JacobianEstimator(np.zeros((2, 3)), detector="gap")
    dither = Probe.dither(est, amplitude=0.05)
    vs = _drive(dither, est, J, 1500)
    assert dither.active and dither.name == "dither"
    assert np.abs(vs[-100:]).max() > 0.01  # still moving
    assert np.abs(vs).max() <= 0.05 * np.sqrt(3) + 1e-12  # amplitude per direction


def test_bad_arguments() -> None:
    with pytest.raises(ConfigurationError, match="no detector"):
        Probe(JacobianEstimator(np.zeros((2, 3))))
    est = JacobianEstimator(np.zeros((2, 3)), detector="gap")
    with pytest.raises(ConfigurationError, match="directions"):
        Probe(est, directions="some")
    with pytest.raises(ConfigurationError, match="amplitude"):
        Probe(est, amplitude=-1.0)
