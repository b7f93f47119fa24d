"""The meshcat scene pieces, checked against Pinocchio and the cameras' own projection."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from sparedof.errors import ConfigurationError, NonFiniteError, ShapeError
from sparedof.log import Detection, Log


@pytest.fixture(scope="module")
def arm():  # type: ignore[no-untyped-def]
    from sparedof.robot import Robot

    return Robot.load("arm4dof")


def recorder():  # type: ignore[no-untyped-def]
    import meshcat

    from sparedof.viz.scene import SceneRecorder

    rec = SceneRecorder()
    return rec, meshcat.Visualizer(window=rec)


def decoded(rec) -> list[dict]:  # type: ignore[no-untyped-def]
    import umsgpack

    return [umsgpack.unpackb(c) for c in rec.commands()]


def test_import_viz_is_lazy() -> None:
    code = (
        "import sys, sparedof.viz, sparedof.viz.scene, sparedof.viz.live, sparedof.viz.playback; "
        "print([m for m in ('pinocchio', 'meshcat', 'matplotlib') if m in sys.modules])"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"


def test_robot_nodes_match_pinocchio_geometry_placements(arm) -> None:  # type: ignore[no-untyped-def]
    import pinocchio as pin

    from sparedof.viz import scene

    rec, vis = recorder()
    geom = scene.RobotGeometry.of(arm)
    scene.draw_robot(vis, geom)
    q = np.array([0.3, -0.8, 0.6, 1.2])
    scene.place_robot(vis, geom, q)
    cmds = decoded(rec)
    objects = [c["path"] for c in cmds if c["type"] == "set_object"]
    assert len(objects) == len(arm.visual_model.geometryObjects)
    transforms = {
        c["path"]: np.array(c["matrix"]).reshape(4, 4).T
        for c in cmds
        if c["type"] == "set_transform"
    }
    # reference: Pinocchio's own geometry placements (world_T_object)
    data, gdata = arm.model.createData(), pin.GeometryData(arm.visual_model)
    pin.forwardKinematics(arm.model, data, arm.to_pinocchio(q))
    pin.updateGeometryPlacements(arm.model, data, arm.visual_model, gdata)
    for i, obj in enumerate(arm.visual_model.geometryObjects):
        joint = arm.model.names[obj.parentJoint]
        node = transforms.get(f"/meshcat/robot/{joint}", np.eye(4))
        world_T_obj = node @ transforms[f"/meshcat/robot/{joint}/{obj.name}"]
        np.testing.assert_allclose(world_T_obj[:3, 3], gdata.oMg[i].translation, atol=1e-12)
        scaled = gdata.oMg[i].rotation @ np.diag(obj.meshScale)
        np.testing.assert_allclose(world_T_obj[:3, :3], scaled, atol=1e-12)
    # the robot's own model is untouched by recolouring a ghost
    colours = [np.array(o.meshColor) for o in arm.visual_model.geometryObjects]
    scene.draw_ghosts(vis, geom)
    for c, o in zip(colours, arm.visual_model.geometryObjects, strict=True):
        np.testing.assert_array_equal(c, o.meshColor)


def test_panda_meshes_and_auto_geometry() -> None:
    from sparedof.robot import Robot
    from sparedof.viz import scene

    panda = Robot.load("panda")
    assert scene.mesh_bytes(panda.visual_model) > scene.AUTO_MESH_BUDGET
    auto = scene.RobotGeometry.of(panda, "auto")
    assert auto.geometry_model is panda.collision_model  # the STL meshes keep pages small
    rec, vis = recorder()
    scene.draw_robot(vis, scene.RobotGeometry.of(panda, "visual"))
    formats = {
        c["object"]["object"].get("format")
        for c in decoded(rec)
        if c["type"] == "set_object" and "object" in c["object"]
    }
    assert "dae" in formats
    with pytest.raises(ConfigurationError, match="geometry must be"):
        scene.RobotGeometry.of(panda, "meshes")


def test_frustum_corners_project_to_image_corners() -> None:
    from sparedof.camera import PinholeCamera
    from sparedof.viz import scene

    cam = PinholeCamera.looking_at(
        [1.6, 0.1, 0.65], [0.6, -0.05, 0.55], f=900.0, width=640, height=480
    )
    segs = scene.frustum_segments(cam, depth=0.3)
    assert segs.shape == (3, 18)
    T = scene.camera_pose(cam)
    corners = segs[:, 1:16:4].T  # the far end of each ray from the optical centre
    world = corners @ T[:3, :3].T + T[:3, 3]
    pixels = np.array([cam.pixel(p) for p in world])
    np.testing.assert_allclose(pixels, [[0, 0], [640, 0], [640, 480], [0, 480]], atol=1e-9)
    rec, vis = recorder()
    scene.draw_cameras(vis, [cam])
    texts = [c for c in decoded(rec) if c["type"] == "set_object" and c["path"].endswith("label")]
    assert texts[0]["object"]["textures"][0]["text"] == cam.name


def test_ghosts_and_points() -> None:
    from sparedof.viz import scene

    q = np.array([0.0, 0.1, 0.2, 0.3])
    assert scene.ghost_configurations(q, None) == []
    assert scene.ghost_configurations(q, np.zeros((4, 0))) == []
    n = np.array([[0.0, -0.31, 0.67, -0.67]]).T
    ghosts = scene.ghost_configurations(q, n)
    assert [(d, s) for d, s, _ in ghosts] == [(0, "+"), (0, "-")]
    np.testing.assert_allclose(ghosts[0][2] - q, -(ghosts[1][2] - q))
    assert np.abs(ghosts[0][2] - q).max() == pytest.approx(scene.GHOST_ANGLE)
    with pytest.raises(ShapeError, match=r"\(P, 3\)"):
        scene.as_points("points", np.zeros((2, 2)))
    with pytest.raises(NonFiniteError):
        scene.as_points("points", [[0, 0, np.nan]])
    with pytest.raises(ConfigurationError, match="kind"):
        scene.draw_points(None, 1, "spheres")


def test_directions_in_force() -> None:
    from sparedof.viz.playback import directions_at

    n = np.ones((4, 1)) / 2
    log = Log(
        t=np.arange(10) * 0.1,
        q=np.zeros((10, 4)),
        command=np.zeros((10, 4)),
        detections=[
            Detection("servo", 3, 0.3, "detect", n),
            Detection("servo", 6, 0.6, "release", np.zeros((4, 0))),
        ],
    )
    dirs = directions_at(log, np.arange(10))
    assert [d is None for d in dirs] == [True] * 3 + [False] * 3 + [True] * 4
    np.testing.assert_array_equal(dirs[4], n)


def test_recorder_keeps_last_object_and_deletes() -> None:
    import meshcat.geometry as mg

    rec, vis = recorder()
    vis["a/b"].set_object(mg.Sphere(0.1))
    vis["a/b"].set_object(mg.Box([1, 1, 1]))
    vis["a/c"].set_transform(np.eye(4))
    kinds = [(c["type"], c["path"]) for c in decoded(rec)]
    assert kinds == [("set_object", "/meshcat/a/b"), ("set_transform", "/meshcat/a/c")]
    vis["a"].delete()
    assert rec.commands() == []
