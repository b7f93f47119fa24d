"""OutlierGate: a χ² gate on prediction residuals with a robust slope scale, tested on
synthetic residual streams (independent of any servo)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from sparedof.errors import ConfigurationError, ShapeError
from sparedof.estimation.robust import OutlierGate, chi2_quantile


@pytest.mark.parametrize("p", [0.25, 0.5, 0.999999])
def test_chi2_quantile_against_scipy(p: float) -> None:
    for d in (1, 2):  # exact forms
        assert chi2_quantile(d, p) == pytest.approx(stats.chi2.ppf(p, d), rel=1e-9)
    if p < 0.9:  # Wilson–Hilferty, used for the scale's quartile
        for d in (3, 6):
            assert chi2_quantile(d, p) == pytest.approx(stats.chi2.ppf(p, d), rel=0.02)


def _stream(rng, frames, P=4, slope=200.0, noise=0.2):
    """One-step residuals of a good estimate: slope·|Δθ| per point plus noise, px."""
    for _ in range(frames):
        motion = rng.uniform(0.005, 0.03)
        r = rng.normal(0.0, 1.0, (P, 2)) * (slope * motion / np.sqrt(2)) + rng.normal(
            0.0, noise, (P, 2)
        )
        yield r, motion


def _screen(gate, r, motion, P=4):
    return gate.screen(r, np.full(P, motion), np.ones(P, bool), r, motion)


def test_one_spike_and_a_burst_are_rejected_alone() -> None:
    rng = np.random.default_rng(0)
    gate = OutlierGate(4)
    flags = []
    for k, (r, motion) in enumerate(_stream(rng, 400)):
        if k == 100 or 200 <= k < 206:  # one bad frame, then a burst on point 2
            r[2] += [300.0, 0.0]
        flags.append(_screen(gate, r, motion))
    flags = np.array(flags)
    bad = np.zeros_like(flags)
    bad[100, 2] = bad[200:206, 2] = True
    assert not flags[bad].any()  # every bad frame rejected
    assert flags[~bad].mean() > 0.999  # and (nearly) every good one kept
    assert gate.rejected[2] >= 7


@pytest.mark.parametrize("where", ["300 px", "anywhere"])
def test_forty_percent_outliers(where: str) -> None:
    rng = np.random.default_rng(1)
    gate = OutlierGate(4)
    kept_good = kept_bad = n_good = n_bad = 0
    for r, motion in _stream(rng, 2000):
        wrong = rng.random(4) < 0.4
        if where == "300 px":
            phi = rng.uniform(0, 2 * np.pi, 4)
            r[wrong] += 300.0 * np.column_stack([np.cos(phi), np.sin(phi)])[wrong]
        else:
            r[wrong] = rng.uniform(-400.0, 400.0, (int(wrong.sum()), 2))
        ok = _screen(gate, r, motion)
        kept_good += (ok & ~wrong).sum()
        kept_bad += (ok & wrong).sum()
        n_good += (~wrong).sum()
        n_bad += wrong.sum()
    assert kept_good / n_good > 0.99
    assert kept_bad / n_bad < 0.02  # only wrong points that landed near the truth


def test_forty_percent_outliers_while_the_estimate_converges() -> None:
    """The start of a run: the estimate's error (the slope) falls 50-fold over 150
    frames of large motion (0.05-0.13 rad, the paper arm's first seconds), while 40 %
    of the points are anywhere. Wrong points let through then would corrupt Ĵ: the
    slope part of the gate is tested at p = 1e-2 (at 1e-6, 3.6-6.2 % got through)."""
    kept_bad = n_bad = kept_good = n_good = 0
    for seed in range(3):
        rng = np.random.default_rng(seed)
        gate = OutlierGate(4)
        for k in range(150):
            slope = 500.0 * np.exp(-k / 30.0) + 10.0
            motion = rng.uniform(0.05, 0.13)
            r = rng.normal(0.0, 1.0, (4, 2)) * (slope * motion / np.sqrt(2))
            wrong = rng.random(4) < 0.4
            r[wrong] = rng.uniform(-400.0, 400.0, (int(wrong.sum()), 2))
            ok = _screen(gate, r, motion)
            kept_bad += (ok & wrong).sum()
            kept_good += (ok & ~wrong).sum()
            n_bad += wrong.sum()
            n_good += (~wrong).sum()
    assert kept_bad / n_bad < 0.03
    assert kept_good / n_good > 0.99


def test_a_lasting_change_is_accepted_within_a_few_frames() -> None:
    """Every point's residual grows tenfold at once (the plant changed): escalation
    takes them back within a few frames, rather than locking every point out."""
    rng = np.random.default_rng(2)
    gate = OutlierGate(4)
    for r, motion in _stream(rng, 200):
        _screen(gate, r, motion)
    accepted_at = None
    for k, (r, motion) in enumerate(_stream(rng, 50, slope=2000.0)):
        if _screen(gate, r, motion).all() and accepted_at is None:
            accepted_at = k
    assert accepted_at is not None and accepted_at <= 6


def test_reanchoring_takes_back_a_point_that_jumped_for_real() -> None:
    rng = np.random.default_rng(3)
    gate = OutlierGate(4)
    P = 4
    for r, motion in _stream(rng, 100):
        _screen(gate, r, motion)
    kept = []
    for r, motion in _stream(rng, 10):
        anchor = r.copy()
        if not gate.reanchored[1]:  # moved 50 px and stays: good one-step residuals
            anchor[1] += [50.0, 0.0]
        kept.append(gate.screen(anchor, np.full(P, motion), np.ones(P, bool), r, motion)[1])
    assert not kept[0] and kept[gate.reanchor - 1]
    assert gate.reanchored[1] == 1


def test_bad_arguments() -> None:
    with pytest.raises(ConfigurationError, match="reanchor"):
        OutlierGate(4, reanchor=1)
    with pytest.raises(ConfigurationError, match="points"):
        OutlierGate(0)
    with pytest.raises(ShapeError, match="gate"):
        OutlierGate(2).screen(
            np.zeros((3, 2)), np.zeros(2), np.ones(2, bool), np.zeros((2, 2)), 0.1
        )
