"""The control step's fast paths against plain references: batched point kinematics,
fixed cameras as affine maps (plain-float and numpy branches), the shifted target,
the thin SVD, the one-column level with a selection task, damped solves past the
plain-float limit, and the validation shortcuts (they must still catch bad input)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sparedof import errors
from sparedof.camera import PinholeCamera, StereoRig, _FixedProjector
from sparedof.features import FramePoints, ImageFeatures, ImageTarget
from sparedof.resolve import Stack
from sparedof.resolve.free_space import svd_full, svd_thin
from sparedof.resolve.pinv import damped_solve
from sparedof.robot import Robot
from sparedof.tasks import LinearTask, Posture, State
from sparedof.trajectories import Circle


def pixels_by_camera(cameras: list[PinholeCamera], P: np.ndarray) -> np.ndarray:
    """Camera-major, point, (u, v): each pixel from PinholeCamera.pixel, one at a time."""
    return np.concatenate([cam.pixel(p) for cam in cameras for p in P])


def panda_points(panda: Robot, count: int, rng: np.random.Generator) -> FramePoints:
    frames = ["panda_hand", "panda_link7", "panda_link6"]
    names = [frames[i % 3] for i in range(count)]
    return FramePoints(panda, names, offsets=0.05 * rng.standard_normal((count, 3)))


@pytest.mark.parametrize("count", [3, 12])  # 2·3 = 6 pairs: plain floats; 2·12 = 24: numpy
def test_feature_values_match_per_camera_projection(
    panda: Robot, rng: np.random.Generator, count: int
) -> None:
    q0 = 0.5 * (panda.q_min + panda.q_max)
    q0[3] = -1.8
    points = panda_points(panda, count, rng)
    center = points.positions(q0).mean(axis=0)
    cams = StereoRig.looking_at(center, center + np.array([[1.0, 0.3, 0.2], [1.0, -0.3, 0.2]]))
    feats = ImageFeatures(cams, points)
    for _ in range(5):
        q = q0 + 0.1 * rng.standard_normal(7)
        # the points one by one, from the robot's own per-point path
        P = np.array(
            [
                panda.frame_position(q, f, o)
                for f, o in zip(points.frames, points.offsets, strict=True)
            ]
        )
        np.testing.assert_allclose(points.positions(q), P, rtol=0, atol=1e-14)
        np.testing.assert_allclose(feats.value(q), pixels_by_camera(list(cams), P), atol=1e-9)


@pytest.mark.parametrize("count", [2, 12])
def test_projector_flags_a_point_behind_in_both_branches(count: int) -> None:
    cams = [
        PinholeCamera.looking_at([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], name="a"),
        PinholeCamera.looking_at([0.0, 1.0, 0.0], [1.0, 1.0, 0.0], name="b"),
    ]
    proj = _FixedProjector(cams)
    P = np.column_stack([np.linspace(1.0, 2.0, count), np.zeros(count), np.zeros(count)])
    x = proj.pixels(P.tolist())
    assert x is not None
    np.testing.assert_allclose(x, pixels_by_camera(cams, P), atol=1e-9)
    P[-1, 0] = -0.5  # behind both cameras
    assert proj.pixels(P.tolist()) is None
    assert proj.pixels_shifted(proj.prepare(P), (0.0, 0.0, 0.0)) is None
    assert proj.pixels_shifted(proj.prepare(P), (1.0, 0.0, 0.0)) is not None


def test_features_behind_camera_still_name_the_point(arm4dof: Robot) -> None:
    q = np.zeros(4)
    p = arm4dof.frame_position(q, "point1")
    # the camera looks away from the arm: every point is behind it
    cam = PinholeCamera.looking_at(
        p + np.array([0.0, 0.0, 0.5]), p + np.array([0.0, 0.0, 1.5]), up=(1.0, 0.0, 0.0)
    )
    feats = ImageFeatures([cam], FramePoints(arm4dof, ["point1", "point2"]))
    with pytest.raises(errors.NotVisibleError, match="point1"):
        feats.value(q)


@pytest.mark.parametrize("count", [3, 12])
def test_image_target_matches_projecting_its_points(count: int, rng: np.random.Generator) -> None:
    center = np.array([0.5, 0.0, 0.4])
    cams = StereoRig.looking_at(center, center + np.array([[1.0, 0.3, 0.2], [1.0, -0.3, 0.2]]))
    P0 = center + 0.05 * rng.standard_normal((count, 3))
    path = Circle(center, 0.1, 2.0, 3, normal=(1.0, 0.0, 0.0))
    target = ImageTarget(cams, P0, path)
    for t in (0.0, 0.3, 1.7, 5.0, 9.0):
        P = P0 + (path(t) - path(0.0))
        np.testing.assert_allclose(target(t), pixels_by_camera(list(cams), P), atol=1e-9)
        np.testing.assert_allclose(target.points(t), P, atol=1e-15)


def test_image_target_behind_camera_raises() -> None:
    cam = PinholeCamera.looking_at([0.0, 0.0, 0.0], [1.0, 0.0, 0.0])
    # the target's path carries the point from 1 m in front to 1 m behind the camera
    target = ImageTarget([cam], [[1.0, 0.0, 0.0]], lambda t: np.array([-2.0 * t, 0.0, 0.0]))
    assert target(0.0).shape == (2,)
    with pytest.raises(errors.NotVisibleError, match="behind"):
        target(1.0)


def test_check_q_fast_path_still_rejects_bad_input(arm4dof: Robot) -> None:
    q = np.zeros(4)
    assert arm4dof.check_q(q) is q  # a float vector of the right length is not copied
    for bad in (np.array([0.0, np.nan, 0.0, 0.0]), np.array([np.inf, 0.0, 0.0, 0.0])):
        with pytest.raises(errors.NonFiniteError):
            arm4dof.check_q(bad)
    big = np.array([1e308, 1e308, 0.0, 0.0])  # their sum overflows, yet q is finite
    assert arm4dof.check_q(big) is big
    with pytest.raises(errors.ShapeError):
        arm4dof.check_q(np.zeros(5))
    np.testing.assert_array_equal(arm4dof.check_q([0, 1, 2, 3]), [0.0, 1.0, 2.0, 3.0])


def test_kinematics_cache_sees_in_place_changes(arm4dof: Robot) -> None:
    q = np.zeros(4)
    points = FramePoints(arm4dof, ["point1", "point2"])
    before = points.positions(q).copy()
    q[1] = 0.3  # the same array object, new values
    after = points.positions(q)
    assert not np.allclose(before, after)
    np.testing.assert_allclose(after[0], arm4dof.frame_position(q.copy(), "point1"), atol=1e-15)


def test_thin_svd_matches_full(rng: np.random.Generator) -> None:
    for m, n in [(12, 7), (7, 7), (6, 7), (3, 9)]:
        A = rng.standard_normal((m, n))
        U, s, Vt = svd_thin(A)
        _, sf, _ = svd_full(A)
        k = min(m, n)
        assert U.shape == (m, k) and Vt.shape == (k, n)
        np.testing.assert_allclose(s, sf, rtol=1e-13)
        np.testing.assert_allclose((U * s) @ Vt, A, atol=1e-12)


@pytest.mark.parametrize("n", [7, 24])  # 24 > 16: the factors on numpy rather than floats
def test_damped_solve_is_the_damped_least_squares(rng: np.random.Generator, n: int) -> None:
    A = rng.standard_normal((n + 5, n))
    b = rng.standard_normal(n + 5)
    lam = 0.7
    U, s, Vt = svd_thin(A)
    w = damped_solve(U, s, Vt, n, b, lam)
    ref = np.linalg.solve(A.T @ A + lam * lam * np.eye(n), A.T @ b)
    np.testing.assert_allclose(w, ref, rtol=1e-10, atol=1e-12)
    # truncated to rank r: the damped solution restricted to the top r directions
    r = n - 2
    V = Vt[:r].T
    B = A @ V
    ref_r = V @ np.linalg.solve(B.T @ B + lam * lam * np.eye(r), B.T @ b)
    np.testing.assert_allclose(damped_solve(U, s, Vt, r, b, lam), ref_r, rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("joints", [None, [1, 3, 4, 6]])
@pytest.mark.parametrize("weight", [1.0, 4.0])
def test_one_column_level_with_a_posture(
    rng: np.random.Generator, joints: list[int] | None, weight: float
) -> None:
    """Level 1 leaves one direction z; the posture below moves along it by the damped
    least-squares step of J z, whatever the posture's selection and weight."""
    n = 7
    J1 = rng.standard_normal((n - 1, n))
    target = rng.standard_normal(n)
    posture = Posture(n, target, gain=2.0, joints=joints, weight=weight, damping=0.01)
    stack = Stack([LinearTask(J1, rng.standard_normal(n - 1), damping=0.0), posture])
    q = rng.standard_normal(n)
    v = stack.solve(State(0.0, q), 0.01)
    z = np.linalg.svd(J1)[2][-1]
    v1 = np.linalg.pinv(J1) @ stack.levels[0].tasks[0].error(State(0.0, q))
    idx = list(range(n)) if joints is None else joints
    S = np.eye(n)[idx] * math.sqrt(weight)
    r = math.sqrt(weight) * 2.0 * (target[idx] - q[idx])
    a = S @ z
    lam = math.sqrt(weight) * 0.01
    expected = v1 + z * (a @ (r - S @ v1)) / (a @ a + lam * lam)
    np.testing.assert_allclose(v, expected, atol=1e-9)
    rep = stack.report[1]
    assert rep.rank == 1 and rep.free_space.shape == (n, 0)
    np.testing.assert_allclose(rep.singular_values, [np.linalg.norm(a)], rtol=1e-12)
    np.testing.assert_allclose(J1 @ (v - v1), 0.0, atol=1e-9)  # strict priority


def test_read_only_null_space_is_used_as_the_free_space(rng: np.random.Generator) -> None:
    N = np.linalg.qr(rng.standard_normal((5, 2)))[0]
    N.flags.writeable = False
    J = rng.standard_normal((3, 5)) @ (np.eye(5) - N @ N.T)
    task = LinearTask(J, rng.standard_normal(3), null_space=N)
    stack = Stack([task, Posture(5, np.zeros(5))])
    stack.solve(State(0.0, rng.standard_normal(5)), 0.01)
    F = stack.report[0].free_space
    np.testing.assert_allclose(F @ F.T, N @ N.T, atol=1e-12)
    assert not F.flags.writeable


@pytest.mark.parametrize("orthonormal", [True, False])
def test_full_posture_on_a_multi_column_free_space(
    rng: np.random.Generator, orthonormal: bool
) -> None:
    """J = I on a free space Z of several columns: the damped least squares of A = Z
    (without LAPACK when Z is orthonormal, by the SVD otherwise)."""
    n, k = 9, 4
    N = np.linalg.qr(rng.standard_normal((n, k)))[0]
    if not orthonormal:  # a task breaking the contract still gets the exact answer
        N = N * np.array([1.0, 2.0, 0.5, 1.5])
    J1 = rng.standard_normal((3, n)) @ (np.eye(n) - N @ np.linalg.pinv(N))
    top = LinearTask(J1, rng.standard_normal(3), null_space=N, damping=0.0)
    target = rng.standard_normal(n)
    stack = Stack([top, Posture(n, target, gain=1.5, damping=0.2)])
    q = rng.standard_normal(n)
    v = stack.solve(State(0.0, q), 0.01)
    v1 = stack.report[0].velocity
    Z = stack.report[0].free_space
    b = 1.5 * (target - q) - v1
    w = np.linalg.solve(Z.T @ Z + 0.04 * np.eye(k), Z.T @ b)
    np.testing.assert_allclose(v, v1 + Z @ w, atol=1e-10)
    rep = stack.report[1]
    assert rep.rank == k and rep.free_space.shape == (n, 0)
    np.testing.assert_allclose(rep.singular_values, np.linalg.svd(Z, compute_uv=False), atol=1e-12)
