"""Automatic stereo-camera placement: two fixed cameras that see a tool point's workspace.

:func:`place_stereo` samples the tool point over joint configurations around ``q0``
(plus any extra world points, such as the target trajectory), bounds the samples by
a sphere, and puts two pinhole cameras on a horizontal arc in front of it, looking at
its centre from ``distance`` m, with the two optical axes ``baseline_deg`` apart (so
depth is observable and a point seen by both has a rank-3 image Jacobian). The
distance and focal length are chosen so that the whole sphere, and hence every
sample, lands inside both images with ``border`` of the half-image to spare.

This is scenario set-up, not control: it reads the model (the truth), as a person
placing cameras around a real robot would look at it. Adaptive tasks never see it.

Example::

    robot = sd.Robot.load("ur5")
    placement = place_stereo(robot, "tool0", q0, extra_points=circle_points)
    cameras = placement.cameras
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from sparedof.checks import as_vector, non_negative, positive
from sparedof.errors import ConfigurationError, NotVisibleError, check_finite

if TYPE_CHECKING:
    from sparedof.camera import PinholeCamera
    from sparedof.robot import Robot

__all__ = ["Placement", "place_stereo", "workspace_samples"]


@dataclass(frozen=True)
class Placement:
    """The result of :func:`place_stereo`.

    Attributes:
        cameras: the two cameras, fixed in the world, left then right.
        center: (3,) centre of the bounding sphere of the samples, world frame, m.
        radius: radius of that sphere, m.
        distance: distance from each camera's optical centre to ``center``, m.
        f: focal length of both cameras, px.
        samples: (S, 3) the world points the placement guarantees inside both images, m.
        min_border_px: smallest distance of any sample's pixel to an image edge, px.
    """

    cameras: tuple[PinholeCamera, PinholeCamera]
    center: np.ndarray
    radius: float
    distance: float
    f: float
    samples: np.ndarray
    min_border_px: float

    def describe(self) -> dict[str, Any]:
        """A JSON-serialisable summary (camera eyes, target, f, sizes), for run metadata."""
        eyes = [c.pose().translation.tolist() for c in self.cameras]
        return {
            "center": self.center.tolist(),
            "radius_m": self.radius,
            "distance_m": self.distance,
            "f_px": self.f,
            "eyes": eyes,
            "names": [c.name for c in self.cameras],
            "min_border_px": self.min_border_px,
        }


def _joint_spread(robot: Robot, spread: float) -> np.ndarray:
    # half-range of the sampling box per joint: ``spread`` (rad or m), but at most a
    # quarter of the joint's range, so prismatic joints of a few cm are not overdriven
    lo = np.asarray(robot.q_min, dtype=float)
    hi = np.asarray(robot.q_max, dtype=float)
    width = np.where(np.isfinite(hi - lo), hi - lo, np.inf)
    return np.minimum(spread, 0.25 * width)


def workspace_samples(
    robot: Robot,
    frame: str,
    q0: Sequence[float] | np.ndarray,
    *,
    offset: Sequence[float] | np.ndarray | None = None,
    spread: float = 0.2,
    samples: int = 128,
    seed: int = 0,
) -> np.ndarray:
    """World positions of a tool point over configurations sampled around ``q0``.

    Each joint is drawn uniformly within ±``spread`` (rad | m, at most a quarter of
    its range) of ``q0`` and clipped to its limits; ``q0`` itself is the first sample.

    Args:
        robot: the robot (a :class:`sparedof.robot.Robot`).
        frame: name of the tool frame.
        q0: (n,) configuration, rad | m.
        offset: (3,) point in the frame, m (default: the frame origin).
        spread: half-width of the sampling box, rad | m, >= 0.
        samples: number of sampled configurations, >= 1.
        seed: random seed (the samples are reproducible).

    Returns:
        (samples, 3) points, world frame, m.

    Raises:
        ShapeError, NonFiniteError, ConfigurationError: on bad arguments.
        FrameNotFound: ``frame`` is not in the model (lists the valid frames).
    """
    q0 = as_vector("q0", q0, robot.nv)
    spread = non_negative("spread (rad | m)", spread)
    samples = positive("samples", samples, integer=True)
    robot.frame_id(frame)  # FrameNotFound before any work
    rng = np.random.default_rng(seed)
    half = _joint_spread(robot, spread)
    lo = np.asarray(robot.q_min, dtype=float)
    hi = np.asarray(robot.q_max, dtype=float)
    out = np.empty((samples, 3))
    for i in range(samples):
        q = q0 if i == 0 else np.clip(q0 + half * rng.uniform(-1.0, 1.0, q0.shape), lo, hi)
        out[i] = robot.frame_position(q, frame, offset)
    return out


def _look_from(center: np.ndarray, azimuth: float, elevation: float, distance: float) -> np.ndarray:
    c = math.cos(elevation)
    direction = np.array(
        [c * math.cos(azimuth), c * math.sin(azimuth), math.sin(elevation)], dtype=float
    )
    return center + distance * direction


def place_stereo(
    robot: Robot,
    frame: str,
    q0: Sequence[float] | np.ndarray,
    *,
    offset: Sequence[float] | np.ndarray | None = None,
    extra_points: Sequence[Sequence[float]] | np.ndarray | None = None,
    spread: float = 0.2,
    samples: int = 128,
    baseline_deg: float = 30.0,
    elevation_deg: float = 20.0,
    distance: float | None = None,
    f: float | None = None,
    width: int = 640,
    height: int = 480,
    border: float = 0.15,
    names: tuple[str, str] = ("cam_left", "cam_right"),
    seed: int = 0,
) -> Placement:
    """Place two fixed cameras that see a tool point around ``q0`` inside both images.

    The cameras look at the centre of the samples' bounding sphere from the side
    facing away from the robot's base (the world origin), ``elevation_deg`` above
    the horizontal, at azimuths ±``baseline_deg``/2 about that direction. With
    neither ``distance`` nor ``f`` given, the distance is at least 0.8 m (so the
    cameras stand clear of the arm) and the focal length fills the image with the
    sphere; with one given, the other is computed; with both, they are checked.

    Args:
        robot: the robot (a :class:`sparedof.robot.Robot`).
        frame: the tool frame.
        q0: (n,) configuration around which to sample, rad | m.
        offset: (3,) the tool point in ``frame``, m (default: the frame origin).
        extra_points: (P, 3) more world points that must be seen, m (e.g. the target).
        spread: half-width of the joint sampling box, rad | m.
        samples: number of sampled configurations.
        baseline_deg: angle between the two cameras as seen from the centre, deg, in (0, 180).
        elevation_deg: height of the cameras above the centre, as an angle, deg, in [-80, 80].
        distance: camera-to-centre distance, m (None: chosen).
        f: focal length, px (None: chosen).
        width: image width, px.
        height: image height, px.
        border: fraction of the half-image kept free at the edges, in [0, 0.9].
        names: the two cameras' names.
        seed: random seed of the sampling.

    Returns:
        The :class:`Placement`.

    Raises:
        ConfigurationError: an argument is out of its domain, or ``distance`` and ``f``
            together cannot frame the samples.
        NotVisibleError: a sample ends outside an image (does not happen for a valid
            geometry; kept as a guard, and names the worst sample).
        FrameNotFound: ``frame`` is not in the model.
    """
    _check_view(baseline_deg, elevation_deg, border, width, height, distance, f)
    pts = workspace_samples(
        robot, frame, q0, offset=offset, spread=spread, samples=samples, seed=seed
    )
    if extra_points is not None:
        extra = np.array(extra_points, dtype=float).reshape(-1, 3)
        check_finite("extra_points", extra)
        pts = np.vstack([pts, extra])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    center = 0.5 * (lo + hi)
    radius = max(float(np.max(np.linalg.norm(pts - center, axis=1))), 0.02)
    half_px = 0.5 * min(int(width), int(height)) * (1.0 - border)
    distance, f = _frame_sphere(radius, half_px, distance, f)
    cams = _stereo_pair(
        center, distance, f, baseline_deg, elevation_deg, int(width), int(height), names
    )
    return Placement(
        cameras=cams,
        center=center,
        radius=radius,
        distance=distance,
        f=f,
        samples=pts,
        min_border_px=_min_border(cams, pts),
    )


def _check_view(
    baseline_deg: float,
    elevation_deg: float,
    border: float,
    width: int,
    height: int,
    distance: float | None,
    f: float | None,
) -> None:
    """ConfigurationError unless every viewing argument of :func:`place_stereo` is in range."""
    if not 0.0 < baseline_deg < 180.0:
        raise ConfigurationError(f"baseline_deg must be in (0, 180) deg, got {baseline_deg}")
    if not -80.0 <= elevation_deg <= 80.0:
        raise ConfigurationError(f"elevation_deg must be in [-80, 80] deg, got {elevation_deg}")
    if not 0.0 <= border <= 0.9:
        raise ConfigurationError(f"border must be in [0, 0.9], got {border}")
    if int(width) < 16 or int(height) < 16:
        raise ConfigurationError(f"image must be at least 16x16 px, got {width}x{height}")
    if distance is not None:
        positive("distance (m)", distance)
    if f is not None:
        positive("f (px)", f)


def _frame_sphere(
    radius: float, half_px: float, distance: float | None, f: float | None
) -> tuple[float, float]:
    """(distance m, f px) so that a sphere of ``radius`` m fills ``half_px`` of the half-image.

    Raises:
        ConfigurationError: the distance is inside the sphere, or the given distance
            and f together cannot frame it.
    """
    if f is None:
        if distance is None:
            min_distance = max(0.8, 2.0 * radius)
            distance = max(min_distance, radius / math.sin(math.atan(half_px / 800.0)))
        if distance <= radius:
            raise ConfigurationError(
                f"distance {distance} m is inside the workspace sphere (radius {radius:.3f} m)"
            )
        # the sphere's silhouette subtends asin(r/D); fill half_px with it
        f = half_px / math.tan(math.asin(radius / distance))
    elif distance is None:
        distance = radius / math.sin(math.atan(half_px / f))
    if radius / distance > math.sin(math.atan(half_px / f)) * (1 + 1e-9):
        raise ConfigurationError(
            f"cameras at {distance} m with f = {f} px cannot frame the workspace "
            f"(sphere of radius {radius:.3f} m); move them back to "
            f"{radius / math.sin(math.atan(half_px / f)):.3f} m or shorten f"
        )
    return float(distance), float(f)


def _stereo_pair(
    center: np.ndarray,
    distance: float,
    f: float,
    baseline_deg: float,
    elevation_deg: float,
    width: int,
    height: int,
    names: tuple[str, str],
) -> tuple[PinholeCamera, PinholeCamera]:
    """Two cameras aimed at ``center``, from the side away from the base (from +x above it)."""
    from sparedof.camera import PinholeCamera

    horizontal = np.array([center[0], center[1]])
    azimuth = math.atan2(horizontal[1], horizontal[0]) if np.hypot(*horizontal) > 0.05 else 0.0
    half_base = math.radians(baseline_deg) / 2.0
    elevation = math.radians(elevation_deg)
    cams = []
    for sign, name in zip((1.0, -1.0), names, strict=True):
        eye = _look_from(center, azimuth + sign * half_base, elevation, distance)
        cams.append(
            PinholeCamera.looking_at(
                eye, center, up=(0.0, 0.0, 1.0), f=f, width=width, height=height, name=name
            )
        )
    return cams[0], cams[1]


def _min_border(cams: Sequence[PinholeCamera], pts: np.ndarray) -> float:
    """Smallest distance of any point's pixel to an image edge, px.

    Raises:
        NotVisibleError: a point lands outside an image (a guard; names the point).
    """
    worst = math.inf
    for cam in cams:
        for p in pts:
            proj = cam.project(p)
            u, v = float(proj.uv[0]), float(proj.uv[1])
            margin = min(u, v, cam.width - u, cam.height - v) if proj.in_front else -math.inf
            if margin <= 0.0:
                raise NotVisibleError(
                    f"placement guard: point {p.round(4).tolist()} m lands at "
                    f"({u:.1f}, {v:.1f}) px in {cam.name} ({cam.width}x{cam.height})"
                )
            worst = min(worst, margin)
    return float(worst)
