"""Image features: order, the true Jacobian against finite differences (fixed and
attached cameras, arm4dof and Panda), the paper rig's rank-3 property, targets, errors."""

from __future__ import annotations

import numpy as np
import pytest

from sparedof import errors
from sparedof.camera import PinholeCamera, StereoRig
from sparedof.features import FramePoints, ImageFeatures, ImageTarget, PaperRig, paper_rig
from sparedof.robot import Robot
from sparedof.trajectories import Circle


@pytest.fixture(scope="module")
def rig() -> PaperRig:
    return paper_rig()


def rel_err(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.linalg.norm(a - b) / max(np.linalg.norm(b), 1e-12))


def fd_jacobian(feats: ImageFeatures, q: np.ndarray, h: float = 1e-6) -> np.ndarray:
    cols = [(feats.value(q + h * e) - feats.value(q - h * e)) / (2 * h) for e in np.eye(len(q))]
    return np.column_stack(cols)


# ----------------------------------------------------------------- the paper rig


def test_paper_rig_rank_three_with_theta3_in_null_space(rig: PaperRig) -> None:
    J = rig.features.jacobian(rig.q0)
    assert J.shape == (8, 4)
    s = np.linalg.svd(J, compute_uv=False)
    # ERRATA.md's prototype: ≈ 1409, 1165, 82, 0
    np.testing.assert_allclose(s[:3], [1409.2, 1164.7, 82.04], rtol=1e-3)
    assert s[3] < 1e-9 * s[0]
    assert np.linalg.matrix_rank(J, tol=1e-8 * s[0]) == 3
    N = rig.true_null_space()
    assert N.shape == (4, 1)
    n = N[:, 0] * np.sign(N[2, 0])
    np.testing.assert_allclose(n, [0.0, -0.3103, 0.6722, -0.6722], atol=2e-4)
    assert abs(n[2]) > 0.5  # θ₃ is in the null space
    np.testing.assert_allclose(J @ n, 0.0, atol=1e-9)


def test_paper_rig_features_in_image(rig: PaperRig) -> None:
    assert rig.features.visibility(rig.q0).all()
    x = rig.features.value(rig.q0)
    assert np.all((x[0::2] > 0) & (x[0::2] < 640) & (x[1::2] > 0) & (x[1::2] < 480))
    np.testing.assert_allclose(rig.robot.frame_position(rig.q0, "tool"), [0.6, 0, 0.55], atol=1e-3)
    np.testing.assert_array_equal(rig.target(0.0), x)
    assert rig.circle is rig.path and rig.path.duration == pytest.approx(50.0)
    assert rig.dt == pytest.approx(0.033) and paper_rig(dt=0.01).dt == 0.01
    with pytest.raises(errors.ConfigurationError, match="dt"):
        paper_rig(dt=0.0)


def test_theta3_minus_pi_over_3_is_reachable_round_the_circle(rig: PaperRig) -> None:
    """With θ₃ held at −π/3, joints 1, 2, 4 put the tip on every circle point (IK),
    inside the limits, every feature in both images, and the task still rank 3."""
    robot, q = rig.robot, np.array(rig.q0)
    q[2] = -np.pi / 3
    free = [0, 1, 3]
    for t in np.linspace(0.0, rig.path.period, 9):
        goal = rig.path.position(t)
        for _ in range(30):
            e = goal - robot.frame_position(q, "tool")
            if np.linalg.norm(e) < 1e-12:
                break
            q[free] += np.linalg.solve(robot.point_jacobian(q, "tool")[:, free], e)
        np.testing.assert_allclose(robot.frame_position(q, "tool"), goal, atol=1e-10)
        assert np.all(q > robot.q_min) and np.all(q < robot.q_max)
        assert rig.features.visibility(q).all()
        s = np.linalg.svd(rig.features.jacobian(q), compute_uv=False)
        assert s[2] > 50.0 and s[3] < 1e-9 * s[0]
        # the translated target is matched to within the crossbar's yaw (a few px)
        assert np.linalg.norm(rig.features.value(q) - rig.target(t)) < 5.0


def test_feature_order_is_camera_point_uv(rig: PaperRig) -> None:
    q = rig.q0
    x = rig.features.value(q)
    P = rig.features.points_world(q)
    expected = [c.pixel(p) for c in rig.cameras for p in P]
    np.testing.assert_allclose(x, np.concatenate(expected))
    assert rig.features.labels[:3] == ["cam1/point1/u", "cam1/point1/v", "cam1/point2/u"]
    assert rig.features.size == 8 and rig.features.n == 4


# ------------------------------------------------------ Jacobians vs differences


def test_jacobian_fixed_cameras_arm4dof(rig: PaperRig, rng: np.random.Generator) -> None:
    for _ in range(5):
        q = rig.q0 + rng.uniform(-0.3, 0.3, 4)
        assert rel_err(rig.features.jacobian(q), fd_jacobian(rig.features, q)) < 1e-6


def test_jacobian_fixed_cameras_panda(panda: Robot, rng: np.random.Generator) -> None:
    points = FramePoints(
        panda, "panda_hand", offsets=[[0, 0.04, 0.1], [0, -0.04, 0.1], [0.03, 0, 0]]
    )
    for _ in range(5):
        q = panda.q_min + (panda.q_max - panda.q_min) * rng.uniform(0.3, 0.7, panda.nv)
        centre = points.positions(q).mean(axis=0)
        cams = StereoRig.looking_at(
            centre, [centre + np.array([1.5, 0.3, 0.4]), centre + np.array([1.2, -0.8, 0.3])]
        )
        feats = ImageFeatures(cams, points)
        assert feats.size == 12
        assert rel_err(feats.jacobian(q), fd_jacobian(feats, q)) < 1e-6


@pytest.mark.parametrize("which", ["arm4dof", "panda"])
def test_jacobian_attached_and_mixed_cameras(
    which: str, request: pytest.FixtureRequest, rng: np.random.Generator
) -> None:
    """Eye-in-hand camera looking at world-fixed points and at a point on the robot,
    together with a fixed camera."""
    import pinocchio as pin

    robot: Robot = request.getfixturevalue(which)
    hand = "hand" if which == "arm4dof" else "panda_hand"
    link = "link2" if which == "arm4dof" else "panda_link3"
    for _ in range(3):
        q = robot.q_min + (robot.q_max - robot.q_min) * rng.uniform(0.3, 0.7, robot.nv)
        cam = PinholeCamera.attached(
            robot, hand, pin.SE3(pin.rpy.rpyToMatrix(*rng.uniform(-0.4, 0.4, 3)), np.zeros(3))
        )
        oMc = cam.pose(q)
        w1, w2 = oMc.act(np.array([0.05, 0.0, 0.5])), oMc.act(np.array([-0.05, 0.04, 0.7]))
        on_link = robot.frame_placement(q, link).actInv(oMc.act(np.array([0.0, -0.05, 0.4])))
        points = FramePoints(robot, ["universe", "universe", link], offsets=[w1, w2, on_link])
        fixed = PinholeCamera.looking_at(
            oMc.translation + np.array([2.0, 0.5, 1.0]), w1, name="fixed"
        )
        feats = ImageFeatures([cam, fixed], points)
        J = feats.jacobian(q)
        assert J.shape == (12, robot.nv)
        assert rel_err(J, fd_jacobian(feats, q)) < 1e-6


# ----------------------------------------------------------- points and target


def test_frame_points_forms(arm4dof: Robot) -> None:
    q = np.array([0.2, -0.7, 0.4, 1.2])
    a = FramePoints(arm4dof, "crossbar", offsets=[[0, 0.05, 0], [0, -0.05, 0]])
    b = FramePoints(arm4dof, ["point1", "point2"])
    np.testing.assert_allclose(a.positions(q), b.positions(q), atol=1e-15)
    np.testing.assert_allclose(a.jacobians(q), b.jacobians(q), atol=1e-12)
    assert len(a) == 2 and b.names == ["point1", "point2"]
    one = FramePoints(arm4dof, "tool", offsets=[0.0, 0.0, 0.0])
    assert len(one) == 1
    with pytest.raises(errors.FrameNotFound, match="'tip'"):
        FramePoints(arm4dof, "tip")
    with pytest.raises(errors.ShapeError, match="one per frame"):
        FramePoints(arm4dof, ["point1", "point2"], offsets=[[0, 0, 0]] * 3)
    with pytest.raises(errors.ShapeError, match="offsets"):
        FramePoints(arm4dof, "tool", offsets=[[0, 0]])
    with pytest.raises(errors.ConfigurationError):
        FramePoints(arm4dof, [])


def test_image_target_translates_points(rig: PaperRig) -> None:
    P0 = rig.features.points_world(rig.q0)
    for t in (0.0, 1.25, 2.5, 60.0):
        shift = rig.path.position(t) - rig.path.position(0.0)
        np.testing.assert_allclose(rig.target.points(t), P0 + shift)
        expected = np.concatenate([c.pixel(p) for c in rig.cameras for p in P0 + shift])
        np.testing.assert_allclose(rig.target(t), expected)
    attached = PinholeCamera.attached(rig.robot, "hand")
    with pytest.raises(errors.ConfigurationError, match="fixed cameras"):
        ImageTarget([attached], P0, rig.path)
    with pytest.raises(errors.ShapeError, match="points0_world"):
        ImageTarget(rig.cameras, P0[0], rig.path)
    behind = ImageTarget(rig.cameras, P0 + np.array([2.0, 0.0, 0.0]), rig.path)
    with pytest.raises(errors.NotVisibleError, match="behind"):
        behind(0.0)


def test_point_behind_camera_raises_not_silently_wrong(arm4dof: Robot) -> None:
    points = FramePoints(arm4dof, ["point1", "point2"])
    cam = PinholeCamera.looking_at([1.6, 0.0, 0.6], [0.6, 0.0, 0.55])
    feats = ImageFeatures([cam], points)
    q_back = np.array([np.pi * 0.9, -0.9, 0.5, 1.5])  # yawed to -x: still in front
    q_front = np.array([0.0, -0.918, np.pi / 6, 1.553])
    assert feats.visibility(q_front).all()
    # a camera placed between the base and the hand, looking away from the hand
    away = PinholeCamera.looking_at([0.3, 0.0, 0.55], [-1.0, 0.0, 0.55], name="away")
    feats_away = ImageFeatures([away], points)
    assert not feats_away.visibility(q_front).any()
    with pytest.raises(errors.NotVisibleError, match="'away'"):
        feats_away.value(q_front)
    with pytest.raises(errors.NotVisibleError, match="'away'"):
        feats_away.jacobian(q_front)
    assert feats.value(q_back).shape == (4,)


def test_bad_arguments(arm4dof: Robot, panda: Robot) -> None:
    points = FramePoints(arm4dof, ["point1", "point2"])
    cam = PinholeCamera.looking_at([1.6, 0.0, 0.6], [0.6, 0.0, 0.55])
    feats = ImageFeatures(cam, points)
    with pytest.raises(errors.ShapeError, match=r"q: expected shape \(4,\)"):
        feats.value(np.zeros(7))
    with pytest.raises(errors.NonFiniteError):
        feats.jacobian(np.array([0.0, np.inf, 0.0, 0.0]))
    with pytest.raises(errors.ConfigurationError, match="PinholeCamera"):
        ImageFeatures(["cam"], points)  # type: ignore[list-item]
    with pytest.raises(errors.ConfigurationError, match="at least one camera"):
        ImageFeatures([], points)
    with pytest.raises(errors.ConfigurationError, match="FramePoints"):
        ImageFeatures(cam, "point1")  # type: ignore[arg-type]
    other = PinholeCamera.attached(panda, "panda_hand")
    with pytest.raises(errors.ConfigurationError, match="same one"):
        ImageFeatures([other], points)
    circle = Circle([0.6, -0.05, 0.55], 0.1, 5.0, 1)
    with pytest.raises(errors.ConfigurationError, match="callable"):
        ImageTarget(cam, points.positions(np.zeros(4)), circle.center)
