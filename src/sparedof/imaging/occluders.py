"""The robot's links as occluders: convex outlines in a camera image, from the URDF geometry.

Each geometry object of the robot's visual (or collision) model becomes a set of
points in its own frame whose projected convex hull is its outline:

- box: its 8 corners (exact);
- cylinder: two rings of ``RING`` points; capsule: the same rings plus the caps;
  sphere: ``RING``-point great circles (exact to within 1 − cos(π/RING) of r);
- mesh: its support points, the vertex farthest along each of 26 fixed directions
  (cube faces, edges and corners): the hull of those lies inside the mesh's true
  outline, within a few % of its size. Meshes are read through Pinocchio (scale folded in).

Ordering is by the camera depth of each object's centre (a painter's algorithm):
good enough for links that do not interpenetrate much. A point attached to a joint
is never hidden by that joint's own geometry (a marker sits on its link's surface).
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

from sparedof.errors import ConfigurationError

__all__ = ["Outline", "RobotOccluders"]

RING = 16


class Outline(NamedTuple):
    """One occluder in one image.

    Attributes:
        polygon: (k, 2) convex outline, px (the hull of the projected points).
        depth: camera depth of the object's centre, m.
        joint: Pinocchio id of the joint that carries the object.
    """

    polygon: np.ndarray
    depth: float
    joint: int


def _ring(radius: float, z: float) -> np.ndarray:
    a = np.linspace(0.0, 2.0 * np.pi, RING, endpoint=False)
    return np.column_stack([radius * np.cos(a), radius * np.sin(a), np.full(RING, z)])


def _directions() -> np.ndarray:
    grid = np.array([(i, j, k) for i in (-1, 0, 1) for j in (-1, 0, 1) for k in (-1, 0, 1)])
    grid = grid[np.any(grid != 0, axis=1)].astype(float)
    return grid / np.linalg.norm(grid, axis=1, keepdims=True)


def _sphere(r: float) -> np.ndarray:
    a = np.linspace(0.0, 2.0 * np.pi, RING, endpoint=False)
    c, s, z = r * np.cos(a), r * np.sin(a), np.zeros(RING)
    return np.vstack([np.column_stack(p) for p in ((c, s, z), (c, z, s), (z, c, s))])


def shape_points(geometry: Any, scale: np.ndarray) -> np.ndarray | None:
    """(k, 3) points of a geometry in its frame whose convex hull is the shape, m;
    None for a kind it cannot outline (a plane, a height field)."""
    kind = type(geometry).__name__
    if kind == "Box":
        h = np.asarray(geometry.halfSide, dtype=float)
        corners = np.array([(i, j, k) for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)])
        return corners * h
    if kind in ("Cylinder", "Capsule", "Cone"):
        r, hl = float(geometry.radius), float(geometry.halfLength)
        top = np.array([[0.0, 0.0, hl]]) if kind == "Cone" else _ring(r, hl)
        pts = np.vstack([top, _ring(r, -hl)])
        if kind == "Capsule":
            cap = _sphere(r)
            pts = np.vstack([pts, cap + np.array([0.0, 0.0, hl]), cap - np.array([0.0, 0.0, hl])])
        return pts
    if kind == "Sphere":
        return _sphere(float(geometry.radius))
    vertices = getattr(geometry, "vertices", None)
    if callable(vertices):
        v = np.asarray(vertices(), dtype=float) * scale
        if len(v) == 0:
            return None
        return v[np.unique(np.argmax(v @ _directions().T, axis=0))]
    return None


class RobotOccluders:
    """The outlines of a robot's links in a camera image at a configuration.

    Args:
        robot: a ``sparedof.Robot`` (its ``model``, ``visual_model`` /
            ``collision_model`` and ``to_pinocchio``).
        geometry: ``"visual"`` or ``"collision"``.

    Raises:
        ConfigurationError: an unknown ``geometry``, or the robot has no such model.
    """

    def __init__(self, robot: Any, geometry: str = "visual") -> None:
        import pinocchio as pin

        if geometry not in ("visual", "collision"):
            raise ConfigurationError(f"geometry must be 'visual' or 'collision', got {geometry!r}")
        gm = getattr(robot, f"{geometry}_model", None)
        if gm is None:
            raise ConfigurationError(f"robot {robot.name!r} has no {geometry} model")
        self.robot = robot
        self._pin = pin
        self._model = robot.model
        self._data = robot.model.createData()
        self._objects: list[tuple[int, np.ndarray, np.ndarray, np.ndarray]] = []
        for obj in gm.geometryObjects:
            pts = shape_points(obj.geometry, np.asarray(obj.meshScale, dtype=float))
            if pts is None:
                continue
            T = obj.placement.homogeneous
            local = pts @ T[:3, :3].T + T[:3, 3]  # in the joint's frame
            self._objects.append((int(obj.parentJoint), local, local.mean(axis=0), T))

    def world_points(self, q: np.ndarray) -> list[tuple[int, np.ndarray, np.ndarray]]:
        """Per object: (joint id, its outline points (k, 3), its centre (3,)) in the world, m."""
        pin = self._pin
        pin.forwardKinematics(self._model, self._data, self.robot.to_pinocchio(q))
        out = []
        for j, local, centre, _ in self._objects:
            M = self._data.oMi[j]
            R, t = M.rotation, M.translation
            out.append((j, local @ R.T + t, R @ centre + t))
        return out

    def outlines(self, camera: Any, q: np.ndarray) -> list[Outline]:
        """The objects' outlines in ``camera``'s image at ``q`` (objects partly behind the
        camera are left out), px."""
        return self.outlines_of(camera, q, self.world_points(q))

    def outlines_of(
        self, camera: Any, q: np.ndarray, world: list[tuple[int, np.ndarray, np.ndarray]]
    ) -> list[Outline]:
        """:meth:`outlines` from :meth:`world_points` already computed (one forward
        kinematics for several cameras)."""
        import cv2

        if not world:
            return []
        cam_q = q if camera.robot is not None else None
        stacked = np.vstack([np.vstack([pts, centre]) for _, pts, centre in world])
        uv, depth, front, _ = camera.project_many(stacked, cam_q)
        out = []
        start = 0
        for j, pts, _ in world:
            end = start + len(pts) + 1
            if front[start:end].all():
                hull = cv2.convexHull(uv[start : end - 1].astype(np.float32)).reshape(-1, 2)
                out.append(Outline(hull.astype(float), float(depth[end - 1]), j))
            start = end
        return out
