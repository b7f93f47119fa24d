"""ImageSensor: the features measured through rendered camera frames and a blob tracker.

Per call, for each camera: the markers (the feature points, drawn as spheres of
``marker_radius`` m) and the robot's links (:class:`~sparedof.imaging.occluders.RobotOccluders`)
are rendered into a frame (:class:`~sparedof.imaging.render.FrameRenderer`), and that
camera's :class:`~sparedof.imaging.blobs.BlobTracker` measures it. The result is a
:class:`~sparedof.measurement.Measurement` in :class:`~sparedof.features.ImageFeatures`
order; a point hidden by a link, outside the image or behind the camera is missing.

The truth (Pinocchio) places the markers and links, as a real scene would; the
trackers start from the markers' true pixels in the first frame (an operator
clicking them) and see nothing but frames afterwards.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from sparedof.errors import ConfigurationError
from sparedof.imaging.blobs import BlobTracker
from sparedof.imaging.occluders import RobotOccluders
from sparedof.imaging.render import FrameRenderer, disc_radius
from sparedof.measurement import Measurement

__all__ = ["ImageSensor"]


class ImageSensor:
    """Features of an ``ImageFeatures`` measured from rendered frames.

    Args:
        features: the ``ImageFeatures`` (cameras and points) to render.
        marker_radius: radius of each marker sphere, m (default 0.012).
        geometry: the robot geometry drawn as occluders, ``"visual"``,
            ``"collision"`` or ``"none"``.
        blur_px, noise: the frames' optical blur (px) and sensor noise (grey levels).
        seed: seed of the textures and noise (camera i uses seed + i).
        max_jump_px: the trackers' search radius, px.

    Attributes:
        last_frames: the frames of the last call, one (H, W) uint8 per camera.
        render_s, track_s: wall time spent rendering and tracking so far, s.
        frames: calls so far.

    Raises:
        ConfigurationError: unknown ``geometry`` or a non-positive marker radius.
    """

    def __init__(
        self,
        features: Any,
        *,
        marker_radius: float = 0.012,
        geometry: str = "visual",
        blur_px: float = 0.8,
        noise: float = 2.0,
        seed: int | None = 0,
        max_jump_px: float = 40.0,
    ) -> None:
        if not marker_radius > 0.0:
            raise ConfigurationError(f"marker_radius must be > 0 m, got {marker_radius!r}")
        if geometry not in ("visual", "collision", "none"):
            raise ConfigurationError(
                f"geometry must be 'visual', 'collision' or 'none', got {geometry!r}"
            )
        self.features = features
        self.cameras = tuple(features.cameras)
        self.robot = features.robot
        self.marker_radius = float(marker_radius)
        self.occluders = None if geometry == "none" else RobotOccluders(self.robot, geometry)
        base = 0 if seed is None else int(seed)
        self.renderers = [
            FrameRenderer(c, blur_px=blur_px, noise=noise, seed=base + i)
            for i, c in enumerate(self.cameras)
        ]
        points = features.points
        model = self.robot.model
        self._joints = [int(model.frames[i].parentJoint) for i in points._ids]
        self._max_jump = float(max_jump_px)
        self.trackers: list[BlobTracker] | None = None
        self.last_frames: list[np.ndarray] = []
        self.render_s = 0.0
        self.track_s = 0.0
        self.frames = 0

    @property
    def size(self) -> int:
        """Number of values m (2 per point per camera)."""
        return int(self.features.size)

    def render(self, q: np.ndarray) -> list[np.ndarray]:
        """The frames at ``q``, one per camera (also kept in :attr:`last_frames`)."""
        P = self.features.points_world(q)
        world = self.occluders.world_points(q) if self.occluders is not None else []
        frames = []
        for cam, renderer in zip(self.cameras, self.renderers, strict=True):
            cam_q = q if cam.robot is not None else None
            uv, depth, front, _ = cam.project_many(P, cam_q)
            radii = np.array(
                [disc_radius(cam, self.marker_radius, z) if z > 0 else 0.0 for z in depth]
            )
            outlines = self.occluders.outlines_of(cam, q, world) if self.occluders else []
            uv = np.where(front[:, None], uv, np.nan)
            frames.append(
                renderer.render(uv, radii, depth - self.marker_radius, outlines, self._joints)
            )
        self.last_frames = frames
        return frames

    def _start_trackers(self, q: np.ndarray) -> list[BlobTracker]:
        P = self.features.points_world(q)
        out = []
        for cam in self.cameras:
            uv, _, _, inside = cam.project_many(P, q if cam.robot is not None else None)
            out.append(
                BlobTracker(np.where(inside[:, None], uv, np.nan), max_jump_px=self._max_jump)
            )
        return out

    def __call__(self, state: Any) -> Measurement:
        """Render the frames at ``state.q`` and track them: features (m,) px + validity."""
        q = np.asarray(state.q, dtype=float)
        if self.trackers is None:
            self.trackers = self._start_trackers(q)
        t0 = time.perf_counter()
        frames = self.render(q)
        t1 = time.perf_counter()
        parts = [tracker(frame) for tracker, frame in zip(self.trackers, frames, strict=True)]
        self.track_s += time.perf_counter() - t1
        self.render_s += t1 - t0
        self.frames += 1
        x = np.concatenate([p.ravel() for p, _ in parts])
        valid = np.repeat(np.concatenate([v for _, v in parts]), 2)
        return Measurement(x, valid)
