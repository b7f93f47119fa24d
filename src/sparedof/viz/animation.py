"""A meshcat animation stored compactly, with its rotations converted in one batch.

:class:`Animation` is used like ``meshcat.animation.Animation``
(``at_frame(vis, frame)``, then ``frame[path].set_transform(T)``) and lowered to
the ``animations`` list of meshcat's ``set_animation`` command. Poses are kept as
matrices while the animation is recorded; their quaternions are computed once,
for all keys of a track together (:func:`quaternions_from_matrices`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["Animation", "Track", "quaternions_from_matrices"]


def quaternions_from_matrices(rotations: np.ndarray) -> np.ndarray:
    """Unit quaternions (w, x, y, z) of rotation matrices, w >= 0.

    The same algorithm as ``meshcat.transformations.quaternion_from_matrix`` (the
    eigenvector of the largest eigenvalue of the symmetric matrix K built from the
    rotation, Bar-Itzhack's method), for a whole stack of matrices at once.

    Args:
        rotations: (F, 3, 3) (or (F, 4, 4): the top-left block is used) rotations.

    Returns:
        (F, 4) quaternions, w first, w >= 0.
    """
    R = np.asarray(rotations, dtype=float)[:, :3, :3]
    m00, m01, m02 = R[:, 0, 0], R[:, 0, 1], R[:, 0, 2]
    m10, m11, m12 = R[:, 1, 0], R[:, 1, 1], R[:, 1, 2]
    m20, m21, m22 = R[:, 2, 0], R[:, 2, 1], R[:, 2, 2]
    K = np.zeros((R.shape[0], 4, 4))
    K[:, 0, 0] = m00 - m11 - m22
    K[:, 1, 0], K[:, 1, 1] = m01 + m10, m11 - m00 - m22
    K[:, 2, 0], K[:, 2, 1], K[:, 2, 2] = m02 + m20, m12 + m21, m22 - m00 - m11
    K[:, 3, 0], K[:, 3, 1], K[:, 3, 2] = m21 - m12, m02 - m20, m10 - m01
    K[:, 3, 3] = m00 + m11 + m22
    K /= 3.0
    w, V = np.linalg.eigh(K)  # lower triangle used, as meshcat's
    best = V[np.arange(R.shape[0]), :, np.argmax(w, axis=1)]  # (F, 4): x, y, z, w
    q = best[:, [3, 0, 1, 2]]
    q[q[:, 0] < 0.0] *= -1.0
    return q


@dataclass
class Track:
    """One animated property of one scene node.

    Attributes:
        jstype: three.js track type (``"vector3"``, ``"quaternion"``, ``"boolean"``).
        times: key times, in animation frames (seconds × fps).
        values: one value per key (a 3-vector, a 3x3 rotation for a quaternion track,
            or a bool).
    """

    jstype: str
    times: list[float] = field(default_factory=list)
    values: list[Any] = field(default_factory=list)

    def array(self) -> np.ndarray:
        """The values as an array: (F, 3), (F, 4) quaternions (x, y, z, w), or (F,) bools."""
        if self.jstype == "quaternion":
            wxyz = quaternions_from_matrices(np.asarray(self.values, dtype=float))
            return wxyz[:, [1, 2, 3, 0]]
        return np.asarray(self.values)


class Animation:
    """A meshcat animation, lowered to flat float32 typed arrays.

    Unlike meshcat's, which sends every key as a ``{"time", "value"}`` map of
    float64s, it lowers each track to flat ``times``/``values`` float32 typed
    arrays (a form three.js's ``KeyframeTrack.parse`` reads directly): about 5×
    smaller, so a 50 s run fits a page of about a megabyte. A node's poses are
    kept as 4x4 matrices, one list per node, and become its ``position`` and
    ``quaternion`` tracks when lowered.

    Attributes:
        fps: frames per second of the clip (the time unit of the keys).
        poses: per scene path (absolute, e.g. ``/meshcat/robot/joint1``), the key
            times (frames) and 4x4 poses.
        tracks: per scene path, per other property (``visible``), a :class:`Track`.
    """

    def __init__(self, fps: float = 25.0) -> None:
        self.fps = float(fps)
        self.poses: dict[str, tuple[list[float], list[np.ndarray]]] = {}
        self.tracks: dict[str, dict[str, Track]] = {}

    def at_frame(self, vis: Any, frame: float) -> Frame:
        """A writer of keys at ``frame`` for the nodes under ``vis``'s path."""
        return Frame(self, vis.path.lower(), float(frame))

    def key(self, path: str, prop: str, jstype: str, frame: float, value: Any) -> None:
        """Add one key of a property other than the pose."""
        track = self.tracks.setdefault(path, {}).setdefault(prop, Track(jstype))
        track.times.append(frame)
        track.values.append(value)

    def key_pose(self, path: str, frame: float, matrix: np.ndarray) -> None:
        """Add one pose key: ``matrix`` 4x4 homogeneous, m (kept as given: pass a copy)."""
        times, mats = self.poses.setdefault(path, ([], []))
        times.append(frame)
        mats.append(matrix)

    def _pose_tracks(self, path: str) -> dict[str, Track]:
        times, mats = self.poses[path]
        M = np.asarray(mats, dtype=float).reshape(-1, 4, 4)
        return {
            "position": Track("vector3", list(times), list(M[:, :3, 3])),
            "quaternion": Track("quaternion", list(times), list(M[:, :3, :3])),
        }

    def _all(self, path: str) -> dict[str, Track]:
        out = self._pose_tracks(path) if path in self.poses else {}
        out.update(self.tracks.get(path, {}))
        return out

    def values(self, path: str, prop: str) -> tuple[np.ndarray, np.ndarray]:
        """(times in frames (F,), values (F, d)) of one track, for inspection and tests."""
        track = self._all(path)[prop]
        return np.asarray(track.times), track.array()

    def lower(self) -> list[dict[str, Any]]:
        """The ``animations`` list of meshcat's ``set_animation`` command."""
        import umsgpack
        from meshcat.geometry import threejs_type

        def f32(a: Any) -> Any:
            arr = np.ascontiguousarray(np.asarray(a, dtype=np.float32).ravel())
            return umsgpack.Ext(threejs_type(arr.dtype)[1], arr.tobytes())

        out = []
        for path in dict.fromkeys([*self.poses, *self.tracks]):
            tracks = []
            for prop, tr in self._all(path).items():
                values = [bool(v) for v in tr.values] if tr.jstype == "boolean" else f32(tr.array())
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


class Frame:
    """Keys at one frame for the node at ``path`` (and, by indexing, its children)."""

    __slots__ = ("_anim", "_frame", "_path")

    def __init__(self, animation: Animation, path: str, frame: float) -> None:
        self._anim = animation
        self._path = path.rstrip("/")
        self._frame = frame

    def __getitem__(self, sub: str) -> Frame:
        path = sub if sub.startswith("/") else f"{self._path}/{sub}"
        return Frame(self._anim, path, self._frame)

    def set_transform(self, matrix: np.ndarray) -> None:
        """Key the node's pose: ``matrix`` is 4x4 homogeneous, m."""
        self._anim.key_pose(self._path, self._frame, np.array(matrix, dtype=float))

    def set_property(self, prop: str, jstype: str, value: Any) -> None:
        """Key any other property (``visible``: ``"boolean"``)."""
        self._anim.key(self._path, prop, jstype, self._frame, value)
