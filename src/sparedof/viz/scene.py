"""What sparedof draws in meshcat: the robot, its ghosts, cameras, features, targets, path.

Everything here works on any meshcat ``Visualizer`` (one talking to a server, or
one that only records the scene in memory, :class:`SceneRecorder`) and, for
the moving parts, on a frame of a ``meshcat.animation.Animation`` as well.

Scene tree (under meshcat's ``/meshcat``):

- ``robot/visuals/<geometry>``: the robot's visual geometry (URDF meshes or primitives);
- ``ghosts/<d><sign>/visuals/<geometry>``: translucent copies of the robot displaced by
  ``±GHOST_ANGLE`` along the d-th detected redundant direction: the motion the task
  does not see;
- ``cameras/<name>``: each camera's frustum (lines) and its name (a text label);
- ``features/p<i>`` and ``targets/p<i>``: small spheres (features cool colours,
  targets warm colours);
- ``path``: the target trajectory as a line.

meshcat (and Pinocchio's meshcat support) is imported inside the functions.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from sparedof.errors import ConfigurationError, ShapeError, check_finite

ROBOT_PATH = "robot"
GHOST_PATH = "ghosts"
CAMERA_PATH = "cameras"
FEATURE_PATH = "features"
TARGET_PATH = "targets"
LINE_PATH = "path"

FEATURE_COLORS = (0x1F77B4, 0x2CA02C, 0x17BECF, 0x9467BD, 0x3F51B5, 0x00897B)
TARGET_COLORS = (0xD62728, 0xE377C2, 0xFF7F0E, 0x8C564B, 0xC2185B, 0xBCBD22)
GHOST_COLORS = (0x00B8D4, 0xAA00FF, 0x64DD17)
FRUSTUM_COLOR = 0x606060
PATH_COLOR = 0x404040

GHOST_ANGLE = 0.35
"""Largest joint displacement of a ghost along a redundant direction, rad (or m)."""

MAX_GHOST_DIRECTIONS = len(GHOST_COLORS)

GHOST_OPACITY = (0.2, 0.1)
"""Opacity of the ghost displaced by +GHOST_ANGLE and of the one by -GHOST_ANGLE: faint,
so the robot shows through them."""

#: Pinocchio geometry files bigger than this (bytes, summed) are drawn from the
#: collision model in standalone pages ("auto"), to keep the page a few MB.
AUTO_MESH_BUDGET = 3_000_000


# --------------------------------------------------------------------- robots
@dataclass
class RobotGeometry:
    """The Pinocchio pieces needed to draw a robot.

    Attributes:
        model: the kinematic ``pinocchio.Model``.
        geometry_model: the ``pinocchio.GeometryModel`` to draw (visual or collision).
        to_pinocchio: maps sparedof's ``q`` (n,) to Pinocchio's configuration
            (identity when the robot has no continuous joints).
        nv: number of joint coordinates.
    """

    model: Any
    geometry_model: Any
    to_pinocchio: Callable[[np.ndarray], np.ndarray]
    nv: int
    _data: Any = field(default=None, repr=False)
    _moving: list[tuple[int, str]] | None = field(default=None, repr=False)

    @classmethod
    def of(cls, robot: Any, geometry: str = "visual") -> RobotGeometry:
        """Geometry of a sparedof ``Robot`` (or anything with ``model``,
        ``visual_model``, ``collision_model`` and ``to_pinocchio``).

        Args:
            robot: the robot, or an existing ``RobotGeometry`` (returned as is).
            geometry: ``"visual"``, ``"collision"`` or ``"auto"`` (visual unless its
                mesh files exceed :data:`AUTO_MESH_BUDGET` bytes).

        Raises:
            ConfigurationError: unknown ``geometry``, or the robot has no such model.
        """
        if isinstance(robot, RobotGeometry):
            return robot
        if geometry not in ("visual", "collision", "auto"):
            raise ConfigurationError(
                f"geometry must be 'visual', 'collision' or 'auto', got {geometry!r}"
            )
        visual = getattr(robot, "visual_model", None)
        collision = getattr(robot, "collision_model", None)
        if geometry == "auto":
            has_collision = collision is not None and len(collision.geometryObjects) > 0
            too_big = visual is None or mesh_bytes(visual) > AUTO_MESH_BUDGET
            geometry = "collision" if has_collision and too_big else "visual"
        gm = visual if geometry == "visual" else collision
        if gm is None:
            raise ConfigurationError(
                f"robot {getattr(robot, 'name', robot)!r} has no {geometry} model"
            )
        model = robot.model
        to_pin = getattr(robot, "to_pinocchio", None)
        if to_pin is None:

            def to_pin(q: np.ndarray) -> np.ndarray:
                return np.asarray(q, dtype=float)

        return cls(model, gm, to_pin, int(model.nv))

    def moving_joints(self) -> list[int]:
        """Pinocchio ids of the joints that carry geometry (0, the world, excluded)."""
        return sorted({int(o.parentJoint) for o in self.geometry_model.geometryObjects} - {0})

    def joint_placements(self, q: np.ndarray) -> list[tuple[str, np.ndarray]]:
        """World placement of each joint that carries geometry, at ``q``.

        Returns:
            (joint name, 4x4 homogeneous matrix) per joint of :meth:`moving_joints`.
        """
        import pinocchio as pin

        if self._data is None:
            self._data = self.model.createData()
            self._moving = [(j, str(self.model.names[j])) for j in self.moving_joints()]
        q_pin = self.to_pinocchio(np.asarray(q, dtype=float))
        pin.forwardKinematics(self.model, self._data, q_pin)
        oMi = self._data.oMi
        return [(name, oMi[j].homogeneous) for j, name in self._moving or ()]

    def object_offsets(self) -> list[tuple[str, str, np.ndarray]]:
        """Each geometry object's fixed placement in its joint's frame, scale folded in.

        Returns:
            (object name, joint name, 4x4 matrix) per geometry object.
        """
        out = []
        for obj in self.geometry_model.geometryObjects:
            T = obj.placement.homogeneous.copy()
            T[:3, :3] = T[:3, :3] @ np.diag(np.asarray(obj.meshScale, dtype=float))
            out.append((obj.name, self.model.names[int(obj.parentJoint)], T))
        return out


def mesh_bytes(geometry_model: Any) -> int:
    """Total size of the mesh files a geometry model refers to, bytes (each file once)."""
    import os

    seen: set[str] = set()
    total = 0
    for obj in geometry_model.geometryObjects:
        path = getattr(obj, "meshPath", "")
        if path and path not in seen and os.path.isfile(path):
            seen.add(path)
            total += os.path.getsize(path)
    return total


def draw_robot(
    vis: Any,
    robot: RobotGeometry,
    path: str = ROBOT_PATH,
    color: Sequence[float] | None = None,
    opacity: float = 1.0,
    moving_only: bool = False,
) -> None:
    """Load the robot's geometry under ``path`` (meshes from their files, primitives built).

    Each object sits at ``<path>/<joint>/<object>`` with its fixed offset in the
    joint's frame, so that moving the robot (and animating it) only moves one node
    per joint: see :func:`place_robot`.

    Args:
        vis: a meshcat ``Visualizer``.
        robot: what to draw.
        path: scene path of the robot's group.
        color: RGB(A) in [0, 1] to force on every object (None: the URDF's colours).
        opacity: in (0, 1]; below 1 draws a translucent ghost.
        moving_only: skip the objects fixed to the world (a ghost's base would only
            tint the robot's).
    """
    import warnings

    import pinocchio as pin
    from pinocchio.visualize import MeshcatVisualizer

    gm = robot.geometry_model
    if color is not None or opacity < 1.0:
        # Pinocchio reads colour and transparency from each object's meshColor;
        # recolour a copy so the robot's own model stays untouched.
        gm = gm.copy()
        for obj in gm.geometryObjects:
            rgba = np.array(obj.meshColor if color is None else [*color[:3], 1.0], dtype=float)
            rgba[3] = opacity
            obj.meshColor = rgba
            obj.overrideMaterial = True
    viz = MeshcatVisualizer(robot.model, None, gm)
    viz.viewer = vis
    viz.viewerRootNodeName = path
    offsets = {name: (joint, T) for name, joint, T in robot.object_offsets()}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # "unsupported geometry" warnings become gaps
        for obj in gm.geometryObjects:
            if moving_only and int(obj.parentJoint) == 0:
                continue
            joint, T = offsets[obj.name]
            viz.viewerVisualGroupName = f"{path}/{joint}"
            viz.loadViewerGeometryObject(obj, pin.GeometryType.VISUAL)
            vis[f"{path}/{joint}/{obj.name}"].set_transform(T)


def place_robot(target: Any, robot: RobotGeometry, q: np.ndarray, path: str = ROBOT_PATH) -> None:
    """Move the robot drawn under ``path`` to ``q``.

    Args:
        target: a ``Visualizer``, or a frame of an animation (anything whose
            ``target[path].set_transform(T)`` records a pose).
        robot: what is drawn under ``path``.
        q: (n,) joint positions, rad | m.
        path: scene path given to :func:`draw_robot`.
    """
    for joint, T in robot.joint_placements(q):
        target[f"{path}/{joint}"].set_transform(T)


def ghost_configurations(
    q: np.ndarray, directions: np.ndarray | None, angle: float = GHOST_ANGLE
) -> list[tuple[int, str, np.ndarray]]:
    """The configurations the ghosts show: q ± angle · n_d / max|n_d| per direction d.

    Args:
        q: (n,) joint positions, rad | m.
        directions: (n, k) redundant joint-space directions, or None (k = 0).
        angle: largest joint displacement of a ghost, rad | m.

    Returns:
        (d, "+" or "-", q_ghost) for the first :data:`MAX_GHOST_DIRECTIONS` directions.
    """
    if directions is None:
        return []
    N = np.asarray(directions, dtype=float)
    out = []
    for d in range(min(N.shape[1], MAX_GHOST_DIRECTIONS)):
        n = N[:, d]
        scale = float(np.max(np.abs(n)))
        if scale == 0.0:
            continue
        step = angle * n / scale
        out.append((d, "+", q + step))
        out.append((d, "-", q - step))
    return out


def ghost_path(d: int, sign: str) -> str:
    """Scene path of the ghost along direction ``d`` with displacement ``sign``."""
    return f"{GHOST_PATH}/{d}{'p' if sign == '+' else 'm'}"


def draw_ghosts(vis: Any, robot: RobotGeometry) -> list[str]:
    """Load the ghost robots (hidden until a direction is detected). Returns their paths."""
    paths = []
    for d in range(MAX_GHOST_DIRECTIONS):
        rgb = [((GHOST_COLORS[d] >> s) & 0xFF) / 255 for s in (16, 8, 0)]
        for sign in "+-":
            p = ghost_path(d, sign)
            opacity = GHOST_OPACITY[0] if sign == "+" else GHOST_OPACITY[1]
            draw_robot(vis, robot, p, color=rgb, opacity=opacity, moving_only=True)
            vis[p].set_property("visible", False)
            paths.append(p)
    return paths


# -------------------------------------------------------------------- cameras
def _camera_parameters(camera: Any) -> tuple[float, float, float, float, int, int, str]:
    try:
        return (
            float(camera.fx),
            float(camera.fy),
            float(camera.cx),
            float(camera.cy),
            int(camera.width),
            int(camera.height),
            str(getattr(camera, "name", "camera")),
        )
    except AttributeError as exc:
        raise ConfigurationError(
            f"a camera needs fx, fy, cx, cy, width, height (a PinholeCamera); got {camera!r}"
        ) from exc


def camera_pose(camera: Any, q: np.ndarray | None = None) -> np.ndarray:
    """World pose of a camera as a 4x4 matrix (OpenCV axes: z forward, y down)."""
    pose = camera.pose(q) if q is not None else camera.pose()
    T = getattr(pose, "homogeneous", pose)
    return np.array(T, dtype=float)


def is_fixed(camera: Any) -> bool:
    """True for a camera fixed in the world (its pose needs no configuration)."""
    return not bool(getattr(camera, "is_attached", False))


def frustum_segments(camera: Any, depth: float = 0.25) -> np.ndarray:
    """The frustum's line segments in the camera frame, m.

    Returns:
        (3, 16) array: 8 segments (4 from the optical centre to the image corners at
        ``depth``, 4 around the image rectangle), two points each.
    """
    fx, fy, cx, cy, w, h, _ = _camera_parameters(camera)
    corners = [
        np.array([(u - cx) / fx * depth, (v - cy) / fy * depth, depth])
        for u, v in ((0, 0), (w, 0), (w, h), (0, h))
    ]
    pts = []
    for i, c in enumerate(corners):
        pts += [np.zeros(3), c]
        pts += [c, corners[(i + 1) % 4]]
    # a small tick above the top edge marks the image's "up" (-v)
    top = (corners[0] + corners[1]) / 2
    pts += [top, top + np.array([0.0, -0.15 * depth, 0.0])]
    return np.array(pts).T


class _Plane:
    """A flat rectangle in its x-y plane (three.js PlaneGeometry), for text labels."""

    def __new__(cls, width: float, height: float) -> Any:
        import meshcat.geometry as mg

        class Plane(mg.Geometry):
            def lower(self, object_data: Any) -> dict[str, Any]:
                return {
                    "uuid": self.uuid,
                    "type": "PlaneGeometry",
                    "width": width,
                    "height": height,
                    "widthSegments": 1,
                    "heightSegments": 1,
                }

        return Plane()


def draw_label(vis: Any, path: str, text: str, size: float = 0.16) -> None:
    """A text label (a square of ``size`` m, facing +x with z up) at ``path``."""
    import meshcat.geometry as mg

    texture = mg.GenericTexture(
        {"type": "_text", "text": text, "font_size": 64, "font_face": "sans-serif"}
    )
    material = mg.MeshBasicMaterial(map=texture, transparent=True, side=2)
    vis[path].set_object(_Plane(size, size), material)


def _label_transform(position: np.ndarray, facing: np.ndarray) -> np.ndarray:
    """Pose of a label at ``position`` whose face looks along ``facing`` (world), z up."""
    z = np.array([facing[0], facing[1], 0.0])
    z = z / np.linalg.norm(z) if np.linalg.norm(z) > 1e-9 else np.array([1.0, 0.0, 0.0])
    y = np.array([0.0, 0.0, 1.0])
    x = np.cross(y, z)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, y, z, position
    return T


def draw_cameras(
    vis: Any, cameras: Sequence[Any], view_from: np.ndarray | None = None, depth: float = 0.25
) -> list[str]:
    """Draw each camera's frustum and name. Returns the camera paths.

    Cameras attached to the robot are drawn at their pose for q = None if that
    works, else at identity; :func:`place_cameras` moves them.

    Args:
        vis: a meshcat ``Visualizer``.
        cameras: ``PinholeCamera`` s (fx, fy, cx, cy, width, height, name, pose()).
        view_from: world point the labels turn to face (default: +x far away).
        depth: length of the drawn frustum, m.
    """
    import meshcat.geometry as mg

    paths = []
    for i, cam in enumerate(cameras):
        name = _camera_parameters(cam)[6] or f"camera{i}"
        p = f"{CAMERA_PATH}/{name}"
        segs = frustum_segments(cam, depth).astype(np.float32)
        vis[f"{p}/frustum"].set_object(
            mg.LineSegments(
                mg.PointsGeometry(segs), mg.LineBasicMaterial(color=FRUSTUM_COLOR, linewidth=2)
            )
        )
        vis[f"{p}/centre"].set_object(mg.Sphere(0.012), mg.MeshPhongMaterial(color=FRUSTUM_COLOR))
        draw_label(vis, f"{p}/label", name)
        try:
            T = camera_pose(cam)
        except Exception:  # attached camera: needs q, placed later
            T = np.eye(4)
        _set_camera_pose(vis, p, T, view_from)
        paths.append(p)
    return paths


def _set_camera_pose(target: Any, p: str, T: np.ndarray, view_from: np.ndarray | None) -> None:
    target[f"{p}/frustum"].set_transform(T)
    target[f"{p}/centre"].set_transform(T)
    eye = T[:3, 3]
    facing = (view_from - eye) if view_from is not None else np.array([1.0, 0.0, 0.0])
    target[f"{p}/label"].set_transform(_label_transform(eye + np.array([0, 0, 0.1]), facing))


def place_cameras(
    target: Any, cameras: Sequence[Any], q: np.ndarray, view_from: np.ndarray | None = None
) -> None:
    """Move cameras attached to the robot to their pose at ``q`` (fixed ones are skipped)."""
    for i, cam in enumerate(cameras):
        if not getattr(cam, "is_attached", False):
            continue
        name = _camera_parameters(cam)[6] or f"camera{i}"
        _set_camera_pose(target, f"{CAMERA_PATH}/{name}", camera_pose(cam, q), view_from)


# --------------------------------------------------------- points and a path
def draw_points(
    vis: Any, count: int, kind: str, radius: float = 0.012, prefix: str | None = None
) -> list[str]:
    """Draw ``count`` spheres for feature points (``kind="features"``) or targets.

    Targets are a little larger and translucent, so a feature sitting on its
    target still shows. Returns the sphere paths (``<prefix>/p<i>``; ``prefix``
    defaults to ``kind``).
    """
    import meshcat.geometry as mg

    if kind not in (FEATURE_PATH, TARGET_PATH):
        raise ConfigurationError(f"kind must be {FEATURE_PATH!r} or {TARGET_PATH!r}, got {kind!r}")
    colors = FEATURE_COLORS if kind == FEATURE_PATH else TARGET_COLORS
    prefix = kind if prefix is None else prefix
    paths = []
    for i in range(count):
        p = f"{prefix}/p{i}"
        if kind == FEATURE_PATH:
            material = mg.MeshPhongMaterial(color=colors[i % len(colors)])
            geom = mg.Sphere(radius)
        else:
            material = mg.MeshPhongMaterial(color=colors[i % len(colors)], opacity=0.6)
            geom = mg.Sphere(1.4 * radius)
        vis[p].set_object(geom, material)
        paths.append(p)
    return paths


def as_points(name: str, points: Any, count: int | None = None) -> np.ndarray:
    """Validate an array of 3-D points: (P, 3), finite, P == count if given."""
    a = np.asarray(points, dtype=float)
    if a.ndim == 1 and a.size == 3:
        a = a.reshape(1, 3)
    if a.ndim != 2 or a.shape[1] != 3 or (count is not None and a.shape[0] != count):
        raise ShapeError(name, f"({'P' if count is None else count}, 3)", a.shape)
    check_finite(name, a)
    return a


def place_points(target: Any, points: np.ndarray, prefix: str) -> None:
    """Move the spheres drawn under ``prefix`` to ``points`` (P, 3), m."""
    for i, p in enumerate(points):
        T = np.eye(4)
        T[:3, 3] = p
        target[f"{prefix}/p{i}"].set_transform(T)


def draw_path(vis: Any, path_points: Any) -> None:
    """The target trajectory as a line through ``path_points`` (N, 3), m."""
    import meshcat.geometry as mg

    pts = as_points("path", path_points)
    vis[LINE_PATH].set_object(
        mg.Line(
            mg.PointsGeometry(pts.T.astype(np.float32)),
            mg.LineBasicMaterial(color=PATH_COLOR, linewidth=2),
        )
    )


# ---------------------------------------------------------------- the viewer
def draw_floor(
    vis: Any, centre: Sequence[float] = (0.0, 0.0), size: float = 2.0, step: float = 0.1
) -> None:
    """A grid of lines on z = 0, ``size`` m wide around ``centre`` (x, y), every ``step`` m."""
    import meshcat.geometry as mg

    n = round(size / step)
    ticks = np.linspace(-size / 2, size / 2, n + 1)
    cx, cy = float(centre[0]), float(centre[1])
    pts = []
    for t in ticks:
        pts += [(cx + t, cy - size / 2, 0.0), (cx + t, cy + size / 2, 0.0)]
        pts += [(cx - size / 2, cy + t, 0.0), (cx + size / 2, cy + t, 0.0)]
    vis["floor"].set_object(
        mg.LineSegments(
            mg.PointsGeometry(np.array(pts, dtype=np.float32).T),
            mg.LineBasicMaterial(color=0x9E9E9E),
        )
    )


VIEW_FOV = 40.0
"""Vertical field of view of meshcat's camera in sparedof's scenes, deg."""


def set_view(
    vis: Any, eye: Iterable[float], target: Iterable[float], fov: float = VIEW_FOV
) -> None:
    """Point meshcat's camera from ``eye`` at ``target`` (world, m); vertical ``fov`` in deg."""
    import meshcat.geometry as mg
    import meshcat.transformations as tf

    eye_a = np.asarray(list(eye), dtype=float)
    target_a = np.asarray(list(target), dtype=float)
    # meshcat's orbit controls always look at the world origin, so the scene (and
    # the floor grid and axes with it) is shifted to put ``target`` there. The
    # camera's "rotated" parent is y-up (three.js): a world offset (x, y, z) is
    # (x, z, -y) in it.
    d = eye_a - target_a
    vis["/meshcat"].set_transform(tf.translation_matrix(-target_a))
    for node in ("/Grid", "/Axes"):  # they stay at the origin: sparedof draws its own floor
        vis[node].set_property("visible", False)
    vis["/Cameras/default"].set_transform(np.eye(4))
    vis["/Cameras/default/rotated/<object>"].set_object(
        mg.PerspectiveCamera(fov=fov, aspect=1.0, near=0.01, far=100.0)
    )
    vis["/Cameras/default/rotated/<object>"].set_property("position", [d[0], d[2], -d[1]])


def style(vis: Any, eye: np.ndarray, target: np.ndarray) -> None:
    """Light background, sparedof's floor grid, and the view from ``eye`` at ``target``."""
    vis["/Background"].set_property("top_color", [0.97, 0.97, 0.98])
    vis["/Background"].set_property("bottom_color", [0.80, 0.83, 0.88])
    draw_floor(vis, centre=(float(target[0]), float(target[1])))
    set_view(vis, eye, target)


def default_view(
    points: np.ndarray, avoid: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """An (eye, target) pair that frames ``points`` (M, 3) from above, front-left if clear.

    Args:
        points: what the view must hold (joint origins, path points), m.
        avoid: (A, 3) points that must not stand between the eye and the centre (the
            cameras' frustums would hide the robot), m. The view turns about the
            vertical, by 45° steps, to the azimuth that keeps them farthest from the
            line of sight; the front-left view is kept when they are 35° or more off it.
    """
    # joint origins and path points: pad for the links' and meshes' thickness
    lo, hi = points.min(axis=0) - 0.12, points.max(axis=0) + 0.12
    centre = (lo + hi) / 2
    radius = max(float(np.linalg.norm(hi - lo)) / 2, 0.3)
    base = np.arctan2(-1.0, 0.9)  # the front-left azimuth

    def direction(azimuth: float) -> np.ndarray:
        d = np.array([np.cos(azimuth), np.sin(azimuth), 0.5 / np.hypot(0.9, 1.0)])
        return d / np.linalg.norm(d)

    best = direction(base)
    if avoid is not None and len(avoid):
        rel = np.asarray(avoid, dtype=float).reshape(-1, 3) - centre
        rel = rel[np.linalg.norm(rel, axis=1) > 1e-9]
        rel /= np.linalg.norm(rel, axis=1, keepdims=True)

        def clearance(d: np.ndarray) -> float:  # smallest angle to an avoided point, deg
            return float(np.degrees(np.arccos(np.clip(rel @ d, -1.0, 1.0))).min())

        if len(rel) and clearance(best) < 35.0:
            options = [direction(base + k * np.pi / 4) for k in range(8)]
            best = max(options, key=clearance)
    return centre + 3.0 * radius * best, centre


# ------------------------------------------------------- recording, offline
class SceneRecorder:
    """A meshcat "window" that keeps the scene in memory instead of talking to a server.

    Give it to ``meshcat.Visualizer(window=SceneRecorder())``; ``static_html()``
    then returns a standalone page (the meshcat viewer's JavaScript inlined, each
    command embedded as base64 msgpack), with no server, socket or port.
    Commands are kept per path as meshcat's server keeps them (the last object,
    its properties, the last transform), and the animation is written last so
    every object it drives exists when it loads.
    """

    web_url = "(in memory: no server)"

    def __init__(self) -> None:
        self._nodes: dict[str, dict[str, Any]] = {}
        self._animation: bytes | None = None

    def _node(self, path: str) -> dict[str, Any]:
        return self._nodes.setdefault(path, {"object": None, "properties": [], "transform": None})

    def send(self, command: Any) -> None:
        """Store one meshcat command (anything with ``lower()``)."""
        import umsgpack

        data = command.lower()
        blob = umsgpack.packb(data)
        kind = data["type"]
        path = "/".join(p for p in str(data.get("path", "")).split("/") if p)
        if kind == "set_animation":
            self._animation = blob
        elif kind == "set_object":
            node = self._node(path)
            node["object"], node["properties"] = blob, []
        elif kind == "set_transform":
            self._node(path)["transform"] = blob
        elif kind == "set_property":
            self._node(path)["properties"].append(blob)
        elif kind == "delete":
            for p in [p for p in self._nodes if p == path or p.startswith(path + "/") or not path]:
                del self._nodes[p]

    def commands(self) -> list[bytes]:
        """The stored commands as msgpack blobs, in the order a page replays them."""
        out: list[bytes] = []
        for path in sorted(self._nodes, key=lambda p: (p.count("/"), p)):
            node = self._nodes[path]
            if node["object"] is not None:
                out.append(node["object"])
            out.extend(node["properties"])
            if node["transform"] is not None:
                out.append(node["transform"])
        if self._animation is not None:
            out.append(self._animation)
        return out

    def get_scene(self) -> str:
        """The standalone HTML page of the stored scene (meshcat's viewer inlined)."""
        return standalone_html(self.commands())

    def request_web_url(self) -> str:
        return self.web_url


OFFLINE_CSP = (
    "default-src 'none'; script-src 'unsafe-inline' 'unsafe-eval'; "
    "style-src 'unsafe-inline'; img-src data: blob:; media-src data: blob:; "
    "connect-src data: blob:; worker-src blob:; font-src data:"
)
"""The standalone page's Content-Security-Policy: the browser refuses any request
to a network address, so the page provably plays offline."""


def standalone_html(
    commands: Sequence[bytes],
    title: str = "sparedof",
    data: dict[str, Any] | None = None,
    script: str = "",
    overlay: str = "",
    style: str = "",
) -> str:
    """A page that replays meshcat ``commands`` offline (meshcat's viewer JS inlined).

    Each command is decoded from an inline base64 string (no ``fetch`` of data
    URLs, nothing requested from anywhere).

    Args:
        commands: msgpack blobs of meshcat commands, in replay order.
        title: the page title.
        data: JSON-serialisable blocks to embed, by element id, as
            ``<script type="application/json" id="...">``.
        script: more JavaScript to run once the scene is loaded (``viewer`` is defined).
        overlay: HTML drawn over the 3-D view (a legend, a picture), trusted.
        style: more CSS for the page, trusted.
    """
    import base64
    import html
    import json
    import os

    import meshcat

    js_path = os.path.join(os.path.dirname(meshcat.__file__), "viewer", "dist", "main.min.js")
    with open(js_path, encoding="utf-8") as fh:
        viewer_js = fh.read().replace("</script", "<\\/script")
    payload = ",\n".join('"' + base64.b64encode(c).decode("ascii") + '"' for c in commands)
    blocks = "".join(
        f'<script type="application/json" id="{html.escape(key)}">'
        + json.dumps(value, separators=(",", ":")).replace("</", "<\\/")
        + "</script>\n"
        for key, value in (data or {}).items()
    )
    return (
        '<!DOCTYPE html>\n<html>\n<head><meta charset="utf-8">\n'
        f'<meta http-equiv="Content-Security-Policy" content="{OFFLINE_CSP}">\n'
        f"<title>{html.escape(title)}</title>\n"
        "<style>body{margin:0}#meshcat-pane{width:100vw;height:100vh;overflow:hidden}"
        f"{style}</style>"
        '\n</head>\n<body>\n<div id="meshcat-pane"></div>\n'
        f"{overlay}{blocks}"
        f"<script>\n{viewer_js}\n</script>\n"
        '<script>\nvar viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));\n'
        f"var sparedofCommands = [\n{payload}\n];\n"
        "for (const b64 of sparedofCommands) {\n"
        "  const raw = atob(b64); const bytes = new Uint8Array(raw.length);\n"
        "  for (let i = 0; i < raw.length; i++) bytes[i] = raw.charCodeAt(i);\n"
        "  viewer.handle_command_bytearray(bytes);\n}\n"
        f"{script}\n"
        "document.title = document.title + ' (loaded)';\n"
        "</script>\n</body>\n</html>\n"
    )
