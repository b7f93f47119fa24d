"""Pinhole cameras: a hand-computed projection, the interaction matrix and the
image Jacobian against finite differences (fixed and attached), and the errors."""

from __future__ import annotations

import json

import numpy as np
import pytest

from sparedof import errors
from sparedof.camera import PinholeCamera, Projection, StereoRig
from sparedof.robot import Robot


def rel_err(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.linalg.norm(a - b) / max(np.linalg.norm(b), 1e-12))


def test_projection_hand_computed() -> None:
    # identity pose: camera axes are world axes (z forward, x right, y down)
    cam = PinholeCamera(800.0, 600.0, 320.0, 240.0, 640, 480)
    proj = cam.project([0.1, -0.2, 2.0])
    assert isinstance(proj, Projection)
    np.testing.assert_allclose(proj.uv, [800 * 0.05 + 320, 600 * -0.1 + 240])  # (360, 180)
    assert proj.depth == pytest.approx(2.0) and proj.in_front and proj.in_image
    # looking from +x at the origin with z up: image x is world +y, image y is world -z
    cam = PinholeCamera.looking_at([2.0, 0.0, 0.0], [0.0, 0.0, 0.0], f=1000.0)
    np.testing.assert_allclose(cam.pose().rotation, [[0, 0, -1], [1, 0, 0], [0, -1, 0]], atol=1e-15)
    np.testing.assert_allclose(cam.pixel([0.0, 0.1, 0.2]), [370.0, 140.0])
    np.testing.assert_allclose(cam.pixel([0.0, 0.0, 0.0]), [320.0, 240.0])
    np.testing.assert_allclose(cam.K, [[1000, 0, 320], [0, 1000, 240], [0, 0, 1]])


def test_outside_image_and_behind_are_flagged() -> None:
    cam = PinholeCamera.looking_at([2.0, 0.0, 0.0], [0.0, 0.0, 0.0])
    far_side = cam.project([0.0, 2.0, 0.0])  # in front, far to the right
    assert far_side.in_front and not far_side.in_image and far_side.uv[0] > 640
    behind = cam.project([3.0, 0.0, 0.0])
    assert not behind.in_front and not behind.in_image and np.all(np.isnan(behind.uv))
    assert behind.depth == pytest.approx(-1.0)
    with pytest.raises(errors.NotVisibleError, match="behind camera 'cam1'"):
        cam.pixel([3.0, 0.0, 0.0])
    with pytest.raises(errors.NotVisibleError):
        cam.pixel([2.0, 0.0, 0.0])  # on the optical centre
    with pytest.raises(errors.NotVisibleError):
        cam.interaction_matrix([3.0, 0.1, 0.0])
    uv, depth, front, inside = cam.project_many([[0, 0, 0], [3, 0, 0], [0, 2, 0]])
    assert front.tolist() == [True, False, True] and inside.tolist() == [True, False, False]
    assert np.isnan(uv[1]).all() and depth[1] < 0


def test_interaction_matrix_matches_finite_differences(rng: np.random.Generator) -> None:
    for _ in range(10):
        eye = rng.uniform(-2, 2, 3)
        target = eye + rng.normal(size=3)
        cam = PinholeCamera.looking_at(eye, target, f=rng.uniform(300, 1500))
        R = cam.pose().rotation
        p = eye + R @ np.array([*rng.uniform(-0.3, 0.3, 2), rng.uniform(0.5, 3.0)])
        L = cam.interaction_matrix(p)
        h = 1e-6
        fd = np.column_stack(
            [(cam.pixel(p + h * e) - cam.pixel(p - h * e)) / (2 * h) for e in np.eye(3)]
        )
        assert L.shape == (2, 3)
        assert rel_err(L, fd) < 1e-6


def _attached_case(robot: Robot, frame: str, q: np.ndarray, rng: np.random.Generator):
    """A hand camera, and two points in front of it: one fixed in the world, one on a link."""
    import pinocchio as pin

    cam_in_frame = pin.SE3(
        pin.rpy.rpyToMatrix(*rng.uniform(-0.5, 0.5, 3)), rng.uniform(-0.05, 0.05, 3)
    )
    cam = PinholeCamera.attached(robot, frame, cam_in_frame, fx=900.0, fy=950.0, name="hand")
    oMc = cam.pose(q)
    world_point = oMc.act(np.array([0.05, -0.03, 0.6]))
    link = robot.frame_names[3]  # a link near the base: moves differently from the camera
    link_point = robot.frame_placement(q, link).actInv(oMc.act(np.array([-0.04, 0.02, 0.5])))
    return cam, [("universe", world_point), (link, link_point)]


@pytest.mark.parametrize("which", ["arm4dof", "panda"])
def test_image_jacobian_attached_camera(
    which: str, request: pytest.FixtureRequest, rng: np.random.Generator
) -> None:
    robot: Robot = request.getfixturevalue(which)
    frame = "hand" if which == "arm4dof" else "panda_hand"
    for _ in range(4):
        q = robot.q_min + (robot.q_max - robot.q_min) * rng.uniform(0.2, 0.8, robot.nv)
        cam, points = _attached_case(robot, frame, q, rng)
        for pframe, offset in points:

            def pixel(qq: np.ndarray, cam=cam, pframe=pframe, offset=offset) -> np.ndarray:
                return cam.pixel(robot.frame_position(qq, pframe, offset), qq)

            p = robot.frame_position(q, pframe, offset)
            J = cam.image_jacobian(p, robot.point_jacobian(q, pframe, offset), q)
            h = 1e-6
            fd = np.column_stack(
                [(pixel(q + h * e) - pixel(q - h * e)) / (2 * h) for e in np.eye(robot.nv)]
            )
            assert J.shape == (2, robot.nv)
            assert rel_err(J, fd) < 1e-6
        Jc = cam.motion_jacobian(q)
        h = 1e-6
        fd_origin = np.column_stack(
            [
                (cam.pose(q + h * e).translation - cam.pose(q - h * e).translation) / (2 * h)
                for e in np.eye(robot.nv)
            ]
        )
        assert rel_err(Jc[:3], fd_origin) < 1e-6


def test_attached_camera_needs_q(arm4dof: Robot) -> None:
    cam = PinholeCamera.attached(arm4dof, "hand")
    assert cam.is_attached
    with pytest.raises(errors.ConfigurationError, match="pass q"):
        cam.pose()
    with pytest.raises(errors.ShapeError):
        cam.pose(np.zeros(3))
    with pytest.raises(errors.FrameNotFound, match="'hnd'"):
        PinholeCamera.attached(arm4dof, "hnd")
    fixed = PinholeCamera.looking_at([1, 0, 0], [0, 0, 0])
    with pytest.raises(errors.ConfigurationError, match="fixed"):
        fixed.motion_jacobian(np.zeros(4))


def test_stereo_rig() -> None:
    rig = StereoRig.looking_at([0.6, -0.05, 0.55], [[1.6, 0.1, 0.65], [1.6, -0.2, 0.65]])
    assert isinstance(rig, tuple) and len(rig) == 2
    assert [c.name for c in rig] == ["cam1", "cam2"]
    for cam in rig:
        np.testing.assert_allclose(cam.pixel([0.6, -0.05, 0.55]), [320.0, 240.0], atol=1e-9)
    with pytest.raises(errors.ShapeError, match="eyes"):
        StereoRig.looking_at([0, 0, 0], [[1, 0, 0]])
    with pytest.raises(errors.ConfigurationError, match="names"):
        StereoRig.looking_at([0, 0, 0], [[1, 0, 0], [0, 1, 0]], names=["a"])


def test_describe_round_trip(arm4dof: Robot) -> None:
    fixed = PinholeCamera.looking_at([1.6, 0.1, 0.65], [0.6, -0.05, 0.55], name="left")
    d = json.loads(json.dumps(fixed.describe()))
    again = PinholeCamera.from_description(d)
    p = [0.7, 0.0, 0.5]
    np.testing.assert_allclose(again.pixel(p), fixed.pixel(p))
    assert again.name == "left"
    import pinocchio as pin

    hand = PinholeCamera.attached(arm4dof, "hand", pin.SE3(np.eye(3), np.array([0.0, 0.0, 0.1])))
    d = json.loads(json.dumps(hand.describe()))
    with pytest.raises(errors.ConfigurationError, match="pass robot"):
        PinholeCamera.from_description(d)
    q = np.array([0.1, -0.5, 0.4, 0.3])
    np.testing.assert_allclose(
        PinholeCamera.from_description(d, arm4dof).pose(q).homogeneous, hand.pose(q).homogeneous
    )
    with pytest.raises(errors.ConfigurationError, match="lacks"):
        PinholeCamera.from_description({"fx": 1.0})


def test_bad_construction() -> None:
    with pytest.raises(errors.ConfigurationError, match="fx"):
        PinholeCamera(0.0, 1.0, 0.0, 0.0, 640, 480)
    with pytest.raises(errors.ConfigurationError, match="width"):
        PinholeCamera(1.0, 1.0, 0.0, 0.0, -640, 480)
    with pytest.raises(errors.ShapeError, match="world_T_camera"):
        PinholeCamera(1.0, 1.0, 0.0, 0.0, 640, 480, world_T_camera=np.eye(3))
    with pytest.raises(errors.ConfigurationError, match="rotation"):
        PinholeCamera(1.0, 1.0, 0.0, 0.0, 640, 480, world_T_camera=np.diag([1.0, 1.0, -1.0, 1.0]))
    with pytest.raises(errors.ConfigurationError, match="coincide"):
        PinholeCamera.looking_at([1, 1, 1], [1, 1, 1])
    with pytest.raises(errors.ConfigurationError, match="parallel"):
        PinholeCamera.looking_at([0, 0, 2], [0, 0, 0])
    cam = PinholeCamera.looking_at([1, 0, 0], [0, 0, 0])
    with pytest.raises(errors.ShapeError, match="p_world"):
        cam.project([1.0, 2.0])
    with pytest.raises(errors.NonFiniteError):
        cam.project([np.nan, 0.0, 0.0])
