"""Limits on the joint velocity of the next step, one contract for both resolutions.

Every limit is a :class:`Limit`: at (q, dt, v_prev) it gives a box lb ≤ v ≤ ub on
the joint velocity (``bounds``). ``JointLimits`` (position and velocity),
``VelocityLimit`` and ``AccelerationLimit`` are limits among others; a user-defined
limit subclasses :class:`Limit`. Pass any list of them as ``Stack(limits=...)``.
"""

from __future__ import annotations

from sparedof.limits.acceleration import AccelerationLimit
from sparedof.limits.base import Bounds, Limit, as_limits, combined_bounds
from sparedof.limits.position import JointLimits
from sparedof.limits.velocity import VelocityLimit

__all__ = [
    "AccelerationLimit",
    "Bounds",
    "JointLimits",
    "Limit",
    "VelocityLimit",
    "as_limits",
    "combined_bounds",
]
