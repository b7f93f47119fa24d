"""Camera frames of a scene: marker discs on a textured background, the robot's links
in front of them, blur and sensor noise (OpenCV, 8-bit grey).

A frame is drawn back to front (painter's algorithm on camera depth): the
background texture, then every link outline (:mod:`sparedof.imaging.occluders`) and
marker disc in order of decreasing depth, a marker after its own link's geometry
(it sits on the surface). Edges are anti-aliased at 1/16 px, the image is blurred
with a Gaussian of ``blur_px`` (the optics), then gets Gaussian noise of ``noise``
grey levels (the sensor), clipped to [0, 255]. A marker outside the image is not
drawn (it has left the image); one behind the camera neither.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from sparedof.checks import positive
from sparedof.errors import ConfigurationError, ShapeError
from sparedof.imaging.occluders import Outline

__all__ = ["MARKER_LEVEL", "FrameRenderer"]

#: Grey level of a marker disc (the background stays at or below BACKGROUND[1]).
MARKER_LEVEL = 255
#: Range of the background texture's grey levels.
BACKGROUND = (60, 140)
#: Sub-pixel bits of the drawing calls (1/16 px).
SHIFT = 4
_NOISE_OFFSET = 64  # grey levels: room for the noise below 0 in a uint8 buffer


def textured_background(width: int, height: int, seed: int | None) -> np.ndarray:
    """(height, width) uint8: smooth blotches, a fine grain and a faint grid, in BACKGROUND."""
    import cv2

    rng = np.random.default_rng(seed)
    coarse = rng.random((max(2, height // 24), max(2, width // 24))).astype(np.float32)
    smooth = cv2.resize(coarse, (width, height), interpolation=cv2.INTER_CUBIC)
    grain = rng.random((height, width)).astype(np.float32)
    img = 0.75 * smooth + 0.25 * grain
    img[::32, :] += 0.3
    img[:, ::32] += 0.3
    lo, hi = BACKGROUND
    img = (img - img.min()) / max(float(img.max() - img.min()), 1e-9)
    out: np.ndarray = (lo + (hi - lo) * img).astype(np.uint8)
    return out


class FrameRenderer:
    """Renders one camera's frames.

    Args:
        camera: a ``PinholeCamera`` (its intrinsics and image size; fixed or attached).
        blur_px: standard deviation of the optical blur, px (0: none).
        noise: standard deviation of the sensor noise, grey levels (0: none).
        seed: seed of the texture and of the noise.

    Raises:
        ConfigurationError: a negative blur or noise.
    """

    def __init__(
        self, camera: Any, *, blur_px: float = 0.8, noise: float = 2.0, seed: int | None = 0
    ) -> None:
        import cv2

        for name, v in (("blur_px", blur_px), ("noise", noise)):
            if not (math.isfinite(v) and v >= 0.0):
                raise ConfigurationError(f"{name} must be a finite number >= 0, got {v!r}")
        self._cv2 = cv2
        self.camera = camera
        self.width, self.height = int(camera.width), int(camera.height)
        self.blur_px = float(blur_px)
        self.noise = float(noise)
        self.background = textured_background(self.width, self.height, seed)
        self._noise_buf = np.empty_like(self.background)
        cv2.setRNGSeed(0 if seed is None else int(seed))

    def render(
        self,
        markers: np.ndarray,
        radii: np.ndarray,
        depths: np.ndarray,
        outlines: Sequence[Outline] = (),
        marker_joints: Sequence[int] | None = None,
    ) -> np.ndarray:
        """One frame, (height, width) uint8.

        Args:
            markers: (P, 2) marker centres, px (NaN rows: not drawn, e.g. behind).
            radii: (P,) disc radii, px.
            depths: (P,) camera depth of each marker's front, m.
            outlines: the occluders' outlines in this image.
            marker_joints: (P,) the joint carrying each marker (its own link is drawn
                beneath it); None: no such exception.

        Raises:
            ShapeError: markers, radii and depths do not match.
        """
        cv2 = self._cv2
        uv = np.asarray(markers, dtype=float)
        P = len(uv)
        if uv.shape != (P, 2) or np.shape(radii) != (P,) or np.shape(depths) != (P,):
            raise ShapeError("markers, radii, depths", "(P, 2), (P,), (P,)", uv.shape)
        items: list[tuple[float, int, Any]] = [(o.depth, 0, o) for o in outlines]
        for i in range(P):
            if not (np.isfinite(uv[i]).all() and math.isfinite(depths[i])):
                continue
            depth = float(depths[i])
            if marker_joints is not None:
                own = [o.depth for o in outlines if o.joint == marker_joints[i]]
                depth = min([depth, *own]) - 1e-6
            items.append((depth, 1, (uv[i], float(radii[i]))))
        items.sort(key=lambda it: -it[0])
        img = self.background.copy()
        scale = float(1 << SHIFT)
        for _, kind, obj in items:
            if kind == 0:
                grey = 30 + 9 * (obj.joint % 4)
                poly = np.round(obj.polygon * scale).astype(np.int32)
                cv2.fillConvexPoly(img, poly, grey, cv2.LINE_AA, SHIFT)
            else:
                (u, v), r = obj
                if -r <= u <= self.width + r and -r <= v <= self.height + r:
                    centre = (round(u * scale), round(v * scale))
                    cv2.circle(img, centre, round(r * scale), MARKER_LEVEL, -1, cv2.LINE_AA, SHIFT)
        if self.blur_px > 0.0:
            img = cv2.GaussianBlur(img, (0, 0), self.blur_px)
        if self.noise > 0.0:
            buf = self._noise_buf
            cv2.randn(buf, _NOISE_OFFSET, self.noise)  # N(offset, noise), saturated to uint8
            total = cv2.add(img, buf, dtype=cv2.CV_16S)
            img = np.clip(total - _NOISE_OFFSET, 0, 255).astype(np.uint8)
        out: np.ndarray = img
        return out

    def __repr__(self) -> str:
        return f"FrameRenderer({self.camera.name!r}, {self.width}x{self.height})"


def disc_radius(camera: Any, radius_m: float, depth: float) -> float:
    """The image radius of a sphere of ``radius_m`` (m) at ``depth`` (m), px."""
    positive("radius_m", radius_m)
    return float(camera.fx) * radius_m / max(depth, 1e-9)
