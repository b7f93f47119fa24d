"""The camera-image path: link outlines from the URDF geometry, rendered frames, the blob
tracker on any grey frame, and ImageSensor closing the paper rig's loop (real OpenCV)."""

from __future__ import annotations

import numpy as np
import pytest

from sparedof.camera import PinholeCamera
from sparedof.errors import ConfigurationError, ShapeError
from sparedof.features import paper_rig
from sparedof.imaging import BlobTracker, FrameRenderer, ImageSensor, RobotOccluders, detect_blobs
from sparedof.imaging.occluders import shape_points
from sparedof.tasks import State

CAM = PinholeCamera(1000.0, 1000.0, 320.0, 240.0, 640, 480)


@pytest.fixture(scope="module")
def rig():
    return paper_rig()


def test_outlines_are_the_projected_hulls_of_the_links(rig) -> None:
    occ = RobotOccluders(rig.robot, "visual")
    cam = rig.cameras[0]
    outlines = occ.outlines(cam, rig.q0)
    assert len(outlines) == 11  # every primitive of arm4dof's visual model
    # the box of link2 (0.40 x 0.05 x 0.05 m): its outline is the hull of its 8 corners
    world = occ.world_points(rig.q0)
    gm = rig.robot.visual_model
    k = [o.name for o in gm.geometryObjects].index("link2_1")
    corners = world[k][1]
    assert corners.shape == (8, 3)
    uv = cam.project_many(corners)[0]
    poly = outlines[k].polygon
    import cv2

    for p in uv:  # every projected corner is inside (or on) the outline
        assert (
            cv2.pointPolygonTest(poly.astype(np.float32), (float(p[0]), float(p[1])), True) > -1e-3
        )
    assert len(shape_points(gm.geometryObjects[0].geometry, np.ones(3))) == 32  # cylinder rings


@pytest.mark.parametrize("noise", [0.0, 2.0])
def test_rendered_discs_are_found_to_a_few_hundredths_of_a_pixel(noise: float) -> None:
    rng = np.random.default_rng(0)
    renderer = FrameRenderer(CAM, noise=noise, seed=1)
    errors = []
    for _ in range(20):
        uv = rng.uniform([60.0, 60.0], [580.0, 420.0], (3, 2))
        while np.min(np.linalg.norm(uv[:, None] - uv[None], axis=2) + 1e3 * np.eye(3)) < 40:
            uv = rng.uniform([60.0, 60.0], [580.0, 420.0], (3, 2))
        frame = renderer.render(uv, np.full(3, 10.0), np.ones(3))
        found = detect_blobs(frame)
        assert found.shape == (3, 2)
        d = np.linalg.norm(found[:, None] - uv[None], axis=2)
        errors.append(d.min(axis=0))
    assert np.max(errors) < 0.15 and np.median(errors) < 0.05  # px


def test_a_disc_behind_a_link_or_leaving_the_image_is_lost_then_reacquired() -> None:
    from sparedof.imaging.occluders import Outline

    renderer = FrameRenderer(CAM, seed=2)
    tracker = BlobTracker([[200.0, 240.0]])
    bar = Outline(np.array([[280.0, 0.0], [320.0, 0.0], [320.0, 480.0], [280.0, 480.0]]), 0.5, 1)
    seen = []
    for k in range(60):
        u = 200.0 + 8.0 * k  # it slides right: behind the bar, then out of the image
        frame = renderer.render(np.array([[u, 240.0]]), np.array([10.0]), np.array([1.0]), [bar])
        x, valid = tracker(frame)
        seen.append(bool(valid[0]))
        if valid[0] and abs(u - 300.0) > 32.0 and u < 620.0:  # whole, in view
            assert abs(x[0, 0] - u) < 0.2
    seen = np.array(seen)
    assert seen[:8].all()  # u ≤ 256: in view
    assert not seen[12:14].any()  # u = 296, 304: behind the bar
    assert seen[17:50].all()  # re-acquired on the other side
    assert not seen[56:].any()  # u ≥ 648: outside the image


def test_the_tracker_runs_on_a_users_frame() -> None:
    import cv2

    frame = np.full((240, 320), 40, np.uint8)
    for c in ((80, 60), (240, 180)):
        cv2.circle(frame, c, 9, 255, -1, cv2.LINE_AA)
    tracker = BlobTracker([[85.0, 62.0], [236.0, 177.0]])
    x, valid = tracker(frame)
    assert valid.all()
    np.testing.assert_allclose(x, [[80.0, 60.0], [240.0, 180.0]], atol=0.2)
    with pytest.raises(ShapeError, match="frame"):
        tracker(np.zeros((4, 4, 3)))
    with pytest.raises(ConfigurationError):
        BlobTracker([[0.0, 0.0]], max_jump_px=0.0)


def test_image_sensor_measures_the_paper_rig(rig) -> None:
    sensor = ImageSensor(rig.features, seed=0)
    m = sensor(State(0.0, rig.q0))
    assert m.valid.all()
    np.testing.assert_allclose(m.x, rig.features.value(rig.q0), atol=0.15)
    assert len(sensor.last_frames) == 2 and sensor.last_frames[0].shape == (480, 640)
    with pytest.raises(ConfigurationError, match="geometry"):
        ImageSensor(rig.features, geometry="meshes")


def test_the_paper_loop_closes_through_rendered_frames() -> None:
    from sparedof.scenario import find_task_file, load_scenario

    sf = load_scenario(find_task_file("paper_4dof.py"))
    (run,) = sf.build({"case": "2", "sensor": "image", "duration": 2.0, "outliers": 0.05,
                       "outlier_px": 300.0}).runs  # fmt: skip
    log = run.execute(progress=False)
    servo = log.tasks["servo"]
    assert len(log) == round(2.0 / 0.033)
    late = servo["error"][round(1.0 / 0.033) :]
    assert np.sqrt(np.nanmean(late**2)) < 10.0  # px: tracking the circle
    assert servo["rejected"][-1].sum() >= 1  # the outliers were seen and rejected
