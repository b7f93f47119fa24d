"""A blob tracker: bright round markers found in a grey frame and followed from frame to frame.

It works on any 8-bit (or float) grey image, a rendered one or a user's camera frame:
that makes it the drop-in for a real camera (see :class:`BlobTracker`).

Per frame:

1. detection: ``cv2.SimpleBlobDetector`` (bright blobs, area, circularity, convexity
   and inertia filters: a marker half hidden by a link is not round and is dropped);
2. sub-pixel centre: the centroid of the intensity above the local background
   (:func:`_centroid`; a blob whose window touches the image border is clipped by
   it, and is dropped: a point leaving the image is lost);
3. association: each track takes the nearest unclaimed detection within its search
   radius of its predicted position (constant velocity), in order of increasing
   distance over all (track, detection) pairs. A track with no detection is invalid
   for that frame; it keeps searching around where it was last, within a radius that
   grows with the frames it has been lost (``max_jump_px`` × (1 + lost), up to
   ``search_cap_px``), so a point that comes back is re-acquired.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from sparedof.errors import ConfigurationError, ShapeError

__all__ = ["BlobTracker", "detect_blobs"]

#: Grey levels above the local background a pixel needs to weigh in a centre (noise).
MARGIN = 8.0


def _detector(min_area: float, max_area: float, level: float) -> Any:
    import cv2

    cv: Any = cv2  # its stubs lack the blob detector
    p = cv.SimpleBlobDetector_Params()
    p.filterByColor, p.blobColor = True, 255
    p.minThreshold, p.maxThreshold, p.thresholdStep = float(level), 250.0, 40.0
    p.minRepeatability = 1
    p.filterByArea, p.minArea, p.maxArea = True, float(min_area), float(max_area)
    p.filterByCircularity, p.minCircularity = True, 0.7
    p.filterByConvexity, p.minConvexity = True, 0.9
    p.filterByInertia, p.minInertiaRatio = True, 0.6
    return cv.SimpleBlobDetector_create(p)


def _centroid(
    img: np.ndarray, u: float, v: float, radius: float, level: float
) -> np.ndarray | None:
    """Sub-pixel centre of a bright disc of about ``radius`` px near (u, v), px; None when
    its window leaves the image or the disc does not stand out.

    The weight of each pixel within radius + 3 px of (u, v) is (I − b − ``MARGIN``)⁺,
    b the local background (the upper quartile of a ring 4 to 6 px outside the disc): linear in
    the fraction of the pixel the disc covers down to a few %, where a fixed threshold
    (I − level)⁺ cuts the edge pixels covered less than ~half and moves the centroid by
    ~0.01 px a frame as the disc slides over the pixel grid."""
    h, w = img.shape
    half = math.ceil(radius + 7.0)
    cu, cv = round(u), round(v)
    x0, x1, y0, y1 = cu - half, cu + half + 1, cv - half, cv + half + 1
    if x0 < 0 or y0 < 0 or x1 > w or y1 > h:
        return None
    patch = img[y0:y1, x0:x1].astype(float)
    ys, xs = np.mgrid[y0:y1, x0:x1]
    dist2 = (xs - u) ** 2 + (ys - v) ** 2
    ring = patch[(dist2 >= (radius + 4.0) ** 2) & (dist2 <= (radius + 6.0) ** 2)]
    if ring.size == 0:
        return None
    b = float(np.percentile(ring, 75))  # a dark link beside the disc is not its background
    if b >= level:
        return None
    weight = patch - (b + MARGIN)
    weight[(weight < 0.0) | (dist2 > (radius + 3.0) ** 2)] = 0.0
    total = float(weight.sum())
    if total <= 0.0:
        return None
    return np.array([(weight * xs).sum() / total, (weight * ys).sum() / total])


def detect_blobs(
    frame: np.ndarray,
    *,
    min_area_px: float = 12.0,
    max_area_px: float = 5000.0,
    level: float = 160.0,
    _detector_cache: dict[tuple[float, float, float], Any] | None = None,
) -> np.ndarray:
    """Centres (K, 2) of the bright round blobs in a grey frame, px (sub-pixel).

    Args:
        frame: (H, W) uint8 (or float in [0, 255]) grey image.
        min_area_px, max_area_px: blob area range, px².
        level: grey level above which a pixel belongs to a marker.

    Raises:
        ShapeError: the frame is not a 2-D image.
    """
    img = np.asarray(frame)
    if img.ndim != 2 or min(img.shape) < 3:
        raise ShapeError("frame", "(H, W) grey image", img.shape)
    if img.dtype != np.uint8:
        img = np.clip(img, 0, 255).astype(np.uint8)
    key = (float(min_area_px), float(max_area_px), float(level))
    cache = _detector_cache if _detector_cache is not None else {}
    det = cache.get(key)
    if det is None:
        det = cache[key] = _detector(*key)
    out = []
    for kp in det.detect(img):
        c = _centroid(img, kp.pt[0], kp.pt[1], 0.5 * kp.size, level)
        if c is not None:
            out.append(c)
    return np.array(out).reshape(-1, 2)


class BlobTracker:
    """Follows P bright markers in a sequence of grey frames.

    Args:
        initial: (P, 2) where the markers are at the start, px (an operator's
            click, or a first detection); NaN rows: unknown until a free blob appears
            (then taken by the first unknown track).
        max_jump_px: search radius around a track's prediction, px (default 40).
        search_cap_px: largest search radius of a lost track, px (default 160).
        min_area_px, max_area_px, level: as :func:`detect_blobs`.

    Attributes:
        positions: (P, 2) last known positions, px.
        lost: (P,) frames since each track last had a detection.

    Raises:
        ShapeError: ``initial`` is not (P, 2). ConfigurationError: a non-positive radius.
    """

    def __init__(
        self,
        initial: Any,
        *,
        max_jump_px: float = 40.0,
        search_cap_px: float = 160.0,
        min_area_px: float = 12.0,
        max_area_px: float = 5000.0,
        level: float = 160.0,
    ) -> None:
        p0 = np.array(initial, dtype=float)
        if p0.ndim != 2 or p0.shape[1] != 2 or len(p0) == 0:
            raise ShapeError("initial", "(P, 2) px", p0.shape)
        if not (max_jump_px > 0 and search_cap_px >= max_jump_px):
            raise ConfigurationError(
                f"need 0 < max_jump_px <= search_cap_px, got {max_jump_px!r}, {search_cap_px!r}"
            )
        self.positions = p0
        self._velocity = np.zeros_like(p0)
        self.lost: np.ndarray = np.where(np.isfinite(p0).all(axis=1), 0, 1 << 20)
        self.max_jump_px = float(max_jump_px)
        self.search_cap_px = float(search_cap_px)
        self._options = {"min_area_px": min_area_px, "max_area_px": max_area_px, "level": level}
        self._cache: dict[tuple[float, float, float], Any] = {}

    def __call__(self, frame: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Track one frame: ((P, 2) px, NaN where not found; (P,) bool valid).

        Raises:
            ShapeError: the frame is not a 2-D image.
        """
        found = detect_blobs(frame, _detector_cache=self._cache, **self._options)
        P = len(self.positions)
        out = np.full((P, 2), np.nan)
        known = self.lost < (1 << 20)
        pred = np.where((self.lost == 0)[:, None], self.positions + self._velocity, self.positions)
        radius = np.minimum(self.max_jump_px * (1 + self.lost), self.search_cap_px)
        taken = np.zeros(len(found), dtype=bool)
        if len(found) and known.any():
            dist = np.linalg.norm(pred[:, None, :] - found[None, :, :], axis=2)
            dist[~known] = np.inf
            for flat in np.argsort(dist, axis=None):
                i, k = divmod(int(flat), len(found))
                d = dist[i, k]
                if not math.isfinite(d):
                    break  # sorted: the rest are unknown tracks
                if d > radius[i] or taken[k] or np.isfinite(out[i, 0]):
                    continue
                out[i], taken[k] = found[k], True
        for j in np.flatnonzero(~known):  # unknown tracks take free blobs
            free = np.flatnonzero(~taken)
            if free.size:
                out[j], taken[free[0]] = found[free[0]], True
        valid = np.isfinite(out).all(axis=1)
        self._velocity = np.where((valid & (self.lost == 0))[:, None], out - self.positions, 0.0)
        self.positions = np.where(valid[:, None], out, self.positions)
        self.lost = np.where(valid, 0, self.lost + 1)
        return out, valid
