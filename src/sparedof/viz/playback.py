"""Play a recorded run (a :class:`~sparedof.log.Log`) back: one page, offline or served.

:func:`build` turns a Log into a meshcat scene and an animation, subsampled to
``fps`` frames per second of run time. :func:`write_html` writes it as one
standalone page that plays offline (meshcat's viewer inlined; nothing is
fetched), and :func:`play` serves the very same page on 127.0.0.1 until Ctrl-C.
The page (:mod:`sparedof.viz.page`) has its own player: play/pause, a time
slider, the current time, the detection and release events marked on the
timeline and announced when reached, the cameras' image planes following the
current time, and a legend of what is drawn.

What playback reads from the Log (see docs/architecture.md):

- ``log.t``, ``log.q``, ``log.detections``;
- ``log.meta["robot"]`` (``Robot.describe()``), ``log.meta["cameras"]`` (a list of
  ``PinholeCamera.describe()``), ``log.meta["path"]`` ((N, 3) target-path points, m);
- per task, ``log.tasks[name]["points_world"]`` and ``["targets_world"]`` (K, P, 3), m,
  and, for the image planes, ``["x"]`` and ``["x_d"]`` (K, m), px.

Missing optional parts (cameras, path, points, image features) are simply not drawn.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from sparedof.atomic import write_text
from sparedof.errors import ConfigurationError, LogFormatError
from sparedof.viz import scene
from sparedof.viz.animation import Animation

__all__ = [
    "DEFAULT_FPS",
    "PLAYBACK_JSON_ID",
    "Animation",
    "Playback",
    "build",
    "cameras_of",
    "directions_at",
    "page",
    "play",
    "read_page_data",
    "render",
    "robot_of",
    "save_page",
    "serve",
    "write_html",
]

DEFAULT_FPS = 25.0
"""Frames per second of run time kept by default in an animation."""

PLAYBACK_JSON_ID = "sparedof-playback"
"""``id`` of the page's ``<script type="application/json">`` holding the frames' t and q."""


# ------------------------------------------------------------------ the Log
def robot_of(log: Any) -> Any:
    """The robot a Log was recorded with, rebuilt from ``log.meta["robot"]``."""
    from sparedof.robot import Robot

    desc = log.meta.get("robot")
    if not desc:
        raise LogFormatError(
            "this log has no meta['robot'] (a Robot.describe() dict), so it cannot be "
            f"played back; its meta keys: {sorted(log.meta)}"
        )
    return Robot.from_description(desc)


def cameras_of(log: Any, robot: Any = None) -> list[Any]:
    """The cameras of ``log.meta["cameras"]`` (an empty list when there are none)."""
    descs = log.meta.get("cameras") or []
    if not descs:
        return []
    from sparedof.camera import PinholeCamera

    out = []
    for d in descs:
        try:
            out.append(PinholeCamera.from_description(d, robot=robot))
        except TypeError:  # a from_description without a robot argument
            out.append(PinholeCamera.from_description(d))
    return out


def directions_at(log: Any, steps: np.ndarray) -> list[np.ndarray | None]:
    """The detected redundant directions in force at each step, all tasks side by side.

    Returns:
        per step, an (n, k) array (k ≥ 1), or None when no task holds a detection.
    """
    events = sorted(log.detections, key=lambda d: d.step)
    latest: dict[str, np.ndarray | None] = {}
    out: list[np.ndarray | None] = []
    e = 0
    for step in steps:
        while e < len(events) and events[e].step <= step:
            ev = events[e]
            N = np.asarray(ev.directions, dtype=float)
            keep = ev.kind == "detect" and N.ndim == 2 and N.shape[1] > 0
            latest[ev.task] = N if keep else None
            e += 1
        held = [N for N in latest.values() if N is not None]
        out.append(np.hstack(held) if held else None)
    return out


def _task_points(log: Any) -> list[tuple[str, str, np.ndarray]]:
    """(task, kind, (K, P, 3) array) for each task that recorded world points."""
    out = []
    for task, quantities in log.tasks.items():
        for key, kind in (
            ("points_world", scene.FEATURE_PATH),
            ("targets_world", scene.TARGET_PATH),
        ):
            arr = quantities.get(key)
            if arr is None:
                continue
            a = np.asarray(arr, dtype=float)
            if a.ndim != 3 or a.shape[2] != 3 or a.shape[0] != len(log):
                raise LogFormatError(
                    f"log task {task!r} quantity {key!r}: expected shape ({len(log)}, P, 3), "
                    f"got {a.shape}"
                )
            out.append((task, kind, a))
    return out


def events_of(log: Any) -> list[dict[str, Any]]:
    """The detection and release events of a run, for the page's timeline.

    Returns:
        per event: ``t`` (s), ``kind`` (``"detect"`` | ``"release"``), ``task`` and
        ``count`` (redundant directions held after it).
    """
    out = []
    for d in sorted(log.detections, key=lambda d: d.step):
        N = np.asarray(d.directions, dtype=float)
        count = int(N.shape[1]) if N.ndim == 2 else 0
        out.append({"t": float(d.t), "kind": str(d.kind), "task": str(d.task), "count": count})
    return out


@dataclass
class Playback:
    """A Log turned into a meshcat scene and animation.

    Attributes:
        vis: the ``meshcat.Visualizer`` holding the scene (and, once sent, the animation).
        animation: the :class:`Animation`.
        steps: (F,) the Log step of each animation frame.
        times: (F,) run time of each frame, s.
        q: (F, n) joint positions of each frame, rad | m.
        joint_names: the n joint names.
        fps: frames per second of run time kept; speed: playback speed factor.
        eye, target: where meshcat's camera looks from and at (world, m).
        ghost_directions: how many redundant directions ever get ghosts (0 to
            ``scene.MAX_GHOST_DIRECTIONS``).
        events: the run's detection and release events (:func:`events_of`).
        drawn: what the scene shows besides the robot: ``"features"``, ``"targets"``,
            ``"path"``, ``"cameras"``.
    """

    vis: Any
    animation: Animation
    steps: np.ndarray
    times: np.ndarray
    q: np.ndarray
    joint_names: list[str]
    fps: float
    speed: float
    eye: np.ndarray
    target: np.ndarray
    ghost_directions: int = 0
    events: list[dict[str, Any]] = field(default_factory=list)
    drawn: list[str] = field(default_factory=list)

    def summary(self) -> dict[str, Any]:
        """The frames' steps, times and joint values (what the page embeds as JSON)."""
        return {
            "format": "sparedof-playback",
            "version": 2,
            "fps": self.fps,
            "speed": self.speed,
            "joint_names": list(self.joint_names),
            "steps": self.steps.tolist(),
            "t": self.times.tolist(),
            "q": self.q.tolist(),
            "events": list(self.events),
            "ghost_directions": self.ghost_directions,
            "view": {
                "eye": self.eye.tolist(),
                "target": self.target.tolist(),
                "fov": scene.VIEW_FOV,
            },
        }


def _check(log: Any, fps: float, speed: float) -> None:
    if not (np.isfinite(fps) and fps > 0):
        raise ConfigurationError(f"fps must be > 0, got {fps!r}")
    if not (np.isfinite(speed) and speed > 0):
        raise ConfigurationError(f"speed must be > 0, got {speed!r}")
    if len(log) == 0:
        raise ConfigurationError("the log has no steps to play")


def _view(geom: Any, q: np.ndarray, steps: np.ndarray, path_pts: Any, cams: list[Any]) -> Any:
    """(eye, target) framing the robot's reach over the run, the path and the fixed cameras."""
    extent = [
        T[:3, 3] for s in steps[:: max(1, len(steps) // 20)] for _, T in geom.joint_placements(q[s])
    ]
    extent.append(np.zeros(3))
    if path_pts is not None:
        extent += list(path_pts)
    fixed = [scene.camera_pose(c)[:3, 3] for c in cams if scene.is_fixed(c)]
    extent += fixed
    return scene.default_view(np.vstack(extent), avoid=np.array(fixed) if fixed else None)


def _key_frames(
    anim: Animation,
    vis: Any,
    frames: Sequence[tuple[float, np.ndarray, np.ndarray | None, int]],
    place: Callable[[Any, np.ndarray, int], None],
    ghost_geom: Any,
) -> int:
    """Key every frame: the robot and what ``place`` moves, then the ghosts.

    Args:
        frames: per frame (clip frame number, q, redundant directions or None, step).
        place: moves the robot, cameras and points at one frame (frame writer, q, step).

    Returns:
        how many ghost directions were shown at some frame.
    """
    shown_before: set[str] = set()
    all_ghosts = [scene.ghost_path(d, s) for d in range(scene.MAX_GHOST_DIRECTIONS) for s in "+-"]
    most = 0
    for j, (number, q, dirs, step) in enumerate(frames):
        frame = anim.at_frame(vis, number)
        place(frame, q, step)
        shown = set()
        for d, sign, qg in scene.ghost_configurations(q, dirs):
            gp = scene.ghost_path(d, sign)
            scene.place_robot(frame, ghost_geom, qg, gp)
            shown.add(gp)
            most = max(most, d + 1)
        for gp in all_ghosts:
            if j == 0 or (gp in shown) != (gp in shown_before):
                frame[gp].set_property("visible", "boolean", gp in shown)
        shown_before = shown
    return most


def build(
    log: Any,
    vis: Any = None,
    fps: float = DEFAULT_FPS,
    speed: float = 1.0,
    geometry: str = "auto",
    robot: Any = None,
    cameras: Sequence[Any] | None = None,
) -> Playback:
    """Draw a Log's scene into ``vis`` and build its animation (not yet sent).

    Args:
        log: the recorded run.
        vis: a ``meshcat.Visualizer`` (None: one recording in memory, for a page).
        fps: frames per second of run time to keep (the run is subsampled to it).
        speed: playback speed factor (2: twice as fast as the run).
        geometry: robot geometry, ``"visual"``, ``"collision"`` or ``"auto"``
            (visual unless its meshes exceed a few MB, as the Panda's do).
        robot: the robot (default: rebuilt from ``log.meta["robot"]``).
        cameras: the cameras (default: rebuilt from ``log.meta["cameras"]``).

    Raises:
        ConfigurationError: ``fps`` or ``speed`` not > 0, or an empty log.
        LogFormatError: the log lacks what playback needs (see the module docstring).
    """
    import meshcat

    _check(log, fps, speed)
    robot = robot_of(log) if robot is None else robot
    geom = scene.RobotGeometry.of(robot, geometry)
    if log.q.shape[1] != geom.nv:
        raise LogFormatError(
            f"log q has {log.q.shape[1]} joints, the robot {geom.nv} ({log.joint_names})"
        )
    cams = cameras_of(log, robot) if cameras is None else list(cameras)
    if vis is None:
        vis = meshcat.Visualizer(window=scene.SceneRecorder())
    path_pts = log.meta.get("path")
    path_pts = None if path_pts is None or len(path_pts) == 0 else scene.as_points("path", path_pts)
    points = _task_points(log)
    steps = log.frame_indices(fps)
    t = np.asarray(log.t, dtype=float)
    q = np.asarray(log.q, dtype=float)

    eye, target = _view(geom, q, steps, path_pts, cams)
    scene.style(vis, eye, target)
    scene.draw_robot(vis, geom)
    ghost_geom = scene.RobotGeometry.of(robot, "auto")  # up to six copies: light meshes
    scene.draw_ghosts(vis, ghost_geom)
    scene.draw_cameras(vis, cams, view_from=eye)
    if path_pts is not None:
        scene.draw_path(vis, path_pts)
    for task, kind, arr in points:
        scene.draw_points(vis, arr.shape[1], kind, prefix=f"{kind}/{task}")

    def place(target_: Any, qs: np.ndarray, step: int) -> None:
        scene.place_robot(target_, geom, qs)
        scene.place_cameras(target_, cams, qs, eye)
        for task, kind, arr in points:
            if np.all(np.isfinite(arr[step])):
                scene.place_points(target_, arr[step], f"{kind}/{task}")

    place(vis, q[steps[0]], int(steps[0]))  # the first frame as the static scene
    anim = Animation(fps=fps)
    dirs = directions_at(log, steps)
    frames = [
        ((t[s] - t[steps[0]]) * fps / speed, q[s], dirs[j], int(s)) for j, s in enumerate(steps)
    ]
    ghosts = _key_frames(anim, vis, frames, place, ghost_geom)
    drawn = sorted({kind for _, kind, _ in points})
    drawn += ["path"] * (path_pts is not None) + ["cameras"] * bool(cams)
    return Playback(
        vis=vis,
        animation=anim,
        steps=np.asarray(steps),
        times=t[steps],
        q=q[steps],
        joint_names=list(log.joint_names),
        fps=float(fps),
        speed=float(speed),
        eye=eye,
        target=target,
        ghost_directions=ghosts,
        events=events_of(log),
        drawn=drawn,
    )


# ---------------------------------------------------------------- outputs
def page(
    playback: Playback,
    title: str = "sparedof playback",
    autoplay: bool = True,
    log: Any = None,
) -> str:
    """The standalone HTML of a built playback.

    Args:
        playback: built with ``vis=None`` (the scene recorded in memory).
        title: the page title.
        autoplay: start playing when the page opens (else it shows the first frame).
        log: the run, for the image-plane inset (None: no inset).
    """
    from sparedof.viz import page as page_

    window = playback.vis.window
    if not isinstance(window, scene.SceneRecorder):
        raise ConfigurationError("page() needs a playback built with vis=None (in memory)")
    playback.vis.set_animation(playback.animation, play=False, repetitions=1)
    info = playback.summary()
    info["autoplay"] = bool(autoplay)
    info["title"] = title
    inset = page_.inset_data(log, playback.steps) if log is not None else None
    return scene.standalone_html(
        window.commands(),
        title=title,
        data={PLAYBACK_JSON_ID: info, page_.INSET_JSON_ID: inset},
        script=page_.script(),
        overlay=page_.overlay(playback, inset is not None),
        style=page_.style(),
    )


def render(
    log: Any,
    fps: float = DEFAULT_FPS,
    speed: float = 1.0,
    geometry: str = "auto",
    autoplay: bool = True,
    image_plane: bool = True,
    title: str | None = None,
    **kwargs: Any,
) -> str:
    """A Log's playback page as HTML text (see :func:`write_html` for the arguments)."""
    pb = build(log, None, fps=fps, speed=speed, geometry=geometry, **kwargs)
    title = title or f"sparedof playback: {log.meta.get('scenario', 'run')}"
    return page(pb, title=title, autoplay=autoplay, log=log if image_plane else None)


def write_html(
    log: Any,
    path: str | os.PathLike[str],
    fps: float = DEFAULT_FPS,
    speed: float = 1.0,
    geometry: str = "auto",
    autoplay: bool = True,
    image_plane: bool = True,
    **kwargs: Any,
) -> Path:
    """Write a Log's playback as one standalone page that plays offline.

    The page inlines meshcat's viewer and the whole animation; it fetches nothing.
    It also embeds the frames' steps, times and joint values as JSON in
    ``<script id="sparedof-playback" type="application/json">``.

    Args:
        log: the recorded run.
        path: the ``.html`` file to write (atomically).
        fps: frames per second of run time to keep.
        speed: playback speed factor.
        geometry: ``"visual"``, ``"collision"`` or ``"auto"`` (see :func:`build`).
        autoplay: start playing when the page opens.
        image_plane: show what the cameras see (features, targets and their trails,
            a cursor at the current time) in a corner, when the log has it.
        **kwargs: ``robot=``, ``cameras=`` (see :func:`build`).

    Returns:
        the path written.
    """
    title = f"sparedof playback: {log.meta.get('scenario', Path(path).stem)}"
    text = render(log, fps, speed, geometry, autoplay, image_plane, title=title, **kwargs)
    return _write_text(Path(path), text)


def save_page(text: str, path: str | os.PathLike[str]) -> Path:
    """Write a rendered page (:func:`render`) to ``path``, atomically. Returns the path."""
    return _write_text(Path(path), text)


def _write_text(out: Path, text: str) -> Path:
    """Write the page atomically (:func:`sparedof.atomic.write_text`)."""
    return Path(write_text(out, text))


def read_page_data(html: str) -> Mapping[str, Any]:
    """The JSON a playback page embeds (steps, t, q, joint names), for checks and tools."""
    start_tag = f'<script type="application/json" id="{PLAYBACK_JSON_ID}">'
    i = html.find(start_tag)
    if i < 0:
        raise LogFormatError("this page holds no sparedof playback data")
    j = html.index("</script>", i)
    return dict(json.loads(html[i + len(start_tag) : j].replace("<\\/", "</")))


def play(
    log: Any,
    fps: float = DEFAULT_FPS,
    speed: float = 1.0,
    geometry: str = "auto",
    block: bool = True,
    **kwargs: Any,
) -> Any:
    """Serve a Log's playback page on 127.0.0.1 (the page :func:`write_html` writes).

    Prints the URL. With ``block`` (the default) it serves until Ctrl-C, then stops
    the server; otherwise it returns the running :class:`~sparedof.viz.server.PageServer`
    (call ``close()`` on it).

    Args:
        log: the recorded run.
        fps: frames per second of run time to keep.
        speed: playback speed factor.
        geometry: ``"visual"``, ``"collision"`` or ``"auto"`` (see :func:`build`).
        block: serve until Ctrl-C.
        **kwargs: ``robot=``, ``cameras=`` (see :func:`build`).
    """
    return serve(render(log, fps, speed, geometry, **kwargs), block)


def serve(html: str, block: bool = True) -> Any:
    """Serve a page (:func:`render`) on 127.0.0.1; prints its URL.

    With ``block``, until Ctrl-C (then the server stops); otherwise returns the running
    :class:`~sparedof.viz.server.PageServer` (call ``close()`` on it).
    """
    import time

    from sparedof.viz.server import PageServer

    server = PageServer(html)
    if not block:
        print(f"sparedof: playing back at {server.web_url} (until closed)", flush=True)
        return server
    try:  # from the line on: a Ctrl-C right after it must still stop cleanly
        print(f"sparedof: playing back at {server.web_url} (Ctrl-C to stop)", flush=True)
        while server.running:
            time.sleep(0.5)
    except KeyboardInterrupt:
        pass
    finally:
        server.close()
    return server
