"""A highway-env ``Road`` that gives bit-identical results to the stock one, faster.

Stock highway-env 1.12.1 spends most of a frame in two O(N^2) searches:

- ``Road.neighbour_vehicles`` (called by every IDM vehicle once or twice per frame, and four
  more times by MOBIL once a second) projects *every* vehicle onto the query lane with
  ``lane.local_coordinates`` and keeps the closest ahead and behind;
- ``Road.step`` calls ``handle_collisions`` for every pair, and each call computes a norm.

:class:`IndexedRoad` removes both without changing any arithmetic that reaches the result.

Neighbour index (exact by construction)
---------------------------------------
Vehicle positions do not change during ``Road.act`` (``act`` only chooses actions;
``Road.step`` moves the vehicles), so every projection stock makes during one ``act`` is the
same number each time it is made. While ``act`` runs, :class:`IndexedRoad` therefore keeps a
per-frame index:

1. per lane, lazily: ``lane.local_coordinates(v.position)`` and
   ``lane.on_lane(v.position, s, lat, margin=1)`` for every vehicle and object, by the very
   same calls stock makes (so the same floats and the same on-lane verdicts). Membership comes
   from this geometry, not from ``v.lane_index``: stock counts a vehicle half-way through a lane
   change on both lanes, and so does the index. On ``StraightLane`` and ``CircularLane`` a
   vectorised projection first drops vehicles that are off the lane by more than
   ``PRUNE_REL_TOL`` relative (so certainly off it); the survivors get the exact calls;
2. per query lane index, lazily: the stock ``lanes_offsets`` list (the lane, plus the connected
   next and previous lanes when ``neighbour_vehicles_connected_lanes``), each vehicle's
   coordinate from the *first* lane it is on (stock's ``break``) plus that lane's offset
   (the same addition stock does), sorted by (coordinate, position in stock's iteration order).

A query then bisects the sorted coordinates. Stock's tie rules are kept: the front vehicle is
the *last* one in iteration order among equal coordinates (``s_v <= s_front`` replaces), the
rear vehicle the *first* (``s_v > s_rear`` does not). Only vehicles are returned, never the
coordinates, so no float leaves the index that stock would not have computed itself. Outside
``act`` (an observation, a test, a reward) the stock search runs.

Collision prefilter (exact by construction)
-------------------------------------------
``RoadObject._is_colliding`` returns "no contact" without touching any state when
``norm(other.position - self.position) > (self.diagonal + other.diagonal) / 2 + self.speed *
dt``. The prefilter evaluates that bound for all pairs at once with numpy and skips a pair
only when the distance exceeds the bound by a relative margin of ``PRUNE_REL_TOL`` (far
larger than the few ulp by which a vectorised norm can differ from ``np.linalg.norm``), so
every skipped pair is one whose stock call is a no-op. The remaining pairs are handled by the
stock ``handle_collisions``, in stock order (``i < j`` row by row, then the road objects),
which matters because each call overwrites ``impact``. A vehicle class that overrides
``handle_collisions`` or ``_is_colliding`` has all its pairs handled unfiltered.

``close_objects_to`` / ``close_vehicles_to`` use the same idea: a vectorised distance that
prunes only objects certainly outside ``distance``, then stock's exact predicate and sort.

Below ``IndexedRoad.MIN_INDEXED_OBJECTS`` vehicles + objects the stock code runs (the set-up
costs more than it saves there); either way the results are the same.

Contract: a vehicle's ``act`` must not move vehicles nor add or remove them (true of every
highway-env and scenarios vehicle). Breaking it would make the index stale within that frame.
"""

from __future__ import annotations

import math
from bisect import bisect_left, bisect_right
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from typing import Any

import numpy as np
from highway_env.road.lane import AbstractLane, CircularLane, StraightLane
from highway_env.road.road import LaneIndex, Road
from highway_env.vehicle.objects import Landmark, RoadObject

__all__ = ["IndexedRoad", "PRUNE_REL_TOL"]

# Relative margin [-] a vectorised distance must clear before a pair or object is pruned. A
# numpy sqrt(dx*dx + dy*dy) and np.linalg.norm (BLAS dot, possibly fused) differ by a few ulp
# (~1e-15 relative); 1e-9 leaves six orders of magnitude, and only pairs within a micrometre
# per kilometre of the bound are sent to the exact check that would have been skipped.
PRUNE_REL_TOL = 1e-9
NEIGHBOUR_LANE_MARGIN_M = 1  # [m] stock neighbour_vehicles' on_lane margin (an int there too)

_SortedLane = tuple[list[float], list[RoadObject]]  # coordinates [m] ascending, their objects


def _stock_collision_methods(cls: type) -> bool:
    """Whether ``cls`` uses the stock ``handle_collisions`` and ``_is_colliding``, so that the
    spherical pre-check bound decides when a call is a no-op."""
    return (getattr(cls, "handle_collisions", None) is RoadObject.handle_collisions
            and getattr(cls, "_is_colliding", None) is RoadObject._is_colliding)


def _surely_beyond(distance_m: np.ndarray, bound_m: np.ndarray | float) -> np.ndarray:
    """Elementwise: is the approximate ``distance_m`` [m] larger than ``bound_m`` [m] with a
    margin no rounding can cross? False wherever either is NaN (NaN compares False), which
    keeps those cases for the exact check."""
    margin = PRUNE_REL_TOL * (1.0 + np.abs(distance_m) + np.abs(bound_m))
    with np.errstate(invalid="ignore", over="ignore"):
        return distance_m > bound_m + margin


class _FrameIndex:
    """The lazily built neighbour index of one ``Road.act`` (positions frozen)."""

    def __init__(self, road: IndexedRoad) -> None:
        self.road = road
        # Stock iterates ``self.vehicles + self.objects`` and skips Landmarks; keep that order.
        self.entries: list[RoadObject] = [o for o in road.vehicles + road.objects
                                          if not isinstance(o, Landmark)]
        self.on_lane: dict[int, list[tuple[int, float]]] = {}  # id(lane) -> [(k, s [m])]
        self.lanes: dict[int, AbstractLane] = {}  # keeps the lanes keyed by id alive
        self.sorted: dict[tuple[LaneIndex, bool], _SortedLane | None] = {}
        self._positions: np.ndarray | None = None
        self._positions_built = False

    def positions(self) -> np.ndarray | None:
        """(N, 2) world positions [m] of the entries, or None if they do not form one."""
        if not self._positions_built:
            self._positions_built = True
            try:
                pos = np.array([o.position for o in self.entries], dtype=np.float64)
            except (TypeError, ValueError):
                pos = None
            if pos is not None and pos.shape != (len(self.entries), 2):
                pos = None
            self._positions = pos
        return self._positions

    def candidates(self, lane: AbstractLane) -> Sequence[int]:
        """Entry positions that may be on ``lane`` (margin 1 m): all of them, less those a
        vectorised projection puts off the lane by more than rounding can explain. Only
        the two stock lane types with constant width are pruned."""
        everyone = range(len(self.entries))
        pos = self.positions()
        if pos is None:
            return everyone
        half = lane.width / 2 + NEIGHBOUR_LANE_MARGIN_M  # on_lane's lateral limit [m]
        if type(lane) is StraightLane:
            d = pos - lane.start  # what local_coordinates projects, elementwise as stock
            # Rounding in a two-term dot product is at most a few ulp of |dx| + |dy|.
            tol = PRUNE_REL_TOL * (1.0 + np.abs(d[:, 0]) + np.abs(d[:, 1]))
            with np.errstate(invalid="ignore", over="ignore"):
                lon = d[:, 0] * lane.direction[0] + d[:, 1] * lane.direction[1]
                lat = d[:, 0] * lane.direction_lateral[0] + d[:, 1] * lane.direction_lateral[1]
                off = ((np.abs(lat) > half + tol)
                       | (lon < -lane.VEHICLE_LENGTH - tol)
                       | (lon > lane.length + lane.VEHICLE_LENGTH + tol))
        elif type(lane) is CircularLane:
            d = pos - lane.center
            with np.errstate(invalid="ignore", over="ignore"):
                r = np.sqrt(d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1])
                tol = PRUNE_REL_TOL * (1.0 + r + abs(lane.radius))
                off = np.abs(lane.radius - r) > half + tol  # |lateral| = |radius - r|
        else:
            return everyone
        return np.flatnonzero(~off).tolist()  # NaN compares False: kept for the exact check

    def lane_members(self, lane: AbstractLane) -> list[tuple[int, float]]:
        """(iteration position, longitudinal coordinate [m]) of the entries on ``lane``, with
        stock's own calls and margin."""
        key = id(lane)
        members = self.on_lane.get(key)
        if members is None:
            members = []
            entries = self.entries
            for k in self.candidates(lane):
                o = entries[k]
                s_v, lat_v = lane.local_coordinates(o.position)
                if lane.on_lane(o.position, s_v, lat_v, margin=NEIGHBOUR_LANE_MARGIN_M):
                    members.append((k, s_v))
            self.on_lane[key] = members
            self.lanes[key] = lane
        return members

    def sorted_lane(self, lane_index: LaneIndex) -> _SortedLane | None:
        """The entries seen from ``lane_index`` sorted by (coordinate, iteration position);
        None if a coordinate is NaN (then the caller falls back to the stock search)."""
        key = (lane_index, bool(self.road.neighbour_vehicles_connected_lanes))
        if key in self.sorted:
            return self.sorted[key]
        coordinate: dict[int, float] = {}
        for search_lane, offset in self.road.lanes_offsets(lane_index):
            for k, s_v in self.lane_members(search_lane):
                if k not in coordinate:  # stock: the first lane a vehicle is on wins (break)
                    coordinate[k] = s_v + offset  # stock's ``s_v += offset``, same operands
        if any(math.isnan(s) for s in coordinate.values()):
            table = None
        else:
            # float() of a float64 is exact; sorting by k second keeps stock order in ties.
            items = sorted((float(s), k) for k, s in coordinate.items())
            table = ([s for s, _ in items], [self.entries[k] for _, k in items])
        self.sorted[key] = table
        return table


class IndexedRoad(Road):
    """``highway_env.road.road.Road`` with a per-frame lane-sorted neighbour index and a
    vectorised collision prefilter; same constructor, bit-identical results (see the module
    docstring for why, and for the one contract it relies on)."""

    # Below this many vehicles + objects the index and numpy set-up cost more than they save
    # (measured crossover: about 8), so the stock code runs; results are the same either way.
    MIN_INDEXED_OBJECTS: int = 8

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._index: _FrameIndex | None = None

    # -- copying: an index never outlives the frame it was built in -------------------------

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state["_index"] = None  # e.g. deepcopy in predict_trajectory_constant_speed
        return state

    # -- neighbour search -------------------------------------------------------------------

    @contextmanager
    def frozen(self) -> Iterator[IndexedRoad]:
        """Use the neighbour index inside the block. Positions, the vehicle list and the
        objects must not change inside it. ``act`` runs in such a block."""
        if (self._index is not None  # nested: the outer block already froze the road
                or len(self.vehicles) + len(self.objects) < self.MIN_INDEXED_OBJECTS):
            yield self
            return
        self._index = _FrameIndex(self)
        try:
            yield self
        finally:
            self._index = None

    def act(self) -> None:
        """Decide every vehicle's action (stock order), with the neighbour index active."""
        with self.frozen():
            super().act()

    def lanes_offsets(self, lane_index: LaneIndex) -> list[tuple[AbstractLane, float]]:
        """Stock ``neighbour_vehicles``' search lanes and their offsets [m] into the
        ``lane_index`` frame, in stock order (the lane; then, if connected lanes are on, the
        next lanes and the previous lanes). Copied from highway-env 1.12.1."""
        lane = self.network.get_lane(lane_index)
        lanes_offsets: list[tuple[AbstractLane, float]] = [(lane, 0)]
        if self.neighbour_vehicles_connected_lanes:
            _from, _to, _id = lane_index
            for next_lanes in self.network.graph.get(_to, {}).values():
                if _id < len(next_lanes):
                    lanes_offsets.append((next_lanes[_id], lane.length))
                elif next_lanes:
                    lanes_offsets.append((next_lanes[0], lane.length))
            for to_dict in self.network.graph.values():
                if _from in to_dict:
                    prev_lanes = to_dict[_from]
                    if _id < len(prev_lanes):
                        prev_lane = prev_lanes[_id]
                    elif prev_lanes:
                        prev_lane = prev_lanes[0]
                    else:
                        continue
                    lanes_offsets.append((prev_lane, -prev_lane.length))
        return lanes_offsets

    def neighbour_vehicles(self, vehicle: RoadObject, lane_index: LaneIndex | None = None
                           ) -> tuple[RoadObject | None, RoadObject | None]:
        """The preceding and following vehicle (or object) of ``vehicle`` on ``lane_index``
        (default: its own lane), exactly as stock; by bisection while the road is frozen."""
        index = self._index
        if index is None:
            return super().neighbour_vehicles(vehicle, lane_index)
        lane_index = lane_index or vehicle.lane_index
        if not lane_index:
            return None, None
        # Anything but a (from, to, int id) tuple takes the stock path, errors included.
        if not (isinstance(lane_index, tuple) and len(lane_index) == 3
                and isinstance(lane_index[2], (int, np.integer))
                and not isinstance(lane_index[2], bool)):
            return super().neighbour_vehicles(vehicle, lane_index)
        lane = self.network.get_lane(lane_index)
        s = lane.local_coordinates(vehicle.position)[0]
        if s != s:  # NaN: every stock comparison is False
            return None, None
        table = index.sorted_lane(lane_index)
        if table is None:
            return super().neighbour_vehicles(vehicle, lane_index)
        coords, objs = table
        n = len(coords)
        split = bisect_left(coords, s)  # coords[:split] < s <= coords[split:]

        v_front = None
        p = split
        while p < n and objs[p] is vehicle:
            p += 1
        if p < n:
            # Smallest coordinate >= s; among equal ones stock keeps the last it iterates.
            q = bisect_right(coords, coords[p], p) - 1
            while objs[q] is vehicle:
                q -= 1
            v_front = objs[q]

        v_rear = None
        p = split - 1
        while p >= 0 and objs[p] is vehicle:
            p -= 1
        if p >= 0:
            # Largest coordinate < s; among equal ones stock keeps the first it iterates.
            q = bisect_left(coords, coords[p], 0, p + 1)
            while objs[q] is vehicle:
                q += 1
            v_rear = objs[q]
        return v_front, v_rear

    def close_objects_to(self, vehicle: RoadObject, distance: float, count: int | None = None,
                         see_behind: bool = True, sort: bool = True,
                         vehicles_only: bool = False) -> object:
        """Stock ``close_objects_to`` (``distance`` in m); objects certainly farther than
        ``distance`` are pruned by a vectorised distance before the stock predicate."""
        vehicles = [
            v
            for v in self._maybe_within(self.vehicles, vehicle, distance)
            if np.linalg.norm(v.position - vehicle.position) < distance
            and v is not vehicle
            and (see_behind or -2 * vehicle.LENGTH < vehicle.lane_distance_to(v))
        ]
        obstacles = [
            o
            for o in self._maybe_within(self.objects, vehicle, distance)
            if np.linalg.norm(o.position - vehicle.position) < distance
            and -2 * vehicle.LENGTH < vehicle.lane_distance_to(o)
        ]
        objects_ = vehicles if vehicles_only else vehicles + obstacles
        if sort:
            objects_ = sorted(objects_, key=lambda o: abs(vehicle.lane_distance_to(o)))
        if count:
            objects_ = objects_[:count]
        return objects_

    def _maybe_within(self, objs: Sequence[RoadObject], vehicle: RoadObject, distance: float
                      ) -> Sequence[RoadObject]:
        """``objs`` (in order) less those certainly at >= ``distance`` [m] from ``vehicle``."""
        if len(objs) < self.MIN_INDEXED_OBJECTS:
            return objs
        try:
            pos = np.array([o.position for o in objs], dtype=np.float64)
            d = np.sqrt(np.sum((pos - np.asarray(vehicle.position, dtype=np.float64)) ** 2,
                               axis=1))
            far = _surely_beyond(d, float(distance))
        except (TypeError, ValueError):  # odd positions or distance: let stock decide
            return objs
        return [o for o, f in zip(objs, far.tolist(), strict=True) if not f]

    # -- collisions -------------------------------------------------------------------------

    def step(self, dt: float) -> None:
        """Stock ``Road.step`` (``dt`` in s): every vehicle steps, then collisions are handled
        pair by pair in stock order, skipping only pairs whose stock call is a no-op."""
        for vehicle in self.vehicles:
            vehicle.step(dt)
        few = len(self.vehicles) + len(self.objects) < self.MIN_INDEXED_OBJECTS
        pairs = None if few else self._collision_pairs(dt)
        if pairs is None:  # few objects, or not vectorisable: the stock loop
            for i, vehicle in enumerate(self.vehicles):
                for other in self.vehicles[i + 1:]:
                    vehicle.handle_collisions(other, dt)
                for other in self.objects:
                    vehicle.handle_collisions(other, dt)
            return
        others = self.vehicles + self.objects
        for i, j in pairs:
            self.vehicles[i].handle_collisions(others[j], dt)

    def _collision_pairs(self, dt: float) -> list[tuple[int, int]] | None:
        """(i, j) index pairs into ``vehicles`` and ``vehicles + objects`` that may collide,
        in stock order; None when the state cannot be put into arrays."""
        vehicles = self.vehicles
        n = len(vehicles)
        if n == 0:
            return []
        others = vehicles + self.objects
        try:
            pos = np.array([o.position for o in others], dtype=np.float64)
            diag = np.array([o.diagonal for o in others], dtype=np.float64)
            reach = np.array([v.speed for v in vehicles], dtype=np.float64) * dt
        except (TypeError, ValueError):
            return None
        if pos.shape != (len(others), 2) or diag.shape != (len(others),):
            return None
        # Stock bound: (self.diagonal + other.diagonal) / 2 + self.speed * dt, self = row.
        bound = (diag[:n, None] + diag[None, :]) / 2 + reach[:, None]
        dx = pos[None, :, 0] - pos[:n, None, 0]
        dy = pos[None, :, 1] - pos[:n, None, 1]
        with np.errstate(over="ignore", invalid="ignore"):
            dist = np.sqrt(dx * dx + dy * dy)
        maybe = ~_surely_beyond(dist, bound)
        # Rows of classes with their own collision methods are never filtered. Looked up per
        # frame, not cached on the road, so that a class patched between frames is seen.
        stock: dict[type, bool] = {}
        for i, v in enumerate(vehicles):
            cls = type(v)
            ok = stock.get(cls)
            if ok is None:
                ok = stock[cls] = _stock_collision_methods(cls)
            if not ok:
                maybe[i, :] = True
        # Stock pairs a vehicle with the vehicles after it only (then with every object).
        maybe[:, :n] &= np.triu(np.ones((n, n), dtype=bool), k=1)
        rows, cols = np.nonzero(maybe)  # row-major: stock's loop order
        return list(zip(rows.tolist(), cols.tolist(), strict=True))
