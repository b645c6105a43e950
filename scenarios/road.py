"""A RoadSpec as a highway-env road network, with maps between road stations and lanes.

Geometry, in highway-env world coordinates (x along the road's start direction, y to the
*right*, see :mod:`scenarios.frames`):

- the road begins at station ``ROAD_START_M`` (the ego starts at station 0, world x = 0);
- lane ``i`` (0 = leftmost) has its centre line at y = ``i * LANE_WIDTH_M`` on straight parts;
- a curved road is a straight run-in up to ``curve_start_m`` followed by one circular arc whose
  *centre line* (the middle of all lanes) has radius ``curve_radius_m``; each lane is a
  ``CircularLane`` about the same centre, so inner lanes are shorter;
- a merge is a straight road in three segments; the middle one has an extra lane on the right
  (lane id ``lanes``) marked ``forbidden`` so that MOBIL traffic never enters it.

A *station* is a distance along the road's centre line from the ego's start position. On an
arc, a lane's own longitudinal coordinate is the station scaled by ``lane radius / centre
radius``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from highway_env.road.lane import AbstractLane, CircularLane, LineType, StraightLane
from highway_env.road.road import LaneIndex, RoadNetwork

from scenarios.errors import ScenarioError
from scenarios.schema import LANE_WIDTH_M, ROAD_START_M, RoadSpec

__all__ = ["RoadGeometry", "Segment"]


@dataclass(frozen=True)
class Segment:
    """One edge of the network: its nodes, station span and lanes."""

    from_node: str
    to_node: str
    station_start_m: float
    station_end_m: float
    lanes: int  # lane ids 0 .. lanes - 1
    radius_m: float | None  # centre-line radius of an arc; None: straight
    left_turn: bool = False  # arcs only: turns to the driver's left


def _line_types(i: int, n: int) -> list[int]:
    # As highway-env's straight_road_network: solid outer edges, dashed between lanes.
    return [LineType.CONTINUOUS_LINE if i == 0 else LineType.STRIPED,
            LineType.CONTINUOUS_LINE if i == n - 1 else LineType.NONE]


class RoadGeometry:
    """The network of one RoadSpec and the station maps. Build once per episode."""

    def __init__(self, spec: RoadSpec) -> None:
        self.spec = spec
        self.network = RoadNetwork()
        n, w, vmax = spec.lanes, LANE_WIDTH_M, spec.speed_limit_mps
        self._y_mid_m = (n - 1) * w / 2  # [m] hw y of the road's centre line
        segments: list[Segment] = []
        if spec.merge is not None:
            m = spec.merge
            spans = [("a", "b", ROAD_START_M, m.start_m, n),
                     ("b", "c", m.start_m, m.end_m, n + 1),
                     ("c", "d", m.end_m, spec.length_m, n)]
            for frm, to, s0, s1, lanes in spans:
                segments.append(Segment(frm, to, s0, s1, lanes, None))
                for i in range(lanes):
                    if i == n:  # the acceleration lane: dashed towards the road, solid edge
                        types, forbidden = [LineType.STRIPED, LineType.CONTINUOUS_LINE], True
                    else:
                        types, forbidden = _line_types(i, n), False
                        if lanes > n and i == n - 1:
                            types = [types[0], LineType.NONE]
                    self.network.add_lane(frm, to, StraightLane(
                        [s0, i * w], [s1, i * w], width=w, line_types=types,
                        forbidden=forbidden, speed_limit=vmax))
        elif spec.curve_radius_m is not None:
            x_c, r = spec.curve_start_m, spec.curve_radius_m
            if x_c > ROAD_START_M:
                segments.append(Segment("a", "b", ROAD_START_M, x_c, n, None))
                for i in range(n):
                    self.network.add_lane("a", "b", StraightLane(
                        [ROAD_START_M, i * w], [x_c, i * w], width=w,
                        line_types=_line_types(i, n), speed_limit=vmax))
            left = spec.curve_direction == "left"
            dphi = (spec.length_m - x_c) / r  # [rad] turned by the arc
            segments.append(Segment("b", "c", x_c, spec.length_m, n, r, left))
            for i in range(n):
                if left:  # centre on the driver's left (hw -y); counter-clockwise in hw
                    center, radius = [x_c, self._y_mid_m - r], r + (i * w - self._y_mid_m)
                    phases, clockwise = (np.pi / 2, np.pi / 2 - dphi), False
                else:
                    center, radius = [x_c, self._y_mid_m + r], r - (i * w - self._y_mid_m)
                    phases, clockwise = (-np.pi / 2, -np.pi / 2 + dphi), True
                self.network.add_lane("b", "c", CircularLane(
                    center, radius, phases[0], phases[1], clockwise=clockwise, width=w,
                    line_types=_line_types(i, n), speed_limit=vmax))
        else:
            segments.append(Segment("a", "b", ROAD_START_M, spec.length_m, n, None))
            for i in range(n):
                self.network.add_lane("a", "b", StraightLane(
                    [ROAD_START_M, i * w], [spec.length_m, i * w], width=w,
                    line_types=_line_types(i, n), speed_limit=vmax))
        self.segments: tuple[Segment, ...] = tuple(segments)
        self._by_nodes = {(s.from_node, s.to_node): s for s in segments}

    @property
    def multi_segment(self) -> bool:
        return len(self.segments) > 1

    def lane(self, index: LaneIndex) -> AbstractLane:
        return self.network.get_lane(index)

    def _scale(self, seg: Segment, lane_id: int) -> float:
        """Lane longitudinal metres per station metre on ``seg``."""
        if seg.radius_m is None:
            return 1.0
        off = lane_id * LANE_WIDTH_M - self._y_mid_m  # [m] + right of the centre line (hw)
        lane_r = seg.radius_m + off if seg.left_turn else seg.radius_m - off
        return lane_r / seg.radius_m

    def locate(self, station_m: float, lane_id: int) -> tuple[LaneIndex, float]:
        """The lane index and lane longitudinal coordinate [m] of ``station_m`` in ``lane_id``."""
        for seg in self.segments:
            last = seg is self.segments[-1]
            if seg.station_start_m <= station_m and (station_m < seg.station_end_m or last):
                if lane_id >= seg.lanes:
                    raise ScenarioError(f"lane {lane_id} does not exist at station "
                                        f"{station_m:g} m")
                s = (station_m - seg.station_start_m) * self._scale(seg, lane_id)
                return (seg.from_node, seg.to_node, lane_id), s
        raise ScenarioError(f"station {station_m:g} m is not on the road "
                            f"[{ROAD_START_M:g}, {self.spec.length_m:g}]")

    def pose(self, station_m: float, lane_id: int) -> tuple[np.ndarray, float, LaneIndex]:
        """hw world position (2,) [m], hw heading [rad] and lane index of a lane centre point."""
        index, s = self.locate(station_m, lane_id)
        lane = self.network.get_lane(index)
        return lane.position(s, 0.0), float(lane.heading_at(s)), index

    def station(self, index: LaneIndex, position: np.ndarray) -> tuple[float, float]:
        """Station [m] and hw lateral offset [m] (+ right) of ``position`` on lane ``index``."""
        seg = self._by_nodes[index[0], index[1]]
        s, lat = self.network.get_lane(index).local_coordinates(position)
        return float(seg.station_start_m + s / self._scale(seg, index[2])), float(lat)

    def curvature_hw(self, index: LaneIndex) -> float:
        """Signed curvature [1/m] of lane ``index`` in hw convention (+ turning right)."""
        seg = self._by_nodes[index[0], index[1]]
        if seg.radius_m is None:
            return 0.0
        lane_r = seg.radius_m * self._scale(seg, index[2])
        return float(-1.0 / lane_r if seg.left_turn else 1.0 / lane_r)
