"""tasks/urdf_swap.py and the limits: automatic starts keep a margin from every limit,
a q0 outside a limit and a tool frame on the base are clear errors, and a run holds
the limits with either resolution."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import sparedof as sd
from sparedof.errors import ConfigurationError
from sparedof.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def swap():
    return load_scenario(ROOT / "tasks" / "urdf_swap.py")


@pytest.fixture(scope="module")
def kinova() -> sd.Robot:
    return sd.Robot.load("kinova")


def test_automatic_start_keeps_a_margin_from_every_limit(swap, kinova):
    """Kinova's neutral configuration sits on the lower limits of three joints."""
    mod = swap.module
    frame = str(kinova.frame_names[-1])
    q0 = mod.start_configuration(kinova, frame, np.zeros(3))
    lo, hi = kinova.q_min, kinova.q_max
    b = np.isfinite(hi - lo)
    lo, hi = lo[b], hi[b]
    margin = mod.LIMIT_MARGIN * (hi - lo)
    assert np.all(q0[b] >= lo + margin) and np.all(q0[b] <= hi - margin)
    neutral = np.asarray(kinova.q_neutral, float)[b]
    assert np.any((neutral <= lo + margin) | (neutral >= hi - margin))


def test_q0_outside_a_limit_is_a_clear_error(swap, panda):
    q0 = 0.5 * (panda.q_min + panda.q_max)
    q0[3] = panda.q_max[3] + 0.2
    text = ",".join(f"{x:.4f}" for x in q0)
    with pytest.raises(ConfigurationError, match="panda_joint4") as info:
        swap.build({"urdf": "panda", "q0": text})
    assert "violates the joint limits" in str(info.value)


def test_tool_frame_on_the_base_is_a_clear_error(swap):
    with pytest.raises(ConfigurationError, match="does not move"):
        swap.build({"urdf": "panda", "tool_frame": "panda_link0"})


@pytest.mark.parametrize("solver", ["pinv", "qp"])
def test_short_run_holds_the_limits(swap, solver):
    (run,) = swap.build({"urdf": "kinova", "solver": solver, "duration": 3.0}).runs
    log = run.execute(progress=False)
    robot = run.simulation.robot
    outside = np.maximum(np.maximum(robot.q_min - log.q, log.q - robot.q_max), 0.0)
    assert float(outside.max()) <= 1e-9
