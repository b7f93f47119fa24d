"""Missing features and fault injection: the Measurement contract, FaultySensor, and the
estimator's row-masked update (rows without data at both ends are no evidence)."""

from __future__ import annotations

import numpy as np
import pytest

from sparedof.errors import ConfigurationError, NameNotFound, NonFiniteError, ShapeError
from sparedof.estimation import JacobianEstimator
from sparedof.faults import FaultySensor, Occlusion, parse_occlusions
from sparedof.features import paper_rig
from sparedof.measurement import Measurement, as_measurement
from sparedof.sim import FeatureSensor
from sparedof.tasks import State


@pytest.fixture(scope="module")
def rig():
    return paper_rig()


def test_measurement_contract() -> None:
    x = np.array([1.0, np.nan, 3.0, 4.0])
    m = as_measurement("s", x, 4)
    np.testing.assert_array_equal(m.valid, [True, False, True, True])
    m2 = as_measurement(
        "s", Measurement(np.array([1.0, 2.0, 3.0, 4.0]), [True, True, False, True]), 4
    )
    assert np.isnan(m2.x[2]) and m2.valid.tolist() == [True, True, False, True]
    clean = as_measurement("s", [1.0, 2.0], 2)
    assert clean.valid.all() and not clean.valid.flags.writeable
    with pytest.raises(NonFiniteError, match="inf"):
        as_measurement("s", [1.0, np.inf], 2)
    with pytest.raises(ShapeError, match="s"):
        as_measurement("s", [1.0, 2.0, 3.0], 2)
    with pytest.raises(ShapeError, match="valid"):
        as_measurement("s", Measurement(np.zeros(2), np.ones(3, bool)), 2)


def test_occlusion_specs() -> None:
    assert parse_occlusions("point1@10:12; cam2/point2@1.5:2") == [
        Occlusion("point1", 10.0, 12.0),
        Occlusion("cam2/point2", 1.5, 2.0),
    ]
    assert parse_occlusions("") == []
    for bad in ("point1", "point1@12:10", "point1@a:b", "@1:2"):
        with pytest.raises(ConfigurationError, match="name@t0:t1"):
            parse_occlusions(bad)


def test_faulty_sensor_statistics(rig) -> None:
    base = FeatureSensor(rig.features)
    fs = FaultySensor(base, outliers=0.3, outlier_px=300.0, missing=0.2, seed=3)
    true = rig.features.value(rig.q0).reshape(4, 2)
    wrong = hidden = 0
    frames = 2000
    for k in range(frames):
        m = fs(State(k * 0.033, rig.q0))
        pts = m.x.reshape(4, 2)
        assert fs(State(k * 0.033, rig.q0)) is m  # the same frame at the same time
        w = fs.last_outliers
        np.testing.assert_allclose(np.linalg.norm(pts[w] - true[w], axis=1), 300.0)
        np.testing.assert_array_equal(pts[~w & ~fs.last_hidden], true[~w & ~fs.last_hidden])
        assert np.isnan(pts[fs.last_hidden]).all() and fs.last_hidden.sum() <= 1
        wrong += w.sum()
        hidden += fs.last_hidden.any()
    assert abs(wrong / (4 * frames) - 0.3 * 0.95) < 0.03  # wrong unless also hidden
    assert abs(hidden / frames - 0.2) < 0.03
    anywhere = FaultySensor(base, outliers=1.0, seed=1)
    x = anywhere(State(0.0, rig.q0)).x.reshape(4, 2)
    assert ((x >= 0) & (x <= [640, 480])).all()


def test_occlusion_hides_the_point_in_both_cameras(rig) -> None:
    fs = FaultySensor(FeatureSensor(rig.features), occlude="point1@0.1:0.2")
    names = fs.point_names
    assert names == ["cam1/point1", "cam1/point2", "cam2/point1", "cam2/point2"]
    for t, hidden in ((0.05, []), (0.1, [0, 2]), (0.19, [0, 2]), (0.2, [])):
        m = fs(State(t, rig.q0))
        assert np.flatnonzero(~m.valid.reshape(4, 2).all(axis=1)).tolist() == hidden
    with pytest.raises(NameNotFound, match="point1"):
        FaultySensor(FeatureSensor(rig.features), occlude="tip@1:2")
    with pytest.raises(ConfigurationError, match="outliers"):
        FaultySensor(FeatureSensor(rig.features), outliers=1.5)


def _estimator() -> JacobianEstimator:
    J0 = np.arange(1.0, 9.0).reshape(4, 2)
    return JacobianEstimator(J0, rho=0.9, P0=np.eye(2), covariance="plain")


def test_row_masked_update_against_the_equations() -> None:
    est, ref = _estimator(), _estimator()
    h = np.array([0.02, -0.01])
    dx = np.array([0.5, np.nan, 0.1, np.nan])
    rows = np.isfinite(dx)
    J, P = est.J.copy(), est.P.copy()
    assert est.update(h, dx, rows=rows)
    K = P @ h / (0.9 + h @ P @ h)  # RLS gain, eq. (5)
    expect = J.copy()
    expect[rows] += np.outer(np.nan_to_num(dx)[rows] - J[rows] @ h, K)
    np.testing.assert_allclose(est.J, expect, rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(est.J[~rows], J[~rows])  # no data: untouched
    # all rows given equals no mask, bit for bit; no row: no update, nothing changes
    full = np.array([0.5, 0.2, 0.1, -0.3])
    ref.update(h, full)
    est2 = _estimator()
    est2.update(h, full, rows=np.ones(4, bool))
    np.testing.assert_array_equal(est2.J, ref.J)
    before = est2.J.copy()
    assert not est2.update(h, full, rows=np.zeros(4, bool))
    np.testing.assert_array_equal(est2.J, before)
    with pytest.raises(ShapeError, match="rows"):
        est2.update(h, full, rows=np.ones(3, bool))
