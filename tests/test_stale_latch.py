"""A latch the gap detector can neither renew nor release goes stale with the motion.

The paper arm's case 2 with 5 % outliers at 300 px, seed 5 (benchmarks/bench_faults.py;
docs/notes/trackers.md): after the detection the posture swings θ₃, the model error of
the one-step innovations lifts the online noise estimate over its floor, and from then
on no check can track N (z·u ≫ 0.2 σ_r) nor release it (‖Ĵ N‖ < z·u). Before the fix
the latched N stayed frozen from 4.65 s to 5.58 s while the arm moved ~0.2 rad along it
and the true null space turned away (33.6° at 5.5 s).
"""

from __future__ import annotations

import numpy as np
import pytest

from sparedof.estimation.detectors import GapDetector
from sparedof.scenario import find_task_file, load_scenario
from sparedof.subspace import largest_angle_deg, null_space

PARAMS = {"case": "2", "outliers": 0.05, "outlier_px": 300.0, "seed": 5, "duration": 5.6}
STALE_ALONG = 0.05  # rad along N: the certified estimator's stale_along
STALE = 0.075  # rad in all: half its stale, its budget after a failed renewal


def _servo(run):
    for level in run.simulation.stack.tasks:
        for t in getattr(level, "tasks", None) or [level]:
            inner = getattr(t, "inner", t)
            if getattr(inner, "name", "") == "servo":
                return inner
    raise LookupError("no servo")


@pytest.fixture(scope="module")
def frozen_run():
    """Per accepted update of the real run: (Δθ, σ̂, the latched N, the truth's angle)."""
    (run,) = load_scenario(find_task_file("paper_4dof.py")).build(PARAMS).runs
    servo = _servo(run)
    est = servo.estimator
    feats = run.simulation.truth["servo"].features
    steps: list[tuple[np.ndarray, float, np.ndarray, float]] = []
    update = est.update

    def spy(dtheta, dx, rows=None, *, frames=1):  # the real update, recorded
        accepted = update(dtheta, dx, rows, frames=frames)
        if accepted:
            N = est.redundant_directions
            q = servo._q_prev  # the configuration of this observation
            T = null_space(feats.jacobian(q), 1e-6, 1e-9)
            angle = largest_angle_deg(N, T) if N.shape[1] else float("nan")
            steps.append((np.array(dtheta, dtype=float), est.noise, N, angle))
        return accepted

    est.update = spy
    log = run.execute(progress=False)
    return est, steps, log


def test_the_run_reaches_the_mechanism(frozen_run) -> None:
    """The run latches, and later holds N under an online σ̂ > 0 (no sensor noise)."""
    est, steps, log = frozen_run
    assert isinstance(est.detector, GapDetector)
    kinds = [d.kind for d in log.detections]
    assert kinds[:2] == ["detect", "release"]
    latched_noisy = [s for s in steps if s[2].shape[1] and s[1] > 0.0]
    assert latched_noisy, "the latch never met an online noise estimate"


def test_an_unrenewed_latch_is_released_within_the_stale_budget(frozen_run) -> None:
    """No stretch where σ̂ > 0 and N stays the same array (neither tracked nor released)
    lasts beyond the budget: the motion along the frozen N (or in all) since it froze
    stays within stale_along (stale / 2) plus one step's motion; the release comes from
    that rule, with σ̂ > 0, not from ‖Ĵ N‖."""
    _, steps, _ = frozen_run
    frozen: np.ndarray | None = None
    drift = np.zeros(4)
    released_noisy = False
    for i, (dq, noise, N, _) in enumerate(steps):
        if N.shape[1] and noise > 0.0 and frozen is not None and N is frozen:
            drift += dq
            along = float(np.linalg.norm(N.T @ drift))
            largest = float(np.linalg.norm(dq))
            assert along <= STALE_ALONG + largest, f"frozen N moved {along:.3f} rad along"
            assert float(np.linalg.norm(drift)) <= STALE + largest
        else:
            frozen, drift = (N if N.shape[1] else None), np.zeros(4)
        if i and steps[i - 1][2].shape[1] and not N.shape[1] and noise > 0.0:
            released_noisy = True
    assert released_noisy


def test_the_budget_is_the_certified_one() -> None:
    from sparedof.estimation.detectors import STALE_ALONG_RAD, STALE_RAD

    det = GapDetector()
    assert det.stale == pytest.approx(0.5 * STALE_RAD) == pytest.approx(STALE)
    assert det.stale_along == STALE_ALONG_RAD == STALE_ALONG


def test_the_latch_stays_near_the_truth(frozen_run) -> None:
    """Measured against the truth: the latched direction is never the 30°+ lag of the
    frozen latch (the clean run's own worst is 19.5°)."""
    _, steps, _ = frozen_run
    angles = [a for *_, a in steps if not np.isnan(a)]
    assert angles and max(angles) < 28.0
