"""One set of defaults (issue 11 item 3): the scenarios' servos use the library's estimator,
and a JacobianEstimator without a detector spares nothing (its documented default)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from sparedof.estimation import CertifiedEstimator, JacobianEstimator
from sparedof.scenario import load_scenario
from sparedof.tasks import AdaptiveVisualServo
from sparedof.tasks.base import State

ROOT = Path(__file__).resolve().parents[1]
SETTINGS = ("window", "refresh", "resolution", "tilt", "keep_tilt", "confidence", "confirm",
            "grow_confirm", "stale", "stale_along", "budget", "amplitude", "min_fraction",
            "maintain", "identify")  # fmt: skip


def _same_as_the_library(est: object, m: int, n: int) -> None:
    reference = CertifiedEstimator(np.zeros((m, n)))
    assert isinstance(est, CertifiedEstimator)
    for key in SETTINGS:
        assert getattr(est, key) == getattr(reference, key), key
    assert est.control.rho == reference.control.rho
    np.testing.assert_array_equal(est.control.P, reference.control.P)
    np.testing.assert_array_equal(est.control.J, reference.control.J)  # no prior


def test_the_servo_without_an_estimator_builds_the_library_default() -> None:
    J = np.random.default_rng(0).normal(size=(4, 6))
    servo = AdaptiveVisualServo(lambda s: J @ s.q, np.zeros(4))
    servo.observe(State(0.0, np.zeros(6)))
    _same_as_the_library(servo.estimator, 4, 6)


@pytest.mark.parametrize(
    ("task", "servos"), [("urdf_swap.py", ["servo"]), ("panda_cascade.py", ["hand", "hand2"])]
)
def test_the_scenarios_use_the_library_default(task: str, servos: list[str]) -> None:
    scenario = load_scenario(ROOT / "tasks" / task)
    params = {"solver": "pinv"} if task == "panda_cascade.py" else {}
    (run,) = scenario.build(params).runs
    for name in servos:
        _same_as_the_library(run.simulation.stack.task(name).estimator, 4, run.simulation.robot.nv)


def test_a_jacobian_estimator_without_detector_spares_nothing() -> None:
    """detector=None is the default: the bare eq. (4) estimate, no redundancy found."""
    rng = np.random.default_rng(1)
    J = rng.normal(size=(4, 3)) @ rng.normal(size=(3, 5))  # rank 3 on 5 joints
    est = JacobianEstimator(np.zeros((4, 5)))
    for _ in range(300):
        h = 0.01 * rng.normal(size=5)
        est.update(h, J @ h)
    assert est.detector is None and est.detections == []
    assert est.redundant_directions.shape == (5, 0) and est.rank == 5
    np.testing.assert_allclose(est.J, J, atol=1e-6)  # it learnt the plant, spared nothing
