"""The paper arm's case 2 with 40 % of its feature points wrong in every frame from the
first one (issue 12: tracking holds, inlier RMS ≤ 2× clean), through the scenario a user
runs (tasks/paper_4dof.py). The RMS is of the true features (Pinocchio), never the
controller's view."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from benchmarks.bench_faults import true_image_error

from sparedof.scenario import load_scenario

SCENARIO = Path(__file__).resolve().parents[1] / "tasks" / "paper_4dof.py"
SECONDS = 15.0


@pytest.fixture(scope="module")
def paper():
    return load_scenario(SCENARIO)


def _inlier_rms(paper, **faults) -> float:
    """Image RMS of the true features against the target after 1 s, px."""
    run = paper.build({"case": "2", "duration": SECONDS, **faults}).runs[-1]
    features = run.simulation.truth["servo"].features
    log = run.execute(progress=False)
    return float(np.sqrt(np.mean(true_image_error(log, features, 1.0) ** 2)))


@pytest.mark.parametrize("outlier_px", [300.0, 0.0], ids=["300 px", "anywhere"])
def test_forty_percent_outliers_tracking_holds(paper, outlier_px: float) -> None:
    clean = _inlier_rms(paper)
    worst = max(
        _inlier_rms(paper, outliers=0.4, outlier_px=outlier_px, seed=seed) for seed in range(10)
    )
    # before the gate tested its slope part at p = 1e-2: up to 27 px (anywhere, seed 6)
    assert worst <= 2.0 * clean
