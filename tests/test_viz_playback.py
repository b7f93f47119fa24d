"""Playback of a saved Log: the page and the animation round-trip the run."""

from __future__ import annotations

import base64
import re
from pathlib import Path

import numpy as np
import pytest

from sparedof.errors import ConfigurationError, LogFormatError
from sparedof.log import Detection, Log, LogRecorder


def paper_like_log(duration: float = 6.0, dt: float = 0.033, detect_at: float = 3.0) -> Log:
    """A run of the paper's rig, as the simulator records it, with kinematics only.

    The arm wobbles joints 1-2 and, after a detection at ``detect_at`` (the true
    null direction of the feature Jacobian there), slides θ₃ towards −π/3. Feature
    points come from the real robot's forward kinematics, targets from the rig's
    moving object, pixels from the real cameras.
    """
    from sparedof.features import paper_rig

    rig = paper_rig(dt)
    robot = rig.robot
    steps = round(duration / dt) + 1
    meta = {
        "scenario": "viz-test",
        "robot": robot.describe(),
        "cameras": rig.cameras.describe(),
        "path": rig.path.positions(np.linspace(0.0, 5.0, 120)).tolist(),
    }
    rec = LogRecorder(robot.nv, steps, robot.joint_names, meta)
    q0 = np.array(rig.q0, dtype=float)
    k_det = round(detect_at / dt)
    for k in range(steps):
        t = k * dt
        q = q0.copy()
        q[0] += 0.05 * np.sin(2 * np.pi * t / 5)
        q[1] += 0.05 * np.sin(2 * np.pi * t / 5 + 1)
        if k > k_det:
            q[2] = q0[2] + (-np.pi / 3 - q0[2]) * min(1.0, (t - detect_at) / 2.5)
        quantities = {
            "points_world": rig.points.positions(q),
            "targets_world": rig.target.points(t),
            "x": rig.features.value(q),
            "x_d": rig.target(t),
        }
        rec.record(t, q, np.zeros(robot.nv), {"servo": quantities})
        if k == k_det:
            null = np.linalg.svd(rig.features.jacobian(q))[2][-1:].T
            rec.detection(Detection("servo", k, t, "detect", null))
    return rec.finish()


def page_commands(html: str) -> list[dict]:
    """Decode the meshcat commands a standalone page replays."""
    import umsgpack

    block = html[
        html.index("var sparedofCommands = [") : html.index(
            "];", html.index("var sparedofCommands")
        )
    ]
    return [
        umsgpack.unpackb(base64.b64decode(b)) for b in re.findall(r'"([A-Za-z0-9+/=]+)"', block)
    ]


def f32(ext: object) -> np.ndarray:
    return np.frombuffer(ext.data, dtype=np.float32)  # type: ignore[attr-defined]


@pytest.fixture(scope="module")
def saved_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return paper_like_log().save(tmp_path_factory.mktemp("run") / "run.npz")


def test_page_round_trips_frames_and_joint_values(saved_log: Path, tmp_path: Path) -> None:
    from sparedof import viz
    from sparedof.robot import Robot

    log = Log.load(saved_log)
    fps = 10.0
    out = viz.write_html(log, tmp_path / "play.html", fps=fps, speed=2.0)
    html = out.read_text()
    steps = log.frame_indices(fps)

    data = viz.read_page_data(html)
    assert data["steps"] == steps.tolist()
    assert data["joint_names"] == log.joint_names
    np.testing.assert_array_equal(np.array(data["t"]), log.t[steps])
    np.testing.assert_array_equal(np.array(data["q"]), log.q[steps])

    # the animation the page plays: the hand joint's track follows the robot's own FK
    anim = [c for c in page_commands(html) if c["type"] == "set_animation"]
    assert len(anim) == 1
    clips = {a["path"]: a["clip"] for a in anim[0]["animations"]}
    clip = clips["/meshcat/robot/joint4"]
    assert clip["fps"] == fps
    tracks = {tr["name"]: tr for tr in clip["tracks"]}
    times = f32(tracks[".position"]["times"])
    assert times.size == steps.size
    np.testing.assert_allclose(times, (log.t[steps] - log.t[0]) * fps / 2.0, rtol=1e-6)
    positions = f32(tracks[".position"]["values"]).reshape(-1, 3)
    robot = Robot.from_description(log.meta["robot"])
    for j in (0, steps.size // 2, steps.size - 1):
        expected = robot.frame_position(log.q[steps[j]], "joint4")
        np.testing.assert_allclose(positions[j], expected, atol=1e-6)


def test_animation_object_and_ghosts(saved_log: Path) -> None:
    from sparedof.viz import playback

    log = Log.load(saved_log)
    pb = playback.build(log, fps=25.0)
    steps = log.frame_indices(25.0)
    assert pb.steps.tolist() == steps.tolist()
    np.testing.assert_array_equal(pb.q, log.q[steps])
    times, pos = pb.animation.values("/meshcat/robot/joint1", "position")
    assert times.shape == (steps.size,) and pos.shape == (steps.size, 3)
    # the ghost along the detected direction appears at the detection, not before
    det_step = log.detections[0].step
    t_vis, visible = pb.animation.values("/meshcat/ghosts/0p", "visible")
    first_on = t_vis[np.argmax(visible)]
    assert not visible[0] and visible.any()
    frame_of_detection = (log.t[steps[np.searchsorted(steps, det_step)]] - log.t[0]) * 25.0
    assert first_on == pytest.approx(frame_of_detection)
    # ghosts differ from the robot exactly along the direction: q ± 0.35 n / max|n|
    n = log.detections[0].directions[:, 0]
    (_, sign, qg), *_ = playback.scene.ghost_configurations(log.q[-1], n[:, None])
    assert sign == "+"
    np.testing.assert_allclose(qg - log.q[-1], 0.35 * n / np.abs(n).max(), atol=1e-12)


def test_fifty_second_run_page_is_small_and_offline(tmp_path: Path) -> None:
    from sparedof import viz

    log = paper_like_log(duration=50.0, dt=0.01)  # 5001 steps
    out = viz.write_html(log, tmp_path / "long.html")
    size = out.stat().st_size
    frames = len(viz.read_page_data(out.read_text())["steps"])
    print(f"50 s run, {len(log)} steps -> {frames} frames, page {size / 1e6:.2f} MB")
    assert frames == len(log.frame_indices(25.0)) < len(log)
    assert size < 4_000_000
    html = out.read_text()
    urls = set(re.findall(r"https?://[^\s\"'<>)]+", html))
    # the only one is an XML namespace name inside three.js, which is never fetched
    assert urls <= {"http://www.w3.org/1999/xhtml"}, urls
    assert "Content-Security-Policy" in html and "default-src 'none'" in html


def test_bad_input(saved_log: Path, tmp_path: Path) -> None:
    from sparedof.viz import playback

    log = Log.load(saved_log)
    with pytest.raises(ConfigurationError, match="fps"):
        playback.build(log, fps=0.0)
    with pytest.raises(ConfigurationError, match="speed"):
        playback.build(log, speed=-1.0)
    bare = Log(t=log.t, q=log.q, command=log.command, joint_names=log.joint_names)
    with pytest.raises(LogFormatError, match="robot"):
        playback.build(bare)
    assert not (tmp_path / "x.html").exists()


def test_cli_writes_page(
    saved_log: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from sparedof.cli import main

    out = tmp_path / "cli.html"
    assert main(["play", str(saved_log), "--html", str(out), "--speed", "0.5"]) == 0
    assert out.exists()
    assert "wrote" in capsys.readouterr().out
    from sparedof import viz

    assert viz.read_page_data(out.read_text())["speed"] == 0.5


def test_panda_page_uses_light_meshes(tmp_path: Path) -> None:
    from sparedof import viz
    from sparedof.robot import Robot

    panda = Robot.load("panda")
    rec = LogRecorder(panda.nv, 100, panda.joint_names, {"robot": panda.describe()})
    q0 = np.array([0.0, -0.5, 0.0, -2.0, 0.0, 1.6, 0.8])
    for k in range(100):
        rec.record(k * 0.033, q0 + 0.3 * np.sin(0.05 * k), np.zeros(panda.nv))
    rec.detection(Detection("servo", 50, 50 * 0.033, "detect", np.eye(panda.nv)[:, :1]))
    out = viz.write_html(rec.finish(), tmp_path / "panda.html")
    html = out.read_text()
    kinds = set()
    for c in page_commands(html):
        if c["type"] == "set_object":
            obj = c["object"]
            kinds.add(obj.get("object", {}).get("format"))  # .dae: a mesh-file object
            kinds |= {g.get("format") for g in obj.get("geometries", [])}  # .stl: a geometry
    assert "stl" in kinds and "dae" not in kinds  # the 11 MB of .dae would make a 15 MB page
    print(f"Panda page, 100 steps: {out.stat().st_size / 1e6:.2f} MB")
    assert out.stat().st_size < 3_000_000
