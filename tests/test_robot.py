"""Robot: loading, names, limits, kinematics against finite differences, errors."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from sparedof import errors
from sparedof.robot import Robot, example_robot_data_dir, project_robots_dir

ARM_URDF = Path(__file__).resolve().parents[1] / "robots" / "arm4dof" / "arm4dof.urdf"
Q0 = np.array([0.0, -0.918, np.pi / 6, 1.553])


def random_q(robot: Robot, rng: np.random.Generator) -> np.ndarray:
    lo = np.where(np.isfinite(robot.q_min), robot.q_min, -np.pi)
    hi = np.where(np.isfinite(robot.q_max), robot.q_max, np.pi)
    return lo + (hi - lo) * rng.uniform(0.1, 0.9, robot.nv)


def fd_point_jacobian(robot: Robot, q: np.ndarray, frame: str, offset, h: float = 1e-6):
    J = np.empty((3, robot.nv))
    for i in range(robot.nv):
        dq = np.zeros(robot.nv)
        dq[i] = h
        J[:, i] = (
            robot.frame_position(q + dq, frame, offset)
            - robot.frame_position(q - dq, frame, offset)
        ) / (2 * h)
    return J


def fd_angular_jacobian(robot: Robot, q: np.ndarray, frame: str, h: float = 1e-6) -> np.ndarray:
    """Angular velocity columns from rotation matrices: skew part of dR R^T."""
    import pinocchio as pin

    J = np.empty((3, robot.nv))
    R = robot.frame_placement(q, frame).rotation
    for i in range(robot.nv):
        dq = np.zeros(robot.nv)
        dq[i] = h
        Rp = robot.frame_placement(q + dq, frame).rotation
        Rm = robot.frame_placement(q - dq, frame).rotation
        # log of the relative rotation, centred: w ≈ (log(Rp R^T) - log(Rm R^T)) / 2h
        J[:, i] = (pin.log3(Rp @ R.T) - pin.log3(Rm @ R.T)) / (2 * h)
    return J


def rel_err(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.linalg.norm(a - b) / max(np.linalg.norm(b), 1e-12))


# ------------------------------------------------------------------- loading


def test_panda_has_seven_dof(panda: Robot) -> None:
    assert panda.nv == 7
    assert panda.joint_names == [f"panda_joint{i}" for i in range(1, 8)]
    assert "panda_hand" in panda.frame_names
    assert np.all(panda.v_max > 0) and np.all(np.isfinite(panda.v_max))
    assert np.all(panda.q_min < panda.q_max)
    # the meshes resolved: the viewer needs them
    meshes = [g.meshPath for g in panda.visual_model.geometryObjects]
    assert meshes and all(Path(m).is_file() for m in meshes)


def test_arm4dof_geometry(arm4dof: Robot) -> None:
    assert arm4dof.nv == 4
    assert arm4dof.joint_names == ["joint1", "joint2", "joint3", "joint4"]
    np.testing.assert_allclose(arm4dof.q_min, -2.9)
    np.testing.assert_allclose(arm4dof.q_max, 2.9)
    np.testing.assert_allclose(arm4dof.v_max, 2.0)
    np.testing.assert_allclose(arm4dof.frame_position(Q0, "tool"), [0.6, 0.0, 0.55], atol=1e-3)
    tip = arm4dof.frame_position(Q0, "tool")
    np.testing.assert_allclose(arm4dof.frame_position(Q0, "point1"), tip + np.array([0, 0.05, 0]))
    np.testing.assert_allclose(arm4dof.frame_position(Q0, "point2"), tip - np.array([0, 0.05, 0]))
    # at q = 0 the arm lies along +x at the height of joint 2
    np.testing.assert_allclose(arm4dof.frame_position(np.zeros(4), "tool"), [0.9, 0, 0.3])
    geoms = arm4dof.visual_model.geometryObjects
    colour = {arm4dof.model.frames[g.parentFrame].name: tuple(g.meshColor) for g in geoms}
    links = ["base_link", "link1", "link2", "link3", "hand", "crossbar", "point1", "point2"]
    assert set(links) <= set(colour)
    assert len({colour[n] for n in links}) == len(links)  # one colour per link


def test_available_and_load_by_name() -> None:
    names = Robot.available()
    assert {"panda", "ur5", "arm4dof"} <= set(names)
    ur5 = Robot.load("ur5")
    assert ur5.nv == 6 and ur5.name == "ur5"
    assert example_robot_data_dir().is_dir()
    assert (project_robots_dir() / "arm4dof" / "arm4dof.urdf").is_file()


def test_from_urdf_matches_load(arm4dof: Robot) -> None:
    r = Robot.from_urdf(ARM_URDF)
    assert r.name == "arm4dof" and r.joint_names == arm4dof.joint_names
    np.testing.assert_allclose(r.frame_position(Q0, "tool"), arm4dof.frame_position(Q0, "tool"))


def test_locked_joints_by_value(rng: np.random.Generator) -> None:
    r = Robot.from_urdf(ARM_URDF, locked_joints={"joint3": 0.3})
    assert r.nv == 3 and r.joint_names == ["joint1", "joint2", "joint4"]
    full = Robot.from_urdf(ARM_URDF)
    q3 = rng.uniform(-1, 1, 3)
    q4 = np.array([q3[0], q3[1], 0.3, q3[2]])
    np.testing.assert_allclose(r.frame_position(q3, "tool"), full.frame_position(q4, "tool"))
    assert Robot.from_urdf(ARM_URDF, locked_joints=["joint1"]).nv == 3
    assert r.describe()["locked_joints"] == {"joint3": 0.3}


# ---------------------------------------------------------------- kinematics


@pytest.mark.parametrize("which", ["arm4dof", "panda"])
def test_frame_jacobian_matches_finite_differences(
    which: str, request: pytest.FixtureRequest, rng: np.random.Generator
) -> None:
    robot: Robot = request.getfixturevalue(which)
    frame = "tool" if which == "arm4dof" else "panda_hand"
    for _ in range(5):
        q = random_q(robot, rng)
        J = robot.frame_jacobian(q, frame)
        assert J.shape == (6, robot.nv)
        assert rel_err(J[:3], fd_point_jacobian(robot, q, frame, None)) < 1e-6
        assert rel_err(J[3:], fd_angular_jacobian(robot, q, frame)) < 1e-6


@pytest.mark.parametrize("which", ["arm4dof", "panda"])
def test_point_jacobian_matches_finite_differences(
    which: str, request: pytest.FixtureRequest, rng: np.random.Generator
) -> None:
    robot: Robot = request.getfixturevalue(which)
    frame = "hand" if which == "arm4dof" else "panda_link7"
    for _ in range(5):
        q = random_q(robot, rng)
        offset = rng.uniform(-0.2, 0.2, 3)
        J = robot.point_jacobian(q, frame, offset)
        assert J.shape == (3, robot.nv)
        assert rel_err(J, fd_point_jacobian(robot, q, frame, offset)) < 1e-6


def test_continuous_joints_are_angles(rng: np.random.Generator) -> None:
    robot = Robot.load("double_pendulum")
    assert robot.nv == 2 and robot.model.nq == 4
    assert np.all(np.isinf(robot.q_min)) and np.all(np.isinf(robot.q_max))
    q = rng.uniform(-3, 3, 2)
    q_pin = robot.to_pinocchio(q)
    np.testing.assert_allclose(q_pin, [np.cos(q[0]), np.sin(q[0]), np.cos(q[1]), np.sin(q[1])])
    np.testing.assert_allclose(robot.from_pinocchio(q_pin), q)
    frame = robot.frame_names[-1]
    J = robot.point_jacobian(q, frame, [0.0, 0.0, 0.1])
    assert rel_err(J, fd_point_jacobian(robot, q, frame, [0.0, 0.0, 0.1])) < 1e-6


def test_cache_is_not_fooled(arm4dof: Robot, rng: np.random.Generator) -> None:
    """Alternating configurations, and reusing a mutated array, give fresh results."""
    qa, qb = random_q(arm4dof, rng), random_q(arm4dof, rng)
    pa, pb = arm4dof.frame_position(qa, "tool"), arm4dof.frame_position(qb, "tool")
    Ja = arm4dof.frame_jacobian(qa, "tool")
    np.testing.assert_array_equal(arm4dof.frame_position(qa, "tool"), pa)
    q = qa.copy()
    arm4dof.frame_jacobian(q, "tool")
    q[:] = qb
    np.testing.assert_array_equal(arm4dof.frame_position(q, "tool"), pb)
    np.testing.assert_array_equal(arm4dof.frame_jacobian(qa, "tool"), Ja)
    # the user's data is theirs: working on it does not disturb the robot
    import pinocchio as pin

    pin.forwardKinematics(arm4dof.model, arm4dof.data, arm4dof.to_pinocchio(qb))
    np.testing.assert_array_equal(arm4dof.frame_position(qa, "tool"), pa)


def test_returned_arrays_are_safe(arm4dof: Robot) -> None:
    for name in ("q_min", "q_max", "v_max", "q_neutral"):
        with pytest.raises(ValueError):
            getattr(arm4dof, name)[0] = 0.0
    p = arm4dof.frame_position(Q0, "tool")
    p[:] = 0.0
    assert arm4dof.frame_position(Q0, "tool")[0] > 0.5
    J = arm4dof.frame_jacobian(Q0, "tool")
    J[:] = 0.0
    assert np.any(arm4dof.frame_jacobian(Q0, "tool") != 0.0)
    M = arm4dof.frame_placement(Q0, "tool")
    M.translation = np.zeros(3)
    assert arm4dof.frame_position(Q0, "tool")[0] > 0.5


def test_user_model_is_not_mutated() -> None:
    import pinocchio as pin

    model = pin.buildModelFromUrdf(str(ARM_URDF))
    before = (
        model.nq,
        model.nframes,
        [f.name for f in model.frames],
        model.upperPositionLimit.copy(),
    )
    robot = Robot.from_model(model, name="mine")
    robot.model.upperPositionLimit[:] = 0.0
    robot.model.addFrame(pin.Frame("extra", 1, 0, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
    after = (model.nq, model.nframes, [f.name for f in model.frames], model.upperPositionLimit)
    assert before[:3] == after[:3]
    np.testing.assert_array_equal(before[3], after[3])
    assert robot.describe()["urdf"] is None
    with pytest.raises(errors.ConfigurationError, match="neither"):
        Robot.from_description(robot.describe())


def test_describe_round_trip(panda: Robot) -> None:
    for robot in (panda, Robot.from_urdf(ARM_URDF, locked_joints={"joint4": 0.2})):
        d = json.loads(json.dumps(robot.describe()))
        again = Robot.from_description(d)
        assert again.joint_names == robot.joint_names and again.name == robot.name
        q = robot.q_neutral
        np.testing.assert_allclose(
            again.frame_position(q, robot.frame_names[-1]),
            robot.frame_position(q, robot.frame_names[-1]),
        )


def test_joint_index(arm4dof: Robot) -> None:
    assert arm4dof.joint_index("joint3") == 2


# -------------------------------------------------------------------- errors


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(errors.ModelFileNotFound, match=r"nope.urdf"):
        Robot.from_urdf(tmp_path / "nope.urdf")


def test_malformed_urdf(tmp_path: Path) -> None:
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'><link name='a'></robot")
    with pytest.raises(errors.ModelError, match=r"bad.urdf"):
        Robot.from_urdf(bad)


def test_unknown_robot() -> None:
    with pytest.raises(errors.RobotNotFound, match=r"'pand'.*'panda'") as info:
        Robot.load("pand")
    assert "panda" in info.value.valid


def test_unknown_joint_and_frame(arm4dof: Robot) -> None:
    with pytest.raises(errors.JointNotFound, match=r"'joint9'.*'joint3'"):
        arm4dof.joint_index("joint9")
    with pytest.raises(errors.FrameNotFound, match=r"'hnd'.*'hand'") as info:
        arm4dof.frame_position(Q0, "hnd")
    assert "tool" in info.value.valid
    with pytest.raises(errors.FrameNotFound):
        arm4dof.frame_jacobian(Q0, 999)
    with pytest.raises(errors.JointNotFound, match=r"'elbow'.*'joint2'"):
        Robot.from_urdf(ARM_URDF, locked_joints=["elbow"])


def test_unsupported_joint() -> None:
    import pinocchio as pin

    model = pin.buildModelFromUrdf(str(ARM_URDF), pin.JointModelFreeFlyer())
    with pytest.raises(errors.UnsupportedJointError, match="FreeFlyer"):
        Robot.from_model(model)
    spherical = pin.Model()
    spherical.addJoint(0, pin.JointModelSpherical(), pin.SE3.Identity(), "ball")
    with pytest.raises(errors.UnsupportedJointError, match="'ball'"):
        Robot.from_model(spherical)


def test_bad_q(arm4dof: Robot) -> None:
    with pytest.raises(errors.ShapeError, match=r"q: expected shape \(4,\), got \(3,\)"):
        arm4dof.frame_position(np.zeros(3), "tool")
    with pytest.raises(errors.NonFiniteError):
        arm4dof.frame_jacobian(np.array([0.0, np.nan, 0.0, 0.0]), "tool")
    with pytest.raises(errors.ShapeError, match="offset"):
        arm4dof.point_jacobian(Q0, "tool", [0.0, 1.0])
    with pytest.raises(errors.ConfigurationError, match="string"):
        Robot.from_urdf(ARM_URDF, locked_joints="joint1")  # type: ignore[arg-type]


def test_project_robots_from_environment(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setenv("SPAREDOF_ROBOTS", str(ARM_URDF.parents[1]))
    assert project_robots_dir() == ARM_URDF.parents[1]
    monkeypatch.setenv("SPAREDOF_ROBOTS", str(tmp_path))  # no arm4dof there: fall back
    assert project_robots_dir() == ARM_URDF.parents[1]


def test_describe_mixed_locks_round_trip() -> None:
    r = Robot.from_urdf(ARM_URDF, locked_joints={"joint1": None, "joint4": 0.4})
    d = json.loads(json.dumps(r.describe()))
    assert d["locked_joints"] == {"joint4": 0.4} and d["locked_at_neutral"] == ["joint1"]
    again = Robot.from_description(d)
    assert again.joint_names == ["joint2", "joint3"]
    q = np.array([-0.5, 0.3])
    np.testing.assert_allclose(again.frame_position(q, "tool"), r.frame_position(q, "tool"))


def test_mesh_resolution() -> None:
    urdf = example_robot_data_dir() / "panda_description" / "urdf" / "panda.urdf"
    r = Robot.from_urdf(urdf)  # default package dirs: the URDF's ancestors
    assert r.nv == 9  # nothing locked: 7 arm joints and 2 fingers
    assert all(Path(g.meshPath).is_file() for g in r.visual_model.geometryObjects)
    with pytest.raises(errors.ModelError, match="could not be found"):
        Robot.from_urdf(urdf, package_dirs=[str(ARM_URDF.parent)])
