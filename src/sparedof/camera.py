"""Pinhole cameras: fixed in the world or carried by a robot frame (eye-in-hand).

Camera frame: OpenCV convention, z forward along the optical axis, x right,
y down. Pixels (u, v): u to the right, v down, in px, with the principal point
at (cx, cy); the image covers [0, width] × [0, height].

A point at depth ``<= MIN_DEPTH`` (m) is *behind* the camera: it has no pixel.
:meth:`PinholeCamera.project` flags it (``in_front=False``, ``uv`` NaN) and
every method that needs a value (:meth:`~PinholeCamera.pixel`,
:meth:`~PinholeCamera.interaction_matrix` ...) raises :class:`NotVisibleError`.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from sparedof.checks import as_vector, positive, readonly
from sparedof.errors import (
    ConfigurationError,
    NotVisibleError,
    ShapeError,
    check_finite,
)

if TYPE_CHECKING:
    import pinocchio as pin

    from sparedof.robot import Robot

__all__ = ["MIN_DEPTH", "PinholeCamera", "Projection", "StereoRig"]

MIN_DEPTH = 1e-6
"""Depth (m) at or below which a point counts as behind the camera."""


class Projection(NamedTuple):
    """A point seen by a camera.

    Attributes:
        uv: (2,) pixel, px; NaN when the point is behind the camera.
        depth: the point's z in the camera frame, m (<= MIN_DEPTH: behind).
        in_front: depth > MIN_DEPTH.
        in_image: in front and inside [0, width] × [0, height].
    """

    uv: np.ndarray
    depth: float
    in_front: bool
    in_image: bool


def _pose(name: str, value: Any) -> tuple[np.ndarray, np.ndarray]:
    """(R, t) of a pin.SE3-like object or a 4x4 homogeneous matrix, checked."""
    if hasattr(value, "rotation") and hasattr(value, "translation"):
        R = np.array(value.rotation, dtype=float)
        t = np.array(value.translation, dtype=float).reshape(-1)
    else:
        T = np.array(value, dtype=float)
        if T.shape != (4, 4):
            raise ShapeError(name, "(4, 4) or pin.SE3", T.shape)
        if not np.allclose(T[3], [0.0, 0.0, 0.0, 1.0]):
            raise ConfigurationError(f"{name}: last row must be [0, 0, 0, 1], got {T[3].tolist()}")
        R, t = T[:3, :3].copy(), T[:3, 3].copy()
    if R.shape != (3, 3) or t.shape != (3,):
        raise ShapeError(f"{name} rotation/translation", "(3, 3)/(3,)", (R.shape, t.shape))
    check_finite(name, R)
    check_finite(name, t)
    if not np.allclose(R.T @ R, np.eye(3), atol=1e-8) or np.linalg.det(R) < 0:
        raise ConfigurationError(f"{name}: rotation is not a proper rotation matrix: {R.tolist()}")
    return R, t


def _matrix(R: np.ndarray, t: np.ndarray) -> list[list[float]]:
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = t
    return T.tolist()


def _skew(r: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]])


class PinholeCamera:
    """An ideal pinhole camera (no distortion).

    Args:
        fx, fy: focal lengths, px.
        cx, cy: principal point, px.
        width, height: image size, px.
        world_T_camera: the camera's pose in the world (``pin.SE3`` or 4x4), for a
            fixed camera. Use :meth:`attached` for a camera on a robot.
        name: a label (used in messages, plots and the viewer).

    Raises:
        ConfigurationError: a non-positive focal length or image size, or a pose
            whose rotation is not a rotation.
    """

    def __init__(
        self,
        fx: float,
        fy: float,
        cx: float,
        cy: float,
        width: int,
        height: int,
        world_T_camera: Any = None,
        name: str = "cam1",
    ) -> None:
        values = {"fx": fx, "fy": fy, "cx": cx, "cy": cy, "width": width, "height": height}
        for key, v in values.items():
            if key in ("cx", "cy"):  # anywhere, even outside the image, but finite
                as_vector(f"camera {key} (px)", [v], 1)
            else:
                positive(f"camera {key} (px)", v)
        self.fx, self.fy, self.cx, self.cy = float(fx), float(fy), float(cx), float(cy)
        self.width, self.height = int(width), int(height)
        self.name = str(name)
        if world_T_camera is None:
            R, t = np.eye(3), np.zeros(3)
        else:
            R, t = _pose("world_T_camera", world_T_camera)
        self._R, self._t = R, t  # world_T_camera of a fixed camera
        readonly(self._R)
        readonly(self._t)
        self.robot: Robot | None = None
        self.frame: str | None = None
        self._fid = -1
        self._Rfc = np.eye(3)  # frame_T_camera of an attached camera
        self._tfc = np.zeros(3)

    # ------------------------------------------------------------ constructors

    @classmethod
    def looking_at(
        cls,
        eye: Any,
        target: Any,
        up: Any = (0.0, 0.0, 1.0),
        f: float = 1000.0,
        width: int = 640,
        height: int = 480,
        name: str = "cam1",
    ) -> PinholeCamera:
        """A fixed camera at ``eye`` whose optical axis passes through ``target``.

        Image x points along ``forward × up`` (right), image y down; the
        principal point is the image centre.

        Args:
            eye, target: (3,) world positions, m.
            up: (3,) a world direction that appears upwards in the image.
            f: focal length, px (fx = fy = f).
            width, height: image size, px.
            name: label.

        Raises:
            ConfigurationError: ``eye == target`` or ``up`` parallel to the optical axis.
        """
        e, g, u = as_vector("eye", eye, 3), as_vector("target", target, 3), as_vector("up", up, 3)
        z = g - e
        dist = float(np.linalg.norm(z))
        if dist < 1e-9:
            raise ConfigurationError(f"eye and target coincide: {e.tolist()}")
        z /= dist
        x = np.cross(z, u)
        nx = float(np.linalg.norm(x))
        if nx < 1e-9 * max(float(np.linalg.norm(u)), 1e-300):
            raise ConfigurationError(
                f"up {u.tolist()} is parallel to the optical axis {z.tolist()}"
            )
        x /= nx
        y = np.cross(z, x)
        T = np.eye(4)
        T[:3, :3] = np.column_stack([x, y, z])
        T[:3, 3] = e
        return cls(f, f, width / 2.0, height / 2.0, width, height, T, name=name)

    @classmethod
    def attached(
        cls,
        robot: Robot,
        frame: str,
        frame_T_camera: Any = None,
        fx: float = 1000.0,
        fy: float | None = None,
        cx: float | None = None,
        cy: float | None = None,
        width: int = 640,
        height: int = 480,
        name: str = "hand_cam",
    ) -> PinholeCamera:
        """A camera carried by ``robot``'s ``frame`` (eye-in-hand).

        Args:
            robot: the robot carrying it.
            frame: the frame it is fixed to.
            frame_T_camera: its pose in that frame (``pin.SE3`` or 4x4; identity default).
            fx, fy: focal lengths, px (fy defaults to fx).
            cx, cy: principal point, px (default: the image centre).
            width, height: image size, px.
            name: label.

        Raises:
            FrameNotFound: ``frame`` is not in the robot (lists the valid frames).
        """
        fid = robot.frame_id(frame)
        cam = cls(
            fx,
            fx if fy is None else fy,
            width / 2.0 if cx is None else cx,
            height / 2.0 if cy is None else cy,
            width,
            height,
            None,
            name=name,
        )
        if frame_T_camera is not None:
            cam._Rfc, cam._tfc = _pose("frame_T_camera", frame_T_camera)
        readonly(cam._Rfc)
        readonly(cam._tfc)
        cam.robot, cam.frame, cam._fid = robot, frame, fid
        return cam

    @property
    def is_attached(self) -> bool:
        """True for an eye-in-hand camera (its pose depends on q)."""
        return self.robot is not None

    @property
    def K(self) -> np.ndarray:
        """The 3x3 intrinsic matrix, px (a new array)."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    # ----------------------------------------------------------------- poses

    def _world_pose(self, q: Any) -> tuple[np.ndarray, np.ndarray]:
        """(R, t) of world_T_camera; q is checked for an attached camera."""
        if self.robot is None:
            return self._R, self._t
        if q is None:
            raise ConfigurationError(
                f"camera {self.name!r} is attached to frame {self.frame!r}: pass q"
            )
        qv = self.robot.check_q(q)
        return self._pose_at(qv)

    def _pose_at(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(R, t) for an attached camera at an already checked q."""
        robot = self.robot
        if robot is None:
            return self._R, self._t
        oMf = robot._placement(q, self._fid)
        Rf = oMf.rotation
        return Rf @ self._Rfc, oMf.translation + Rf @ self._tfc

    def pose(self, q: Any = None) -> pin.SE3:
        """``world_T_camera`` (a new ``pin.SE3``); ``q`` (nv,) is needed when attached."""
        import pinocchio as pin

        R, t = self._world_pose(q)
        return pin.SE3(np.array(R), np.array(t))

    def motion_jacobian(self, q: Any) -> np.ndarray:
        """World-aligned Jacobian (6, nv) of the camera frame of an attached camera.

        Rows 0:3: velocity of the optical centre, m/rad; rows 3:6: angular velocity.

        Raises:
            ConfigurationError: the camera is fixed in the world.
        """
        robot = self.robot
        if robot is None:
            raise ConfigurationError(f"camera {self.name!r} is fixed: it has no motion Jacobian")
        qv = robot.check_q(q)
        out = np.empty((6, robot.nv))
        out[:3] = robot._point_jacobian(qv, self._fid, self._tfc)
        out[3:] = robot._jacobian(qv, self._fid)[3:]
        return out

    # ------------------------------------------------------------ projection

    def _camera_point(self, p: np.ndarray, R: np.ndarray, t: np.ndarray) -> np.ndarray:
        return R.T @ (p - t)

    def _check_point(self, p_world: Any) -> np.ndarray:
        return as_vector("p_world", p_world, 3)

    def project(self, p_world: Any, q: Any = None) -> Projection:
        """Project a world point (3,), m. Never raises for a point behind: it flags it."""
        p = self._check_point(p_world)
        R, t = self._world_pose(q)
        return self._project(self._camera_point(p, R, t))

    def _project(self, pc: np.ndarray) -> Projection:
        z = float(pc[2])
        if z <= MIN_DEPTH:
            return Projection(np.full(2, np.nan), z, False, False)
        u = self.fx * pc[0] / z + self.cx
        v = self.fy * pc[1] / z + self.cy
        inside = 0.0 <= u <= self.width and 0.0 <= v <= self.height
        return Projection(np.array([u, v]), z, True, bool(inside))

    def project_many(self, points_world: Any, q: Any = None) -> tuple[np.ndarray, ...]:
        """Project (P, 3) world points.

        Returns:
            uv (P, 2) px (NaN rows behind), depth (P,) m, in_front (P,), in_image (P,).
        """
        P = np.array(points_world, dtype=float)
        if P.ndim != 2 or P.shape[1] != 3:
            raise ShapeError("points_world", "(P, 3)", P.shape)
        check_finite("points_world", P)
        R, t = self._world_pose(q)
        pc = (P - t) @ R  # rows: R^T (p - t)
        depth = pc[:, 2].copy()
        front = depth > MIN_DEPTH
        uv = np.full((len(P), 2), np.nan)
        z = depth[front]
        uv[front, 0] = self.fx * pc[front, 0] / z + self.cx
        uv[front, 1] = self.fy * pc[front, 1] / z + self.cy
        with np.errstate(invalid="ignore"):
            inside = (
                front
                & (uv[:, 0] >= 0.0)
                & (uv[:, 0] <= self.width)
                & (uv[:, 1] >= 0.0)
                & (uv[:, 1] <= self.height)
            )
        return uv, depth, front, inside

    def pixel(self, p_world: Any, q: Any = None) -> np.ndarray:
        """Pixel (2,) of a world point, px (it may lie outside the image).

        Raises:
            NotVisibleError: the point is behind the camera.
        """
        proj = self.project(p_world, q)
        if not proj.in_front:
            raise self._behind(np.asarray(p_world, dtype=float), proj.depth)
        return proj.uv

    def _behind(self, p: np.ndarray, depth: float, what: str = "point") -> NotVisibleError:
        return NotVisibleError(
            f"{what} {np.round(p, 6).tolist()} is behind camera {self.name!r} "
            f"(depth {depth:.6g} m <= {MIN_DEPTH} m): it has no pixel"
        )

    def interaction_matrix(self, p_world: Any, q: Any = None) -> np.ndarray:
        """d(u, v)/d(p_world) (2, 3) with the camera held still, px/m.

        Raises:
            NotVisibleError: the point is behind the camera.
        """
        p = self._check_point(p_world)
        R, t = self._world_pose(q)
        pc = self._camera_point(p, R, t)
        if pc[2] <= MIN_DEPTH:
            raise self._behind(p, float(pc[2]))
        return self._interaction(pc, R)

    def _interaction(self, pc: np.ndarray, R: np.ndarray) -> np.ndarray:
        x, y, z = pc
        iz = 1.0 / z
        L = np.array(
            [
                [self.fx * iz, 0.0, -self.fx * x * iz * iz],
                [0.0, self.fy * iz, -self.fy * y * iz * iz],
            ]
        )
        return L @ R.T  # camera coordinates -> world coordinates

    def image_jacobian(self, p_world: Any, point_jacobian: Any, q: Any = None) -> np.ndarray:
        """d(u, v)/dq (2, nv) of a point moving with ``point_jacobian`` (3, nv), px/rad.

        For an attached camera it includes the camera's own motion: the point
        moves relative to the camera at ṗ − v_c − ω × (p − t_c), so the result
        is L (J_p − J_c + [p − t_c]× J_ω), with L the (world) interaction matrix
        and (J_c, J_ω) the camera's :meth:`motion_jacobian`.

        Raises:
            NotVisibleError: the point is behind the camera.
        """
        p = self._check_point(p_world)
        Jp = np.asarray(point_jacobian, dtype=float)
        if Jp.ndim != 2 or Jp.shape[0] != 3:
            raise ShapeError("point_jacobian", "(3, nv)", Jp.shape)
        R, t = self._world_pose(q)
        pc = self._camera_point(p, R, t)
        if pc[2] <= MIN_DEPTH:
            raise self._behind(p, float(pc[2]))
        L = self._interaction(pc, R)
        if self.robot is None:
            return L @ Jp
        if Jp.shape[1] != self.robot.nv:
            raise ShapeError("point_jacobian", f"(3, {self.robot.nv})", Jp.shape)
        Jc = self.motion_jacobian(q)
        return L @ (Jp - Jc[:3] + _skew(p - t) @ Jc[3:])

    # ------------------------------------------------------------ persistence

    def describe(self) -> dict[str, Any]:
        """JSON-serialisable description; :meth:`from_description` rebuilds the camera.

        Keys: ``name``, ``fx``, ``fy``, ``cx``, ``cy`` (px), ``width``, ``height`` (px),
        ``world_T_camera`` (4x4 list, m; None when attached) and ``attached``
        (None, or ``{"frame": name, "frame_T_camera": 4x4 list}``).
        """
        d: dict[str, Any] = {
            "name": self.name,
            "fx": self.fx,
            "fy": self.fy,
            "cx": self.cx,
            "cy": self.cy,
            "width": self.width,
            "height": self.height,
            "world_T_camera": None,
            "attached": None,
        }
        if self.robot is None:
            d["world_T_camera"] = _matrix(self._R, self._t)
        else:
            d["attached"] = {"frame": self.frame, "frame_T_camera": _matrix(self._Rfc, self._tfc)}
        return d

    @classmethod
    def from_description(
        cls, description: Mapping[str, Any], robot: Robot | None = None
    ) -> PinholeCamera:
        """Rebuild a camera from :meth:`describe`'s output.

        Args:
            description: the dict.
            robot: the robot an attached camera rides on.

        Raises:
            ConfigurationError: a key is missing, or an attached camera without ``robot``.
        """
        if not isinstance(description, Mapping):
            raise ConfigurationError(
                f"camera description must be a dict, got {type(description).__name__}"
            )
        keys = ("fx", "fy", "cx", "cy", "width", "height")
        missing = [k for k in keys if k not in description]
        if missing:
            raise ConfigurationError(f"camera description lacks {missing}: {dict(description)}")
        intr = {k: description[k] for k in keys}
        name = str(description.get("name", "cam1"))
        attached = description.get("attached")
        if attached:
            if robot is None:
                raise ConfigurationError(
                    f"camera {name!r} is attached to frame {attached.get('frame')!r}: pass robot"
                )
            return cls.attached(
                robot,
                attached["frame"],
                attached.get("frame_T_camera"),
                fx=intr["fx"],
                fy=intr["fy"],
                cx=intr["cx"],
                cy=intr["cy"],
                width=intr["width"],
                height=intr["height"],
                name=name,
            )
        return cls(**intr, world_T_camera=description.get("world_T_camera"), name=name)

    def __repr__(self) -> str:
        where = (
            f"on {self.frame!r}" if self.robot is not None else f"at {self._t.round(3).tolist()}"
        )
        size = f"{self.width}x{self.height}"
        return f"PinholeCamera({self.name!r}, f=({self.fx}, {self.fy}), {size}, {where})"


class _FixedProjector:
    """The pixels of world points in several fixed cameras, for the control loop.

    Each camera is one affine map, [z·u, z·v, z] = M p + c with M = K Rᵀ and
    c = −M t (K the intrinsics, (R, t) world_T_camera; z is the depth, m), built
    once from the cameras as they are at construction. A few points run as plain
    floats (numpy's per-call overhead dominates there), many as one matrix product.

    Args:
        cameras: fixed cameras (the caller checks that none is attached).
    """

    #: Up to this many (camera, point) pairs, the projection runs on plain floats.
    PY_MAX = 16

    def __init__(self, cameras: Sequence[PinholeCamera]) -> None:
        blocks = []
        for cam in cameras:
            M = cam.K @ cam._R.T
            blocks.append(np.column_stack([M, -(M @ cam._t)]))
        A = np.vstack(blocks)  # (3C, 4)
        self.n_cameras = len(blocks)
        self._rows: list[list[float]] = [b.ravel().tolist() for b in blocks]
        self._MT = np.ascontiguousarray(A[:, :3].T)  # (3, 3C)
        self._c = np.ascontiguousarray(A[:, 3])

    def pixels(self, points: list[list[float]]) -> np.ndarray | None:
        """x (2·C·P,), px, camera-major, then point, then (u, v); None if a point is at
        depth <= MIN_DEPTH in some camera (the caller raises its own error).

        Args:
            points: P world points as [x, y, z] lists, m.
        """
        if self.n_cameras * len(points) > self.PY_MAX:
            return self._pixels_numpy(np.array(points, dtype=float))
        out: list[float] = []
        for a0, a1, a2, a3, b0, b1, b2, b3, d0, d1, d2, d3 in self._rows:
            for x, y, z in points:
                w = d0 * x + d1 * y + d2 * z + d3
                if w <= MIN_DEPTH:  # behind (NaN passes, as NaN pixels)
                    return None
                out.append((a0 * x + a1 * y + a2 * z + a3) / w)
                out.append((b0 * x + b1 * y + b2 * z + b3) / w)
        return np.array(out)

    def _pixels_numpy(self, P: np.ndarray) -> np.ndarray | None:
        H = P.dot(self._MT)
        H += self._c
        return self._divide(H)

    def _divide(self, H: np.ndarray) -> np.ndarray | None:
        Hr = H.reshape(H.shape[0], self.n_cameras, 3)
        z = Hr[:, :, 2]
        if (z <= MIN_DEPTH).any():
            return None
        x: np.ndarray = (Hr[:, :, :2] / z[:, :, None]).transpose(1, 0, 2).ravel()
        return x

    def prepare(self, points: np.ndarray) -> Any:
        """The affine images M p + c of fixed points (P, 3), m, for :meth:`pixels_shifted`."""
        H = np.asarray(points, dtype=float).dot(self._MT) + self._c  # (P, 3C)
        if self.n_cameras * len(H) > self.PY_MAX:
            return H
        C = self.n_cameras
        return [[tuple(row[3 * c : 3 * c + 3]) for row in H.tolist()] for c in range(C)]

    def pixels_shifted(self, prepared: Any, shift: Sequence[float]) -> np.ndarray | None:
        """The pixels of the prepared points all translated by ``shift`` (3,), m (as
        :meth:`pixels`): M (p + s) + c = (M p + c) + M s, so M s once per camera."""
        sx, sy, sz = shift
        if isinstance(prepared, np.ndarray):
            return self._divide(prepared + np.array([sx, sy, sz]).dot(self._MT))
        out: list[float] = []
        for (a0, a1, a2, _, b0, b1, b2, _, d0, d1, d2, _), pts in zip(
            self._rows, prepared, strict=True
        ):
            mu = a0 * sx + a1 * sy + a2 * sz
            mv = b0 * sx + b1 * sy + b2 * sz
            mz = d0 * sx + d1 * sy + d2 * sz
            for hu, hv, hz in pts:
                w = hz + mz
                if w <= MIN_DEPTH:
                    return None
                out.append((hu + mu) / w)
                out.append((hv + mv) / w)
        return np.array(out)


class StereoRig(tuple[PinholeCamera, ...]):
    """A tuple of fixed cameras (two or more) looking at one target."""

    @classmethod
    def looking_at(
        cls,
        target: Any,
        eyes: Sequence[Any] | np.ndarray,
        up: Any = (0.0, 0.0, 1.0),
        f: float = 1000.0,
        width: int = 640,
        height: int = 480,
        names: Iterable[str] | None = None,
    ) -> StereoRig:
        """Cameras at each of ``eyes`` (k, 3), m, all aimed at ``target`` (3,), m.

        Args:
            target: the common aim point, m.
            eyes: camera positions, k >= 2, m.
            up, f, width, height: as :meth:`PinholeCamera.looking_at`.
            names: labels (default cam1, cam2, ...).

        Raises:
            ShapeError: ``eyes`` is not (k, 3) with k >= 2.
        """
        E = np.array(eyes, dtype=float)
        if E.ndim != 2 or E.shape[1] != 3 or E.shape[0] < 2:
            raise ShapeError("eyes", "(k, 3), k >= 2", E.shape)
        labels = list(names) if names is not None else [f"cam{i + 1}" for i in range(len(E))]
        if len(labels) != len(E):
            raise ConfigurationError(f"{len(E)} eyes but {len(labels)} names: {labels}")
        cams = [
            PinholeCamera.looking_at(e, target, up, f, width, height, name=n)
            for e, n in zip(E, labels, strict=True)
        ]
        return cls(cams)

    def describe(self) -> list[dict[str, Any]]:
        """One :meth:`PinholeCamera.describe` per camera."""
        return [c.describe() for c in self]
