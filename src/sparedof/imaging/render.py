"""Camera frames of a scene: marker discs on a textured background, the robot's links
in front of them, blur and sensor noise (OpenCV, 8-bit grey).

A frame is drawn back to front (painter's algorithm on camera depth): the
background texture, then every link outline (:mod:`sparedof.imaging.occluders`) and
marker disc in order of decreasing depth, a marker after its own link's geometry
(it sits on the surface). Link edges are anti-aliased at 1/16 px, marker discs are
drawn with their exact pixel coverage (8× supersampled), the image is blurred
with a Gaussian of ``blur_px`` (the optics), then gets Gaussian noise of ``noise``
grey levels (the sensor; a random crop of a bank of noise frames drawn once: a
fresh normal draw per frame costs more than the rest of the frame), clipped to
[0, 255]. A marker outside the image is not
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
#: Marker discs are drawn at this many times the resolution and area-averaged.
SUPERSAMPLE = 8
#: The sensor noise of a frame is a random crop of one of this many noise frames ...
NOISE_FRAMES = 8
#: ... that are this many px larger than the image (8 · 32² distinct noise fields).
NOISE_MARGIN = 32


def textured_background(width: int, height: int, seed: int | None) -> np.ndarray:
    """(height, width) uint8: smooth blotches, a faint grain and a soft grid, in BACKGROUND.

    A sharp texture under a marker's edge moves its intensity centroid by a few
    hundredths of a px as it slides over it, which the estimator reads as slopes of
    ~10 px/rad (measured: σ₄ of Ĵ at 9 px/rad on the paper rig, where the detector
    needs < 0.02 σ₃ ≈ 1.5 px/rad): the texture is kept soft."""
    import cv2

    rng = np.random.default_rng(seed)
    coarse = rng.random((max(2, height // 96), max(2, width // 96))).astype(np.float32)
    smooth = cv2.resize(coarse, (width, height), interpolation=cv2.INTER_CUBIC)
    grain = rng.random((height, width)).astype(np.float32)
    img = 0.95 * smooth + 0.05 * grain
    img[::32, :] += 0.3
    img[:, ::32] += 0.3
    img = cv2.GaussianBlur(img, (0, 0), 1.5)  # soft: a sharp grain biases centroids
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
        self._rng = np.random.default_rng(None if seed is None else int(seed) + 7919)
        self._noise_bank = self._make_noise_bank()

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
                    _paint_disc(img, u, v, r)
        if self.blur_px > 0.0:
            img = cv2.GaussianBlur(img, (0, 0), self.blur_px)
        if self._noise_bank is not None:
            # a random crop of a random frame of the bank: N(0, noise), fresh enough
            k = int(self._rng.integers(len(self._noise_bank)))
            dx, dy = (int(v) for v in self._rng.integers(0, NOISE_MARGIN, 2))
            noise = self._noise_bank[k, dy : dy + self.height, dx : dx + self.width]
            total = cv2.add(img.astype(np.int16), noise)
            img = np.clip(total, 0, 255).astype(np.uint8)
        out: np.ndarray = img
        return out

    def _make_noise_bank(self) -> np.ndarray | None:
        """NOISE_FRAMES frames of N(0, noise) grey levels (int16), NOISE_MARGIN px larger
        than the image, rounded: each frame's noise is a random crop of one of them."""
        if self.noise <= 0.0:
            return None
        shape = (NOISE_FRAMES, self.height + NOISE_MARGIN, self.width + NOISE_MARGIN)
        bank: np.ndarray = np.round(self._rng.normal(0.0, self.noise, shape)).astype(np.int16)
        return bank

    def __repr__(self) -> str:
        return f"FrameRenderer({self.camera.name!r}, {self.width}x{self.height})"


def _paint_disc(img: np.ndarray, u: float, v: float, r: float) -> None:
    """Blend a disc of MARKER_LEVEL at (u, v), radius r (px) into img, each pixel by the
    area of it the disc covers (drawn at SUPERSAMPLE× and area-averaged): an exact
    coverage, so the disc's centroid is where it is drawn to ~0.01 px."""
    import cv2

    h = math.ceil(r) + 2
    cu, cv = math.floor(u), math.floor(v)
    x0, y0 = cu - h, cv - h
    size = 2 * h + 1
    S = SUPERSAMPLE
    hi = np.zeros((size * S, size * S), dtype=np.uint8)
    # pixel p covers [p − ½, p + ½]: hi-res index c sits at x0 − ½ + (c + ½) / S
    centre = (round(((u - x0 + 0.5) * S - 0.5) * 16), round(((v - y0 + 0.5) * S - 0.5) * 16))
    cv2.circle(hi, centre, round(r * S * 16), 255, -1, cv2.LINE_8, 4)
    cover = cv2.resize(hi, (size, size), interpolation=cv2.INTER_AREA).astype(np.float32) / 255
    H, W = img.shape
    ax0, ay0, ax1, ay1 = max(x0, 0), max(y0, 0), min(x0 + size, W), min(y0 + size, H)
    if ax0 >= ax1 or ay0 >= ay1:
        return
    c = cover[ay0 - y0 : ay1 - y0, ax0 - x0 : ax1 - x0]
    region = img[ay0:ay1, ax0:ax1].astype(np.float32)
    img[ay0:ay1, ax0:ax1] = np.round(region + c * (MARKER_LEVEL - region)).astype(np.uint8)


def disc_radius(camera: Any, radius_m: float, depth: float) -> float:
    """The image radius of a sphere of ``radius_m`` (m) at ``depth`` (m), px."""
    positive("radius_m", radius_m)
    return float(camera.fx) * radius_m / max(depth, 1e-9)
