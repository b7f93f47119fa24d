"""Image features of points on a robot, seen by cameras, and their true Jacobian.

The feature vector is ordered **camera-major, then point, then (u, v)**:
``x = [c0p0u, c0p0v, c0p1u, c0p1v, c1p0u, ...]`` (px). Its true Jacobian
``dx/dq`` (px/rad) is composed from each camera's interaction matrix and
Pinocchio's point Jacobians; for a camera carried by the robot it includes the
camera's own motion. This is ground truth: simulated sensors, model-based tasks
and tests use it; the adaptive controller never does.

:func:`paper_rig` builds Hosoda & Asada's experiment: arm4dof, two cameras, the
two crossbar points, the start configuration and the moving target.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from sparedof.camera import MIN_DEPTH, PinholeCamera, StereoRig, _FixedProjector
from sparedof.checks import readonly
from sparedof.errors import ConfigurationError, NotVisibleError, ShapeError, check_finite
from sparedof.robot import Robot
from sparedof.subspace import null_space
from sparedof.trajectories import Circle, Path

__all__ = ["FramePoints", "ImageFeatures", "ImageTarget", "PaperRig", "paper_rig"]


class FramePoints:
    """Points rigidly attached to robot frames.

    ``FramePoints(robot, "crossbar", offsets=[[0, .05, 0], [0, -.05, 0]])``: two
    points on one frame. ``FramePoints(robot, ["point1", "point2"])``: the origins
    of two frames. ``FramePoints(robot, ["a", "b"], offsets=[oa, ob])``: one offset
    per frame.

    Args:
        robot: the robot.
        frames: one frame name, or one per point.
        offsets: (P, 3) (or (3,) for one point) in the frames' coordinates, m;
            default: the frame origins.

    Raises:
        FrameNotFound: an unknown frame (lists the valid ones).
        ShapeError: offsets of the wrong shape, or not one per frame.
    """

    def __init__(self, robot: Robot, frames: str | Sequence[str], offsets: Any = None) -> None:
        names = [frames] if isinstance(frames, str) else list(frames)
        if not names:
            raise ConfigurationError("FramePoints needs at least one frame")
        ids = [robot.frame_id(n) for n in names]
        if offsets is None:
            off = np.zeros((len(names), 3))
        else:
            off = np.array(offsets, dtype=float)
            if off.ndim == 1:
                off = off.reshape(1, -1)
            if off.ndim != 2 or off.shape[1] != 3:
                raise ShapeError("offsets", "(P, 3)", np.shape(offsets))
            check_finite("offsets", off)
            if len(names) == 1:
                names, ids = names * len(off), ids * len(off)
            elif len(off) != len(names):
                raise ShapeError("offsets", f"({len(names)}, 3): one per frame", off.shape)
        readonly(off)
        self.robot = robot
        self.frames: list[str] = names
        self.offsets: np.ndarray = off
        self._ids = ids
        self._zero = [not np.any(o) for o in off]
        self._off_l: list[list[float]] = off.tolist()  # plain floats for the hot path
        self.names: list[str] = (
            list(names)
            if len(set(names)) == len(names) and all(self._zero)
            else [f"{n}{o.round(4).tolist()}" for n, o in zip(names, off, strict=True)]
        )

    def __len__(self) -> int:
        return len(self.frames)

    def positions(self, q: Any) -> np.ndarray:
        """World positions (P, 3) at ``q``, m."""
        return self._positions(self.robot.check_q(q))

    def _positions(self, q: np.ndarray) -> np.ndarray:
        return np.array(self._point_rows(q))

    def _point_rows(self, q: np.ndarray) -> list[list[float]]:
        """World positions at a checked ``q`` as [x, y, z] lists, m: one forward
        kinematics and one placement per distinct frame, then plain floats
        (a few points: cheaper than numpy's per-call overhead)."""
        out = []
        for H, o, zero in zip(
            self.robot._frame_rows(q, self._ids), self._off_l, self._zero, strict=True
        ):
            r0, r1, r2 = H[0], H[1], H[2]
            if zero:
                out.append([r0[3], r1[3], r2[3]])
                continue
            ox, oy, oz = o
            out.append(
                [
                    r0[3] + (r0[0] * ox + r0[1] * oy + r0[2] * oz),
                    r1[3] + (r1[0] * ox + r1[1] * oy + r1[2] * oz),
                    r2[3] + (r2[0] * ox + r2[1] * oy + r2[2] * oz),
                ]
            )
        return out

    def jacobians(self, q: Any) -> np.ndarray:
        """Point Jacobians (P, 3, nv) at ``q``, m/rad."""
        return self._jacobians(self.robot.check_q(q))

    def _jacobians(self, q: np.ndarray) -> np.ndarray:
        out = np.empty((len(self.frames), 3, self.robot.nv))
        for i, fid in enumerate(self._ids):
            out[i] = self.robot._point_jacobian(q, fid, None if self._zero[i] else self.offsets[i])
        return out

    def __repr__(self) -> str:
        return f"FramePoints({self.robot.name!r}, {self.names})"


def _check_cameras(cameras: Any) -> list[PinholeCamera]:
    cams = [cameras] if isinstance(cameras, PinholeCamera) else list(cameras)
    if not cams:
        raise ConfigurationError("at least one camera is needed")
    for c in cams:
        if not isinstance(c, PinholeCamera):
            raise ConfigurationError(f"cameras must be PinholeCamera objects, got {c!r}")
    return cams


class ImageFeatures:
    """The pixels of ``points`` in each of ``cameras``: x(q) and its true Jacobian.

    Args:
        cameras: a camera or a sequence of them (fixed, or attached to the same robot).
        points: the :class:`FramePoints` they look at.

    Attributes:
        size: m = 2 · cameras · points.
        labels: one name per entry of x, e.g. ``"cam1/point1/u"``.
    """

    def __init__(self, cameras: PinholeCamera | Sequence[PinholeCamera], points: FramePoints):
        cams = _check_cameras(cameras)
        if not isinstance(points, FramePoints):
            raise ConfigurationError(f"points must be FramePoints, got {type(points).__name__}")
        for c in cams:
            if c.robot is not None and c.robot is not points.robot:
                raise ConfigurationError(
                    f"camera {c.name!r} rides on robot {c.robot.name!r}, but the points are "
                    f"on another Robot object ({points.robot.name!r}): use the same one"
                )
        self.cameras: tuple[PinholeCamera, ...] = tuple(cams)
        self.points = points
        self.robot = points.robot
        self.size = 2 * len(cams) * len(points)
        self.labels = [f"{c.name}/{p}/{a}" for c in cams for p in points.names for a in ("u", "v")]
        # fixed cameras (the usual rig): one affine map each, built once
        fixed = all(c.robot is None for c in cams)
        self._projector = _FixedProjector(cams) if fixed else None

    @property
    def n(self) -> int:
        """Number of joint coordinates (the Jacobian's columns)."""
        return self.robot.nv

    def points_world(self, q: Any) -> np.ndarray:
        """World positions (P, 3) of the points at ``q``, m."""
        return self.points.positions(q)

    def _camera_frame(self, cam: PinholeCamera, q: np.ndarray, P: np.ndarray):
        R, t = cam._pose_at(q)
        return R, t, (P - t) @ R  # rows: R^T (p - t)

    def value(self, q: Any) -> np.ndarray:
        """The feature vector x(q) (m,), px, camera-major, then point, then (u, v).

        Raises:
            NotVisibleError: a point is behind a camera.
        """
        qv = self.robot.check_q(q)
        if self._projector is not None:
            rows = self.points._point_rows(qv)
            out = self._projector.pixels(rows)
            if out is not None:
                return out
            P = np.array(rows)  # a point is behind a camera: the loop below names it
        else:
            P = self.points._positions(qv)
        x = np.empty(self.size)
        k = 0
        for cam in self.cameras:
            _, _, pc = self._camera_frame(cam, qv, P)
            for i in range(len(P)):
                z = pc[i, 2]
                if z <= MIN_DEPTH:
                    raise cam._behind(P[i], float(z), f"point {self.points.names[i]!r} at")
                x[k] = cam.fx * pc[i, 0] / z + cam.cx
                x[k + 1] = cam.fy * pc[i, 1] / z + cam.cy
                k += 2
        return x

    def visibility(self, q: Any) -> np.ndarray:
        """(cameras, points) bool: in front of the camera and inside its image."""
        qv = self.robot.check_q(q)
        P = self.points._positions(qv)
        out = np.empty((len(self.cameras), len(P)), dtype=bool)
        for c, cam in enumerate(self.cameras):
            out[c] = cam.project_many(P, qv if cam.robot is not None else None)[3]
        return out

    def jacobian(self, q: Any) -> np.ndarray:
        """The true feature Jacobian dx/dq (m, nv), px/rad (px/m for prismatic joints).

        Raises:
            NotVisibleError: a point is behind a camera.
        """
        qv = self.robot.check_q(q)
        P = self.points._positions(qv)
        Jp = self.points._jacobians(qv)
        J = np.empty((self.size, self.robot.nv))
        k = 0
        for cam in self.cameras:
            R, t, pc = self._camera_frame(cam, qv, P)
            if cam.robot is not None:
                Jc = np.empty((6, self.robot.nv))
                Jc[:3] = self.robot._point_jacobian(qv, cam._fid, cam._tfc)
                Jc[3:] = self.robot._jacobian(qv, cam._fid)[3:]
            for i in range(len(P)):
                if pc[i, 2] <= MIN_DEPTH:
                    raise cam._behind(P[i], float(pc[i, 2]), f"point {self.points.names[i]!r} at")
                L = cam._interaction(pc[i], R)
                if cam.robot is None:
                    J[k : k + 2] = L @ Jp[i]
                else:
                    r = P[i] - t
                    # relative velocity p' - v_c - w x (p - t_c) = J_p - J_c + [r]x J_w
                    rel = Jp[i] - Jc[:3] + _cross_matrix(r) @ Jc[3:]
                    J[k : k + 2] = L @ rel
                k += 2
        return J

    def __repr__(self) -> str:
        cams = [c.name for c in self.cameras]
        return f"ImageFeatures(cameras={cams}, points={self.points.names}, size={self.size})"


def _cross_matrix(r: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]])


class ImageTarget:
    """A moving object's feature points, projected: the desired features x_d(t).

    The object's points start at ``points0_world`` and translate with the path:
    ``points(t) = points0_world + path(t) − path(0)``. This is the task's
    definition (where the object is), independent of the robot.

    Args:
        cameras: fixed cameras (a target seen by a moving camera depends on q).
        points0_world: (P, 3) the points at t = 0, m.
        path: a :class:`~sparedof.trajectories.Path` (or any ``path(t) -> (3,)``).

    Raises:
        ConfigurationError: an attached camera, or a path that is not callable.
    """

    def __init__(
        self,
        cameras: PinholeCamera | Sequence[PinholeCamera],
        points0_world: Any,
        path: Path | Any,
    ) -> None:
        cams = _check_cameras(cameras)
        attached = [c.name for c in cams if c.robot is not None]
        if attached:
            raise ConfigurationError(f"ImageTarget needs fixed cameras; {attached} ride on a robot")
        P0 = np.array(points0_world, dtype=float)
        if P0.ndim != 2 or P0.shape[1] != 3 or len(P0) == 0:
            raise ShapeError("points0_world", "(P, 3)", P0.shape)
        check_finite("points0_world", P0)
        if not callable(path):
            raise ConfigurationError(f"path must be callable, got {type(path).__name__}")
        start = np.array(path(0.0), dtype=float)
        if start.shape != (3,):
            raise ShapeError("path(0)", "(3,)", start.shape)
        readonly(P0)
        self.cameras = tuple(cams)
        self.points0_world = P0
        self.path = path
        self._start = start
        self.size = 2 * len(cams) * len(P0)
        self._projector = _FixedProjector(cams)
        self._prepared = self._projector.prepare(P0)  # M p0 + c, per camera and point
        self._start_l: list[float] = start.tolist()

    def points(self, t: float) -> np.ndarray:
        """The object's points (P, 3) at time ``t`` (s), m."""
        shift = np.asarray(self.path(t), dtype=float) - self._start
        return self.points0_world + shift

    def __call__(self, t: float) -> np.ndarray:
        """Desired features x_d(t) (m,), px, in :class:`ImageFeatures` order.

        Raises:
            NotVisibleError: a target point is behind a camera.
        """
        p = self.path(t)
        if type(p) is not np.ndarray or p.shape != (3,):
            p = np.asarray(p, dtype=float)
        sx, sy, sz = p.tolist()
        x0, y0, z0 = self._start_l
        out = self._projector.pixels_shifted(self._prepared, (sx - x0, sy - y0, sz - z0))
        if out is not None:
            return out
        P = self.points(t)  # a point is behind a camera: the loop below names it
        x = np.empty(self.size)
        k = 0
        for cam in self.cameras:
            pc = (P - cam._t) @ cam._R
            for i in range(len(P)):
                z = pc[i, 2]
                if z <= MIN_DEPTH:
                    raise NotVisibleError(
                        f"target point {i} {P[i].round(6).tolist()} at t = {t} s is behind "
                        f"camera {cam.name!r} (depth {z:.6g} m)"
                    )
                x[k] = cam.fx * pc[i, 0] / z + cam.cx
                x[k + 1] = cam.fy * pc[i, 1] / z + cam.cy
                k += 2
        return x


@dataclass
class PaperRig:
    """Hosoda & Asada's experiment, rebuilt (see robots/arm4dof/README.md).

    Attributes:
        robot: arm4dof.
        cameras: the two fixed cameras (a :class:`StereoRig`).
        points: the two crossbar points (frames ``point1``, ``point2``).
        features: their 8 image features.
        q0: (4,) start configuration, rad.
        path: the tip's target circle (0.1 m diameter, 5 s a turn, 10 turns, y-z plane),
            passing through the start tip position at t = 0.
        target: the moving target's desired features x_d(t).
        dt: the suggested sampling period, s.
    """

    robot: Robot
    cameras: StereoRig
    points: FramePoints
    features: ImageFeatures
    q0: np.ndarray
    path: Circle
    target: ImageTarget
    dt: float

    @property
    def circle(self) -> Circle:
        """Alias of :attr:`path`."""
        return self.path

    def true_null_space(self, q: Any = None, rtol: float = 1e-8) -> np.ndarray:
        """Orthonormal null space (4, k) of the true feature Jacobian at ``q`` (default q0).

        Singular values at or below ``rtol`` times the largest count as zero.
        """
        return null_space(self.features.jacobian(self.q0 if q is None else q), rtol=rtol)


# The paper's set-up, rebuilt: robots/arm4dof/README.md (checked in tests/test_features.py).
PAPER_Q0 = (0.0, -0.918, math.pi / 6, 1.553)
PAPER_CENTER = (0.6, -0.05, 0.55)
PAPER_EYES = ((1.6, 0.10, 0.65), (1.6, -0.20, 0.65))


def paper_rig(dt: float | None = None) -> PaperRig:
    """The paper's rig: arm4dof, two cameras f = 1000 px (640×480), two points, q0, circle.

    Args:
        dt: sampling period, s (default 0.033, video rate).

    Returns:
        A :class:`PaperRig`. At q0 its true 8×4 Jacobian has rank 3 and a null
        space that involves θ₃; every feature is inside both images.
    """
    step = 0.033 if dt is None else float(dt)
    if not (math.isfinite(step) and step > 0):
        raise ConfigurationError(f"dt must be finite and > 0 s, got {dt!r}")
    robot = Robot.load("arm4dof")
    cameras = StereoRig.looking_at(PAPER_CENTER, PAPER_EYES, f=1000.0, width=640, height=480)
    points = FramePoints(robot, ["point1", "point2"])
    features = ImageFeatures(cameras, points)
    q0 = np.array(PAPER_Q0)
    readonly(q0)
    tip0 = robot.frame_position(q0, "tool")
    # the circle runs through the start tip, its centre 0.05 m towards -y
    path = Circle(tip0 - np.array([0.0, 0.05, 0.0]), 0.1, 5.0, 10, normal=(1.0, 0.0, 0.0))
    target = ImageTarget(cameras, points.positions(q0), path)
    return PaperRig(robot, cameras, points, features, q0, path, target, step)
