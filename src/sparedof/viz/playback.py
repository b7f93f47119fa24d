"""Play a recorded run (a :class:`~sparedof.log.Log`) back in meshcat.

:func:`build` turns a Log into a scene and an animation, subsampled to ``fps``
frames per second of run time. :func:`write_html` writes it as one standalone
page that plays offline (meshcat's viewer inlined; nothing is fetched), and
:func:`play` serves it on 127.0.0.1 with meshcat's player (play, pause, time
slider) until Ctrl-C.

What playback reads from the Log (see docs/architecture.md):

- ``log.t``, ``log.q``, ``log.detections``;
- ``log.meta["robot"]`` (``Robot.describe()``), ``log.meta["cameras"]`` (a list of
  ``PinholeCamera.describe()``), ``log.meta["path"]`` ((N, 3) target-path points, m);
- per task, ``log.tasks[name]["points_world"]`` and ``["targets_world"]`` (K, P, 3), m.

Missing optional parts (cameras, path, points) are simply not drawn.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from sparedof.atomic import write_text
from sparedof.errors import ConfigurationError, LogFormatError
from sparedof.viz import scene

DEFAULT_FPS = 25.0
"""Frames per second of run time kept by default in an animation."""

PLAYBACK_JSON_ID = "sparedof-playback"
"""``id`` of the page's ``<script type="application/json">`` holding the frames' t and q."""


SEEK_SCRIPT = """
// page.html#t=12.5 opens the run paused at 12.5 s of run time (a link to a moment)
(function () {
  const m = /(?:^#|&)t=([0-9.]+)/.exec(window.location.hash);
  if (!m) return;
  const info = JSON.parse(document.getElementById("sparedof-playback").textContent);
  const a = viewer.animator;
  a.play();
  a.seek(parseFloat(m[1]) / info.speed);
  a.pause();
})();
"""


# ------------------------------------------------------------------ animation
@dataclass
class Track:
    """One animated property of one scene node.

    Attributes:
        jstype: three.js track type (``"vector3"``, ``"quaternion"``, ``"boolean"``).
        times: key times, in animation frames (seconds × fps).
        values: one value per key (a 3- or 4-vector, or a bool).
    """

    jstype: str
    times: list[float] = field(default_factory=list)
    values: list[Any] = field(default_factory=list)


class Animation:
    """A meshcat animation stored compactly.

    It is used like ``meshcat.animation.Animation`` (``at_frame(vis, frame)``,
    then ``frame[path].set_transform(T)``) and given to ``Visualizer.set_animation``.
    Unlike meshcat's, which sends every key as a ``{"time", "value"}`` map of
    float64s, it lowers each track to flat ``times``/``values`` float32 typed
    arrays (a form three.js's ``KeyframeTrack.parse`` reads directly): about 5×
    smaller, so a 50 s run fits a page of about a megabyte.

    Attributes:
        fps: frames per second of the clip (the time unit of the keys).
        tracks: per scene path (absolute, e.g. ``/meshcat/robot/joint1``), per
            property, a :class:`Track`.
    """

    def __init__(self, fps: float = DEFAULT_FPS) -> None:
        self.fps = float(fps)
        self.tracks: dict[str, dict[str, Track]] = {}

    def at_frame(self, vis: Any, frame: float) -> _Frame:
        """A writer of keys at ``frame`` for the nodes under ``vis``'s path."""
        return _Frame(self, vis.path.lower(), float(frame))

    def _key(self, path: str, prop: str, jstype: str, frame: float, value: Any) -> None:
        track = self.tracks.setdefault(path, {}).setdefault(prop, Track(jstype))
        track.times.append(frame)
        track.values.append(value)

    def values(self, path: str, prop: str) -> tuple[np.ndarray, np.ndarray]:
        """(times in frames (F,), values (F, d)) of one track, for inspection and tests."""
        track = self.tracks[path][prop]
        return np.asarray(track.times), np.asarray(track.values)

    def lower(self) -> list[dict[str, Any]]:
        """The ``animations`` list of meshcat's ``set_animation`` command."""
        import umsgpack
        from meshcat.geometry import threejs_type

        def f32(a: Any) -> Any:
            arr = np.ascontiguousarray(np.asarray(a, dtype=np.float32).ravel())
            return umsgpack.Ext(threejs_type(arr.dtype)[1], arr.tobytes())

        out = []
        for path, props in self.tracks.items():
            tracks = []
            for prop, tr in props.items():
                values = [bool(v) for v in tr.values] if tr.jstype == "boolean" else f32(tr.values)
                tracks.append(
                    {
                        "name": "." + prop,
                        "type": tr.jstype,
                        "times": f32(tr.times),
                        "values": values,
                    }
                )
            out.append(
                {"path": path, "clip": {"fps": self.fps, "name": "default", "tracks": tracks}}
            )
        return out


class _Frame:
    """Keys at one frame for the node at ``path`` (and, by indexing, its children)."""

    def __init__(self, animation: Animation, path: str, frame: float) -> None:
        self._anim = animation
        self._path = path.rstrip("/")
        self._frame = frame

    def __getitem__(self, sub: str) -> _Frame:
        path = sub if sub.startswith("/") else f"{self._path}/{sub}"
        return _Frame(self._anim, path, self._frame)

    def set_transform(self, matrix: np.ndarray) -> None:
        import meshcat.transformations as tf

        m = np.asarray(matrix, dtype=float)
        w, x, y, z = tf.quaternion_from_matrix(m)
        self._anim._key(self._path, "position", "vector3", self._frame, m[:3, 3].tolist())
        self._anim._key(self._path, "quaternion", "quaternion", self._frame, [x, y, z, w])

    def set_property(self, prop: str, jstype: str, value: Any) -> None:
        self._anim._key(self._path, prop, jstype, self._frame, value)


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

    def summary(self) -> dict[str, Any]:
        """The frames' steps, times and joint values (what the page embeds as JSON)."""
        return {
            "format": "sparedof-playback",
            "version": 1,
            "fps": self.fps,
            "speed": self.speed,
            "joint_names": list(self.joint_names),
            "steps": self.steps.tolist(),
            "t": self.times.tolist(),
            "q": self.q.tolist(),
            "view": {
                "eye": self.eye.tolist(),
                "target": self.target.tolist(),
                "fov": scene.VIEW_FOV,
            },
        }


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

    if not (np.isfinite(fps) and fps > 0):
        raise ConfigurationError(f"fps must be > 0, got {fps!r}")
    if not (np.isfinite(speed) and speed > 0):
        raise ConfigurationError(f"speed must be > 0, got {speed!r}")
    if len(log) == 0:
        raise ConfigurationError("the log has no steps to play")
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

    # the view frames the robot's reach over the run, the path and the cameras
    extent = [
        T[:3, 3] for s in steps[:: max(1, len(steps) // 20)] for _, T in geom.joint_placements(q[s])
    ]
    extent.append(np.zeros(3))
    if path_pts is not None:
        extent += list(path_pts)
    extent += [scene.camera_pose(c)[:3, 3] for c in cams if scene.is_fixed(c)]
    eye, target = scene.default_view(np.vstack(extent))
    scene.style(vis, eye, target)
    scene.draw_robot(vis, geom)
    # ghosts are up to six more robots: light meshes ("auto") whatever the robot's
    ghost_geom = scene.RobotGeometry.of(robot, "auto")
    scene.draw_ghosts(vis, ghost_geom)
    scene.draw_cameras(vis, cams, view_from=eye)
    if path_pts is not None:
        scene.draw_path(vis, path_pts)
    for task, kind, arr in points:
        scene.draw_points(vis, arr.shape[1], kind, prefix=f"{kind}/{task}")

    # the first frame as the static scene, for a page shown before (or without) playing
    scene.place_robot(vis, geom, q[steps[0]])
    scene.place_cameras(vis, cams, q[steps[0]], eye)
    for task, kind, arr in points:
        if np.all(np.isfinite(arr[steps[0]])):
            scene.place_points(vis, arr[steps[0]], f"{kind}/{task}")

    anim = Animation(fps=fps)
    dirs = directions_at(log, steps)
    shown_before: set[str] = set()
    all_ghosts = [scene.ghost_path(d, s) for d in range(scene.MAX_GHOST_DIRECTIONS) for s in "+-"]
    for j, s in enumerate(steps):
        frame = anim.at_frame(vis, (t[s] - t[steps[0]]) * fps / speed)
        scene.place_robot(frame, geom, q[s])
        scene.place_cameras(frame, cams, q[s], eye)
        for task, kind, arr in points:
            p = arr[s]
            if np.all(np.isfinite(p)):
                scene.place_points(frame, p, f"{kind}/{task}")
        shown = set()
        for d, sign, qg in scene.ghost_configurations(q[s], dirs[j]):
            gp = scene.ghost_path(d, sign)
            scene.place_robot(frame, ghost_geom, qg, gp)
            shown.add(gp)
        for gp in all_ghosts:
            if j == 0 or (gp in shown) != (gp in shown_before):
                frame[gp].set_property("visible", "boolean", gp in shown)
        shown_before = shown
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
    )


# ---------------------------------------------------------------- outputs
def _swatch(color: int, round_: bool = True) -> str:
    radius = "50%" if round_ else "2px"
    return (
        f'<span style="display:inline-block;width:10px;height:10px;border-radius:{radius};'
        f'background:#{color:06x};margin:0 4px 0 8px"></span>'
    )


def legend_html(image_png: bytes | None = None) -> str:
    """The page's overlay: a legend of the scene and, if given, the image-plane picture."""
    import base64

    ghosts = "".join(
        _swatch(c, False) + f"{i + 1}{'st' if i == 0 else 'nd' if i == 1 else 'rd'}"
        for i, c in enumerate(scene.GHOST_COLORS)
    )
    box = (
        "position:fixed;left:8px;bottom:8px;max-width:46vw;padding:6px 10px;"
        "background:rgba(255,255,255,0.85);font:12px sans-serif;color:#222;"
        "border-radius:4px;pointer-events:none"
    )
    html = (
        f'<div id="sparedof-legend" style="{box}">'
        f"{_swatch(scene.FEATURE_COLORS[0])}{_swatch(scene.FEATURE_COLORS[1])}features"
        f"{_swatch(scene.TARGET_COLORS[0])}{_swatch(scene.TARGET_COLORS[1])}targets"
        f"{_swatch(scene.PATH_COLOR, False)}target path<br>"
        f"ghosts: the robot at q ± {scene.GHOST_ANGLE} rad along each detected redundant "
        f"direction (the motion the task does not see):{ghosts}<br>"
        "play, pause, time: Open Controls, Animations; page.html#t=12.5 opens at 12.5 s"
        "</div>\n"
    )
    if image_png:
        src = "data:image/png;base64," + base64.b64encode(image_png).decode("ascii")
        html += (
            '<img id="sparedof-image-plane" alt="what the robot sees" '
            'style="position:fixed;right:8px;bottom:8px;width:min(42vw,520px);'
            f'background:white;border-radius:4px;opacity:0.92" src="{src}">\n'
        )
    return html


def image_plane_bytes(log: Any) -> bytes | None:
    """The image-plane picture of a run as PNG bytes, or None if the log cannot give one."""
    import io

    from sparedof.errors import NameNotFound
    from sparedof.plots.image_plane import image_plane_figure

    try:
        fig = image_plane_figure(log, size=(7.0, 2.9))
    except (NameNotFound, LogFormatError):
        return None
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=80)
    return buf.getvalue()


def page(
    playback: Playback,
    title: str = "sparedof playback",
    autoplay: bool = True,
    image_png: bytes | None = None,
) -> str:
    """The standalone HTML of a built playback.

    Args:
        playback: built with ``vis=None`` (the scene recorded in memory).
        title: the page title.
        autoplay: start playing when the page opens (else it shows the first frame).
        image_png: a picture to show in a corner (the image planes, :func:`image_plane_bytes`).
    """
    window = playback.vis.window
    if not isinstance(window, scene.SceneRecorder):
        raise ConfigurationError("page() needs a playback built with vis=None (in memory)")
    playback.vis.set_animation(playback.animation, play=autoplay, repetitions=1)
    return scene.standalone_html(
        window.commands(),
        title=title,
        data={PLAYBACK_JSON_ID: playback.summary()},
        script=SEEK_SCRIPT,
        overlay=legend_html(image_png),
    )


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
        image_plane: show what the cameras saw over the run (features, targets and their
            trails, :mod:`sparedof.plots.image_plane`) in a corner, when the log has it.
        **kwargs: ``robot=``, ``cameras=`` (see :func:`build`).

    Returns:
        the path written.
    """
    pb = build(log, None, fps=fps, speed=speed, geometry=geometry, **kwargs)
    title = f"sparedof playback: {log.meta.get('scenario', Path(path).stem)}"
    picture = image_plane_bytes(log) if image_plane else None
    text = page(pb, title=title, autoplay=autoplay, image_png=picture)
    return write_text(path, text)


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
    geometry: str = "visual",
    block: bool = True,
    **kwargs: Any,
) -> Any:
    """Serve a Log's playback on 127.0.0.1 with meshcat's player.

    Prints the URL. With ``block`` (the default) it serves until Ctrl-C, then stops
    the server; otherwise it returns the running :class:`~sparedof.viz.live.ViewerServer`
    (call ``close()`` on it).

    Args:
        log: the recorded run.
        fps: frames per second of run time to keep.
        speed: playback speed factor.
        geometry: ``"visual"`` (URDF meshes; served locally, size does not matter),
            ``"collision"`` or ``"auto"``.
        block: serve until Ctrl-C.
        **kwargs: ``robot=``, ``cameras=`` (see :func:`build`).
    """
    import time

    from sparedof.viz.live import ViewerServer, connect

    server = ViewerServer()
    try:
        vis = connect(server)
        pb = build(log, vis, fps=fps, speed=speed, geometry=geometry, **kwargs)
        vis.set_animation(pb.animation, play=True, repetitions=1)
        print(f"sparedof: playing back at {server.web_url} (Ctrl-C to stop)", flush=True)
        if not block:
            return server
        while server.running:
            time.sleep(0.5)
    except KeyboardInterrupt:
        pass
    except BaseException:
        server.close()
        raise
    server.close()
    return server
