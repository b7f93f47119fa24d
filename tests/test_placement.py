"""Automatic stereo placement: every sample inside both images, depth observable, bad input."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from sparedof import errors
from sparedof.features import FramePoints, ImageFeatures
from sparedof.placement import place_stereo, workspace_samples
from sparedof.robot import Robot, example_robot_data_dir

ROOT = Path(__file__).resolve().parents[1]
READY = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])


def _inside(cam, points: np.ndarray) -> np.ndarray:
    uv = np.array([cam.project(p).uv for p in points])
    return (uv[:, 0] > 0) & (uv[:, 0] < cam.width) & (uv[:, 1] > 0) & (uv[:, 1] < cam.height)


def test_panda_workspace_and_target_inside_both_images(panda: Robot) -> None:
    ring = panda.frame_position(READY, "panda_hand_tcp") + 0.05 * np.array(
        [[0.0, np.cos(a), np.sin(a)] for a in np.linspace(0, 2 * np.pi, 24)]
    )
    pl = place_stereo(panda, "panda_hand_tcp", READY, extra_points=ring, spread=0.15)
    assert pl.samples.shape == (128 + 24, 3)
    # fresh samples (another seed) around q0 are inside too: the sphere was framed
    fresh = workspace_samples(panda, "panda_hand_tcp", READY, spread=0.1, seed=7)
    for cam in pl.cameras:
        assert _inside(cam, pl.samples).all()
        assert _inside(cam, fresh).all()
        assert all(cam.project(p).depth > 0.3 for p in pl.samples)
    assert pl.min_border_px > 0.1 * 240 - 1e-6  # border=0.15 of the half-image, ≥ 10 % kept
    eyes = np.array([c.pose().translation for c in pl.cameras])
    assert np.linalg.norm(eyes - pl.center, axis=1) == pytest.approx([pl.distance] * 2)
    # azimuths ±15° (baseline 30°) at 20° elevation, seen from the centre
    a, b = eyes - pl.center
    cos = a @ b / np.linalg.norm(a) / np.linalg.norm(b)
    el, base = np.radians(20.0), np.radians(30.0)
    assert cos == pytest.approx(np.cos(el) ** 2 * np.cos(base) + np.sin(el) ** 2)
    # a point seen by the pair has a rank-3 image Jacobian: depth is observable
    feats = ImageFeatures(pl.cameras, FramePoints(panda, "panda_hand_tcp"))
    s = np.linalg.svd(feats.jacobian(READY), compute_uv=False)
    assert s[2] > 0.05 * s[0] and s[3] < 1e-9 * s[0]
    desc = pl.describe()
    assert desc["names"] == ["cam_left", "cam_right"] and len(desc["eyes"]) == 2


@pytest.mark.parametrize(
    ("urdf", "frame", "q0"),
    [
        ("ur5", "tool0", [0.0, -1.2, 1.5, -1.9, -1.57, 0.0]),
        ("prismatic5", "tool", [0.0, 0.15, -0.3, 0.1, 0.6]),
    ],
)
def test_other_robots(urdf: str, frame: str, q0: list[float]) -> None:
    if urdf == "ur5":
        path = example_robot_data_dir() / "ur_description" / "urdf" / "ur5_robot.urdf"
    else:
        path = ROOT / "robots" / "prismatic5" / "prismatic5.urdf"
    robot = Robot.from_urdf(path)
    pl = place_stereo(robot, frame, q0, baseline_deg=90.0, width=320, height=240)
    for cam in pl.cameras:
        assert (cam.width, cam.height) == (320, 240)
        assert _inside(cam, pl.samples).all()


def test_given_distance_or_focal_length(panda: Robot) -> None:
    near = place_stereo(panda, "panda_hand_tcp", READY, distance=1.5)
    assert near.distance == pytest.approx(1.5)
    fixed_f = place_stereo(panda, "panda_hand_tcp", READY, f=600.0)
    assert fixed_f.f == pytest.approx(600.0)
    for pl in (near, fixed_f):
        for cam in pl.cameras:
            assert _inside(cam, pl.samples).all()


def test_bad_input(panda: Robot) -> None:
    with pytest.raises(errors.FrameNotFound, match="panda_hand_tcp"):
        place_stereo(panda, "hand_tpc", READY)
    with pytest.raises(errors.ShapeError, match=r"q0: expected shape \(7,\), got \(6,\)"):
        place_stereo(panda, "panda_hand_tcp", READY[:6])
    with pytest.raises(errors.ConfigurationError, match="baseline_deg"):
        place_stereo(panda, "panda_hand_tcp", READY, baseline_deg=0.0)
    with pytest.raises(errors.ConfigurationError, match="cannot frame"):
        place_stereo(panda, "panda_hand_tcp", READY, distance=0.5, f=3000.0)
    with pytest.raises(errors.NonFiniteError):
        place_stereo(panda, "panda_hand_tcp", READY, extra_points=[[0.0, np.nan, 0.0]])
