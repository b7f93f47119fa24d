"""No wind-up: long runs mixing rich excitation, subspace excitation and rest.

At ρ = 0.8 an unexcited pivot overflows after about 3,200 steps without a bound.
This test runs 10⁵ updates of the list form and 5·10⁴ of the numpy form (a Python
loop of ~10–20 µs a step, detector included), with subspace and rest phases of
10⁴ and 5·10³ steps, beyond the overflow horizon. The 10⁶-update run, with phases
twice as long, is in ``benchmarks/bench_estimator.py`` (recorded in benchmarks/RESULTS.md); both use
the schedule of :func:`sparedof.estimation.windup.long_run`.
"""

from __future__ import annotations

import numpy as np
import pytest

from sparedof.estimation import JacobianEstimator
from sparedof.estimation.windup import long_run, rank_deficient_plant


@pytest.mark.parametrize(
    "python_max_n,total,phase",
    [(100, 100_000, 10_000), (0, 50_000, 5_000)],
    ids=["list-form", "numpy-form"],
)
def test_long_mixed_run_stays_finite_and_sound(python_max_n, total, phase):
    n, m = 5, 8
    J = rank_deficient_plant(m, n, rank=n - 1, seed=3)
    est = JacobianEstimator(
        100.0 * np.vstack([np.eye(n)] * 2)[:m],
        rho=0.8,
        detector="gap",
        python_max_n=python_max_n,
    )
    report = long_run(est, J, total, seed=1, subspace=phase, rest=phase, single=phase // 2)
    assert report.updates == total
    assert report.all_finite
    assert report.d_max <= est.d_max  # the clamp holds
    assert report.min_d > 0.0
    # after every rich phase the estimate is sound again. The floor is the sensor
    # noise: 0.01 px on ~1 px steps with a memory of ~5 samples gives ~1e-2.
    assert max(report.rich_errors) < 3e-2, report.rich_errors
    # within a subspace phase the excited part stays right
    assert max(report.subspace_errors) < 5e-2, report.subspace_errors
    # rest phases changed nothing: skipped by the dead zone
    assert report.rest_accepted == 0
    # the redundancy was found and kept through everything
    _, _, Vt = np.linalg.svd(J)
    assert est.rank == n - 1
    cos = abs(float(est.redundant_directions[:, 0] @ Vt[-1]))
    assert np.degrees(np.arccos(min(1.0, cos))) < 2.0
    assert not [ev for ev in est.detections if ev.kind == "release"]


def test_without_the_bound_it_overflows():
    """The reason for the bound: the textbook update at ρ = 0.8 overflows, then NaN."""
    est = JacobianEstimator(np.ones((2, 3)), rho=0.8, d_max=np.inf, dead_zone=0.0)
    h = np.array([1e-3, 0.0, 0.0])  # excitation confined to joint 1
    with np.errstate(over="ignore", invalid="ignore"):
        for _ in range(3300):
            est.update(h, np.array([1e-3, 0.0]))
    assert not np.all(np.isfinite(est.d))
    bounded = JacobianEstimator(np.ones((2, 3)), rho=0.8)
    for _ in range(3300):
        bounded.update(h, np.array([1e-3, 0.0]))
    assert np.all(np.isfinite(bounded.d)) and bounded.d.max() <= 1e10
    np.testing.assert_allclose(bounded.J[:, 0], [1.0, 0.0], atol=1e-9)
