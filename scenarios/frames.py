"""The one place where highway-env's axes become ISO 8855 axes, and world becomes ego frame.

highway-env's world is drawn with y pointing down the screen: a vehicle heading along +x has
+y on its *right*, headings grow clockwise as seen by the driver, and ``lane.local_coordinates``
returns a lateral coordinate that is positive to the right. ISO 8855 has y to the left and
angles positive to the left. So, for every pose, vector, lateral offset and angular rate read
from highway-env::

    x_iso = x_hw,  y_iso = -y_hw,  heading_iso = -heading_hw,  lateral_iso = -lateral_hw

Nothing else in the package flips a sign; :mod:`scenarios.world` calls these functions.
The way back, for drawing ego-frame quantities over highway-env's rendering, is here too:
:func:`from_ego_frame` (ego frame -> ISO world) and :func:`position_to_hw` (ISO world ->
highway-env world).
"""

from __future__ import annotations

import math

__all__ = [
    "pose_from_hw",
    "vector_from_hw",
    "lateral_from_hw",
    "rate_from_hw",
    "wrap_angle",
    "to_ego_frame",
    "from_ego_frame",
    "position_to_hw",
]


def pose_from_hw(x_m: float, y_m: float, heading_rad: float) -> tuple[float, float, float]:
    """A highway-env world pose as an ISO world pose ``(x [m], y [m], heading [rad])``."""
    return x_m, -y_m, -heading_rad


def vector_from_hw(vx: float, vy: float) -> tuple[float, float]:
    """A highway-env world vector (velocity, displacement) in ISO world axes."""
    return vx, -vy


def position_to_hw(x_m: float, y_m: float) -> tuple[float, float]:
    """An ISO world position as a highway-env world position (the inverse of the position
    part of :func:`pose_from_hw`)."""
    return x_m, -y_m


def lateral_from_hw(lateral_m: float) -> float:
    """A highway-env lane lateral coordinate (+ right) as ISO lateral offset [m] (+ left)."""
    return -lateral_m


def rate_from_hw(rate_radps: float) -> float:
    """A highway-env heading rate (+ clockwise as the driver sees it) as ISO yaw rate (+ left)."""
    return -rate_radps


def wrap_angle(angle_rad: float) -> float:
    """``angle_rad`` wrapped into (-pi, pi]."""
    a = math.remainder(angle_rad, 2.0 * math.pi)
    return math.pi if a == -math.pi else a


def to_ego_frame(origin: tuple[float, float, float], origin_velocity: tuple[float, float],
                 position: tuple[float, float], velocity: tuple[float, float],
                 heading_rad: float) -> tuple[float, float, float, float, float]:
    """One object in the ego frame, everything in ISO world axes on input.

    ``origin`` is ``(x [m], y [m], heading [rad])`` of the ego frame (the radar), and
    ``origin_velocity`` the over-ground velocity [m/s] of that point. Returns
    ``(x [m], y [m], vx [m/s], vy [m/s], heading [rad])``: position and heading relative to the
    origin, and the relative velocity (object minus origin) rotated into the ego frame.
    """
    ox, oy, oh = origin
    c, s = math.cos(oh), math.sin(oh)
    dx, dy = position[0] - ox, position[1] - oy
    dvx, dvy = velocity[0] - origin_velocity[0], velocity[1] - origin_velocity[1]
    return (c * dx + s * dy, -s * dx + c * dy, c * dvx + s * dvy, -s * dvx + c * dvy,
            wrap_angle(heading_rad - oh))


def from_ego_frame(origin: tuple[float, float, float],
                   position: tuple[float, float]) -> tuple[float, float]:
    """An ego-frame point ``(x [m], y [m])`` (a detection, a track) as an ISO world position:
    the inverse of the position part of :func:`to_ego_frame` for the same ``origin``
    ``(x [m], y [m], heading [rad])`` of the ego frame, in ISO world axes."""
    ox, oy, oh = origin
    c, s = math.cos(oh), math.sin(oh)
    x, y = position
    return (ox + c * x - s * y, oy + s * x + c * y)
