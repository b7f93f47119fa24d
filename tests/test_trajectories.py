"""Target paths: the paper's circle (geometry, timing, hold), velocity by finite
differences, parametric paths, and the errors."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sparedof import errors
from sparedof.trajectories import Circle, ParametricPath


@pytest.fixture
def paper() -> Circle:
    return Circle(center=[0.6, -0.05, 0.55], diameter=0.1, period=5.0, cycles=10)


def test_paper_circle_geometry(paper: Circle) -> None:
    assert paper.duration == pytest.approx(50.0)
    np.testing.assert_allclose(paper(0.0), [0.6, 0.0, 0.55])  # through the start tip
    np.testing.assert_allclose(paper.position(1.25), [0.6, -0.05, 0.60])  # quarter turn: +z
    np.testing.assert_allclose(paper.position(2.5), [0.6, -0.10, 0.55])
    np.testing.assert_allclose(paper.position(5.0), paper(0.0), atol=1e-15)
    ts = np.linspace(0.0, 50.0, 401)
    P = paper.positions(ts)
    assert P.shape == (401, 3)
    np.testing.assert_allclose(P[:, 0], 0.6)  # in the y-z plane
    np.testing.assert_allclose(np.linalg.norm(P - paper.center, axis=1), 0.05)
    assert paper.sample(10).shape == (10, 3)


def test_holds_still_outside_its_duration(paper: Circle) -> None:
    end = paper.position(50.0)
    np.testing.assert_array_equal(paper.position(51.0), end)
    np.testing.assert_array_equal(paper.position(1e6), end)
    np.testing.assert_array_equal(paper.position(-3.0), paper.position(0.0))
    np.testing.assert_array_equal(paper.velocity(60.0), 0.0)
    fractional = Circle([0, 0, 0], 2.0, 4.0, cycles=0.25)  # a quarter turn, then hold
    np.testing.assert_allclose(fractional.position(100.0), [0.0, 0.0, 1.0], atol=1e-15)


def test_velocity_matches_finite_differences(paper: Circle, rng: np.random.Generator) -> None:
    for t in rng.uniform(0.1, 49.9, 10):
        h = 1e-6
        fd = (paper.position(t + h) - paper.position(t - h)) / (2 * h)
        np.testing.assert_allclose(paper.velocity(t), fd, rtol=1e-6, atol=1e-9)
    assert np.linalg.norm(paper.velocity(1.0)) == pytest.approx(math.pi * 0.1 / 5.0)


def test_other_planes_and_start_angle() -> None:
    c = Circle([0, 0, 1], 1.0, 2.0, normal=[0, 0, 3], start_angle=math.pi / 2)
    np.testing.assert_allclose(c.normal, [0, 0, 1])
    np.testing.assert_allclose(np.cross(c.e1, c.e2), c.normal)
    P = c.positions(np.linspace(0, 2, 50))
    np.testing.assert_allclose(P[:, 2], 1.0)
    np.testing.assert_allclose(c(0.0), [0, 0, 1] + 0.5 * c.e2, atol=1e-15)
    d = Circle([0, 0, 0], 1.0, 1.0, normal=[0, 1, 0])  # normal along y: e1 falls back to z
    assert abs(d.e1 @ d.normal) < 1e-15 and np.linalg.norm(d.e1) == pytest.approx(1.0)


def test_parametric_path() -> None:
    line = ParametricPath(lambda t: [t, 2.0 * t, 0.0], duration=2.0)
    np.testing.assert_allclose(line(1.0), [1.0, 2.0, 0.0])
    np.testing.assert_allclose(line(5.0), [2.0, 4.0, 0.0])  # held at its end
    np.testing.assert_allclose(line.positions([0.0, 0.5]), [[0, 0, 0], [0.5, 1.0, 0]])
    with pytest.raises(errors.ShapeError, match="fn"):
        ParametricPath(lambda t: [t, t], duration=1.0)
    late = ParametricPath(lambda t: [t, 0.0, np.nan if t > 0.5 else 0.0], duration=1.0)
    with pytest.raises(errors.NonFiniteError):
        late(0.9)
    with pytest.raises(errors.ConfigurationError, match="callable"):
        ParametricPath([0, 0, 0], 1.0)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"diameter": 0.0}, "diameter"),
        ({"period": -1.0}, "period"),
        ({"cycles": float("inf")}, "cycles"),
        ({"normal": [0, 0, 0]}, "normal"),
        ({"center": [0, 0]}, "center"),
        ({"start_angle": float("nan")}, "start_angle"),
        ({"diameter": "big"}, "diameter"),
    ],
)
def test_circle_errors(kwargs: dict, match: str) -> None:
    args = {"center": [0, 0, 0], "diameter": 0.1, "period": 5.0, "cycles": 1.0} | kwargs
    with pytest.raises(errors.SparedofError, match=match):
        Circle(**args)


def test_bad_time(paper: Circle) -> None:
    with pytest.raises(errors.ConfigurationError, match="NaN"):
        paper.position(float("nan"))
    with pytest.raises(errors.ConfigurationError, match="time"):
        paper.position("now")  # type: ignore[arg-type]
    with pytest.raises(errors.ConfigurationError, match="n >= 2"):
        paper.sample(1)
