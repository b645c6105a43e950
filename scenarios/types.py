"""Plain ground-truth values handed out by the world: what a radar model or a metric consumes.

Frame (ISO 8855): x forward along the ego's heading, y to the left, angles positive to the
left (counter-clockwise seen from above). The origin is the radar's mounting point, by default
the centre of the ego's front bumper (``WorldConfig.origin_ahead_of_centre_m``). These types do
not depend on highway-env and can be built from a recorded log.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from scenarios.errors import ScenarioError

__all__ = ["TruthObject", "EgoState", "WorldState"]


def _finite(owner: str, names: tuple[str, ...], obj: object) -> None:
    for name in names:
        v = getattr(obj, name)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise ScenarioError(f"the {name!r} parameter of {owner} must be a finite float; "
                                f"got {v!r}")


@dataclass(frozen=True, kw_only=True, slots=True)
class TruthObject:
    """One other vehicle, in the ego frame.

    ``x_m, y_m`` is the centre of its box; ``vx_mps, vy_mps`` its velocity relative to the
    radar (its over-ground velocity minus that of the radar's mounting point, rotated into the
    ego frame), so that ``(x vx + y vy) / hypot(x, y)`` is the range rate a radar measures.
    ``heading_rad`` is relative to the ego's heading. ``speed_mps`` and ``accel_mps2`` are over
    ground (``speed_mps == 0`` for a stopped car). ``along_m`` is the centre-to-centre distance
    along the road's centre line (+ ahead), ``gap_m = |along_m| - (length + ego length) / 2``
    the bumper-to-bumper gap along the road, and ``relative_lane = ego lane - this lane``
    (+1: one lane to the left; highway-env numbers lanes from the left).
    """

    object_id: int  # 1.. in file order for actors, then the traffic
    name: str  # actor id from the file, or "traffic-<n>"
    x_m: float  # [m] box centre, forward
    y_m: float  # [m] box centre, left
    vx_mps: float  # [m/s] relative velocity, forward
    vy_mps: float  # [m/s] relative velocity, left
    heading_rad: float  # [rad] relative to the ego heading, + left, in (-pi, pi]
    length_m: float  # [m]
    width_m: float  # [m]
    speed_mps: float  # [m/s] over ground
    accel_mps2: float  # [m/s^2] over ground, along its heading, applied in the last step
    lane_index: int  # highway-env lane id, 0 = leftmost
    relative_lane: int  # ego lane - lane_index, + to the left
    along_m: float  # [m] along the road from the ego centre to this centre, + ahead
    gap_m: float  # [m] bumper to bumper along the road (negative: overlapping lengthwise)
    behaviour: str  # "idm", "cut_in", "brake", "speed_profile", "stationary" or "traffic"
    crashed: bool  # highway-env's sticky collision flag for this vehicle

    def __post_init__(self) -> None:
        if isinstance(self.object_id, bool) or not isinstance(self.object_id, int):
            raise ScenarioError(f"the 'object_id' parameter of TruthObject must be an int; "
                                f"got {self.object_id!r}")
        _finite("TruthObject", ("x_m", "y_m", "vx_mps", "vy_mps", "heading_rad", "speed_mps",
                                "accel_mps2", "along_m", "gap_m"), self)
        for name in ("length_m", "width_m"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and v > 0 and math.isfinite(v)):
                raise ScenarioError(f"the {name!r} parameter of TruthObject must be a float "
                                    f"> 0; got {v!r}")

    @property
    def range_m(self) -> float:
        """[m] distance from the radar to the box centre."""
        return math.hypot(self.x_m, self.y_m)

    @property
    def azimuth_rad(self) -> float:
        """[rad] bearing of the box centre, + left."""
        return math.atan2(self.y_m, self.x_m)


@dataclass(frozen=True, kw_only=True, slots=True)
class EgoState:
    """The ego's own state. ``world_*`` is its pose in the world with ISO axes (x along the
    road's start direction, y to the left), for plots and logs."""

    speed_mps: float  # [m/s] over ground, >= 0
    accel_mps2: float  # [m/s^2] applied in the last step (after clamping); 0 at reset
    commanded_accel_mps2: float  # [m/s^2] the external command as given
    yaw_rate_radps: float  # [rad/s] + left; mean over the last step (lane curvature at reset)
    lane_index: int  # highway-env lane id, 0 = leftmost
    lateral_offset_m: float  # [m] centre from its lane's centre line, + left
    station_m: float  # [m] along the road's centre line from its start position
    world_x_m: float  # [m]
    world_y_m: float  # [m]
    world_heading_rad: float  # [rad]
    length_m: float  # [m]
    width_m: float  # [m]
    crashed: bool  # highway-env's sticky collision flag

    def __post_init__(self) -> None:
        _finite("EgoState", ("speed_mps", "accel_mps2", "commanded_accel_mps2",
                             "yaw_rate_radps", "lateral_offset_m", "station_m", "world_x_m",
                             "world_y_m", "world_heading_rad"), self)
        if self.speed_mps < 0:
            raise ScenarioError(f"the 'speed_mps' parameter of EgoState must be a float >= 0; "
                                f"got {self.speed_mps!r}")


@dataclass(frozen=True, kw_only=True, slots=True)
class WorldState:
    """The world after a reset or a step.

    ``collisions`` holds the ids of the objects whose box touches or overlaps the ego's box now
    (within 1 cm: highway-env pushes colliding boxes apart until they just touch). They are
    computed from the geometry, not from highway-env's ego-only ``info["crashed"]``. ``done``
    is true once ``time_s`` reaches the scenario's duration.
    """

    frame: int  # policy steps since reset
    time_s: float  # [s] frame / policy frequency
    ego: EgoState
    objects: tuple[TruthObject, ...]
    collisions: tuple[int, ...]
    done: bool

    def __post_init__(self) -> None:
        if isinstance(self.frame, bool) or not isinstance(self.frame, int) or self.frame < 0:
            raise ScenarioError(f"the 'frame' parameter of WorldState must be an int >= 0; "
                                f"got {self.frame!r}")
        object.__setattr__(self, "objects", tuple(self.objects))
        object.__setattr__(self, "collisions", tuple(self.collisions))

    def object(self, object_id: int) -> TruthObject:
        """The object with this id (KeyError if it is not present)."""
        for o in self.objects:
            if o.object_id == object_id:
                return o
        raise KeyError(object_id)

    def named(self, name: str) -> TruthObject:
        """The object with this name (actor id from the file)."""
        for o in self.objects:
            if o.name == name:
                return o
        raise KeyError(name)

    def lead(self) -> TruthObject | None:
        """The nearest object ahead in the ego's lane (by ``along_m``), or None."""
        ahead = [o for o in self.objects if o.relative_lane == 0 and o.along_m > 0]
        return min(ahead, key=lambda o: o.along_m) if ahead else None
