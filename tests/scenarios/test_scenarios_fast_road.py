"""scenarios.fast_road.IndexedRoad against stock highway-env: bit-identical trajectories,
neighbour searches, close-object searches and collision handling."""

import copy
import dataclasses

import numpy as np
import pytest
from highway_env.road.road import Road
from highway_env.vehicle.kinematics import Vehicle
from highway_env.vehicle.objects import Landmark, Obstacle

from scenarios import load_scenario, scenario_names
from scenarios.errors import ScenarioError
from scenarios.fast_road import IndexedRoad
from scenarios.road import RoadGeometry
from scenarios.world import World, WorldConfig

FRAMES_10S = 200  # 10 s at 20 Hz
DT_S = 0.05


@pytest.fixture(autouse=True)
def index_everything(monkeypatch):
    """Library scenarios have 4 vehicles, under the size at which IndexedRoad switches to the
    stock code: force the index and the vectorised paths on, so that they are what is tested."""
    monkeypatch.setattr(IndexedRoad, "MIN_INDEXED_OBJECTS", 0)


# ----------------------------------------------------------------------------------------------
# Trajectories


def snapshot(road):
    """Every vehicle's state as arrays (compared with np.array_equal: bit for bit, except that
    it does not tell -0.0 from 0.0; the WorldState repr comparison does)."""
    vs = road.vehicles
    return {
        "position": np.array([v.position for v in vs]),
        "heading": np.array([v.heading for v in vs], dtype=np.float64),
        "speed": np.array([v.speed for v in vs], dtype=np.float64),
        "steering": np.array([v.action["steering"] for v in vs], dtype=np.float64),
        "acceleration": np.array([v.action["acceleration"] for v in vs], dtype=np.float64),
        "crashed": np.array([v.crashed for v in vs]),
        "lane_index": [tuple(v.lane_index) for v in vs],
        "target_lane_index": [tuple(v.target_lane_index) for v in vs],
    }


def assert_same(a, b, where):
    assert a.keys() == b.keys()
    for key in a:
        if isinstance(a[key], list):
            assert a[key] == b[key], f"{key} differs {where}"
        else:
            assert a[key].shape == b[key].shape and np.array_equal(a[key], b[key]), \
                f"{key} differs {where}"


def compare_runs(scenario, seed, accels):
    """Step a stock-road and a fast-road world with the same ego accelerations [m/s^2] and
    compare them at every frame; returns how many vehicles had crashed at the end."""
    stock = World(scenario, WorldConfig(fast_road=False))
    fast = World(scenario, WorldConfig(fast_road=True))
    s_stock, s_fast = stock.reset(seed), fast.reset(seed)
    assert type(stock.env.road) is Road and type(fast.env.road) is IndexedRoad
    assert repr(s_stock) == repr(s_fast)
    for frame, a in enumerate(accels, start=1):
        s_stock, s_fast = stock.step(a), fast.step(a)
        assert_same(snapshot(stock.env.road), snapshot(fast.env.road),
                    f"at frame {frame} ({scenario.name}, seed {seed})")
        assert repr(s_stock) == repr(s_fast), f"WorldState differs at frame {frame}"
        if s_stock.done:
            break
    return sum(v.crashed for v in fast.env.road.vehicles)


def random_accels(seed, frames=FRAMES_10S):
    return np.random.default_rng(1000 + seed).uniform(-3.0, 2.0, frames).tolist()


@pytest.mark.parametrize("name, seeds", [("dense-highway-v1", (0, 3)),
                                         ("merge-v1", (0, 1, 2)),
                                         ("curve-follow-v1", (0, 1, 2))])
def test_trajectories_are_bit_identical_to_stock(name, seeds):
    scenario = load_scenario(name)
    for seed in seeds:
        compare_runs(scenario, seed, random_accels(seed))


@pytest.mark.parametrize("name", ["lead-brake-v1", "stationary-obstacle-v1"])
def test_trajectories_with_collisions_are_bit_identical_to_stock(name):
    # Full throttle into the lead: the ego crashes, so impacts and crash braking are compared.
    crashed = compare_runs(load_scenario(name), 0, [5.0] * FRAMES_10S)
    assert crashed >= 2


def test_dense_traffic_rammed_by_the_ego_is_bit_identical_to_stock():
    crashed = compare_runs(load_scenario("dense-highway-v1"), 1, [5.0] * FRAMES_10S)
    assert crashed >= 2


def test_the_default_size_threshold_keeps_results_identical(monkeypatch):
    monkeypatch.setattr(IndexedRoad, "MIN_INDEXED_OBJECTS", 8)  # as shipped: 4 cars -> stock
    compare_runs(load_scenario("merge-v1"), 4, random_accels(4, 60))
    scenario = load_scenario("dense-highway-v1")  # 41 cars -> indexed
    small = dataclasses.replace(scenario, traffic=dataclasses.replace(scenario.traffic,
                                                                      count=12))
    compare_runs(small, 2, random_accels(2, 60))


@pytest.mark.slow
@pytest.mark.parametrize("name", scenario_names())
def test_every_library_scenario_is_bit_identical_to_stock_for_its_whole_duration(name):
    scenario = load_scenario(name)
    frames = int(round(scenario.duration_s * 20))
    for seed in range(4):
        compare_runs(scenario, seed, random_accels(seed, frames))


@pytest.mark.slow
@pytest.mark.parametrize("count", [60, 100])
def test_heavy_traffic_is_bit_identical_to_stock(count):
    scenario = load_scenario("dense-highway-v1")
    heavy = dataclasses.replace(scenario, traffic=dataclasses.replace(scenario.traffic,
                                                                      count=count))
    for seed in range(2):
        compare_runs(heavy, seed, random_accels(seed))


# ----------------------------------------------------------------------------------------------
# Neighbour and close-object searches on random layouts


def random_layout(name, seed, connected=None):
    """A stock Road and an IndexedRoad sharing the same network, vehicles and objects.

    Vehicles are spread over every segment, many close to segment boundaries, with lateral
    offsets up to 3 m (between lanes, so on two lanes at once for stock's 1 m margin), some on
    a 1 m station grid or at copied positions (exact ties), plus obstacles and a landmark."""
    rng = np.random.default_rng(seed)
    geo = RoadGeometry(load_scenario(name).road)
    connected = geo.multi_segment if connected is None else connected
    stock = Road(network=geo.network, np_random=np.random.default_rng(0),
                 neighbour_vehicles_connected_lanes=connected)
    boundaries = [s.station_start_m for s in geo.segments[1:]]
    vehicles = []
    for _ in range(int(rng.integers(0, 26))):
        if boundaries and rng.random() < 0.5:
            station = float(rng.choice(boundaries) + rng.uniform(-8.0, 8.0))
        else:
            station = float(rng.uniform(-50.0, 400.0))
        if rng.random() < 0.3:
            station = float(np.round(station))
        seg = next(s for s in reversed(geo.segments) if s.station_start_m <= station)
        lane_id = int(rng.integers(seg.lanes))
        index, s = geo.locate(station, lane_id)
        lateral = float(rng.uniform(-3.0, 3.0)) if rng.random() < 0.5 else 0.0
        position = geo.lane(index).position(s, lateral)
        if vehicles and rng.random() < 0.1:
            position = vehicles[int(rng.integers(len(vehicles)))].position.copy()
        heading = float(geo.lane(index).heading_at(s) + rng.normal(0.0, 0.05))
        vehicles.append(Vehicle(stock, position, heading, float(rng.uniform(0.0, 30.0))))
    objects = []
    for kind in (Obstacle, Obstacle, Landmark):
        index, s = geo.locate(float(rng.uniform(0.0, 300.0)), 0)
        objects.append(kind(stock, geo.lane(index).position(s, 0.0)))
    stock.vehicles, stock.objects = vehicles, objects
    fast = IndexedRoad(network=geo.network, vehicles=vehicles, road_objects=objects,
                       np_random=np.random.default_rng(0),
                       neighbour_vehicles_connected_lanes=connected)
    return geo, stock, fast


def all_lane_indexes(geo):
    return [(s.from_node, s.to_node, i) for s in geo.segments for i in range(s.lanes)]


def probes(geo, stock, rng):
    """The road's own vehicles plus two outsiders (not in the vehicle list)."""
    extra = []
    for _ in range(2):
        index, s = geo.locate(float(rng.uniform(0.0, 300.0)), 0)
        extra.append(Vehicle(stock, geo.lane(index).position(s, float(rng.uniform(-2, 6))), 0.0))
    return stock.vehicles + extra


@pytest.mark.parametrize("name", ["curve-follow-v1", "merge-v1", "dense-highway-v1"])
@pytest.mark.parametrize("connected", [None, False])
def test_neighbour_vehicles_match_stock_on_random_layouts(name, connected):
    seen = 0
    for seed in range(12):
        geo, stock, fast = random_layout(name, seed, connected)
        rng = np.random.default_rng(seed)
        lanes = [None] + all_lane_indexes(geo)
        with fast.frozen():
            assert fast._index is not None
            for v in probes(geo, stock, rng):
                for lane_index in lanes:
                    want = stock.neighbour_vehicles(v, lane_index)
                    got = fast.neighbour_vehicles(v, lane_index)
                    assert got[0] is want[0] and got[1] is want[1], (seed, lane_index)
                    seen += sum(w is not None for w in want)
        assert fast._index is None
    assert seen > 500  # the layouts are not empty


def test_neighbour_vehicles_keep_stock_tie_rules():
    # Four cars at exactly the same station of lane 1 (two of them at the same point) and one
    # probe between them: stock keeps the last of equal fronts and the first of equal rears.
    geo, stock, fast = random_layout("dense-highway-v1", 0)
    lane = geo.lane(("a", "b", 1))
    cars = [Vehicle(stock, lane.position(s, lat), 0.0) for s, lat in
            [(100.0, 0.0), (100.0, 0.5), (100.0, 0.5), (90.0, -0.5), (90.0, 0.0), (95.0, 0.0)]]
    stock.vehicles = fast.vehicles = cars
    with fast.frozen():
        for probe in cars + [Vehicle(stock, lane.position(100.0, 0.0), 0.0)]:
            want = stock.neighbour_vehicles(probe)
            got = fast.neighbour_vehicles(probe)
            assert got[0] is want[0] and got[1] is want[1]
    assert stock.neighbour_vehicles(cars[5]) == (cars[2], cars[3])


@pytest.mark.filterwarnings("ignore:invalid value encountered:RuntimeWarning")  # stock's dot
def test_neighbour_vehicles_with_non_finite_positions_match_stock():
    geo, stock, fast = random_layout("merge-v1", 5)
    odd = [Vehicle(stock, np.array([np.nan, 4.0]), 0.0), Vehicle(stock, np.array([np.inf, 0.0]))]
    stock.vehicles = fast.vehicles = stock.vehicles + odd
    with fast.frozen():
        for v in stock.vehicles:
            for lane_index in [None] + all_lane_indexes(geo):
                want = stock.neighbour_vehicles(v, lane_index)
                got = fast.neighbour_vehicles(v, lane_index)
                assert got[0] is want[0] and got[1] is want[1]


def same_objects(got, want):
    return len(got) == len(want) and all(a is b for a, b in zip(got, want, strict=True))


@pytest.mark.parametrize("name", ["curve-follow-v1", "merge-v1"])
def test_close_objects_to_matches_stock(name):
    for seed in range(6):
        geo, stock, fast = random_layout(name, seed)
        rng = np.random.default_rng(seed)
        for v in probes(geo, stock, rng):
            for distance in (0.0, 15.0, 60.0, 500.0):
                for kwargs in ({}, {"count": 3}, {"see_behind": False, "sort": False},
                               {"vehicles_only": True, "count": 5}):
                    want = stock.close_objects_to(v, distance, **kwargs)
                    got = fast.close_objects_to(v, distance, **kwargs)
                    assert same_objects(got, want), (seed, distance, kwargs)
                want = stock.close_vehicles_to(v, 60.0, count=4, see_behind=False)
                got = fast.close_vehicles_to(v, 60.0, count=4, see_behind=False)
                assert same_objects(got, want), seed


def test_copies_of_a_frozen_road_carry_no_index():
    _, _, fast = random_layout("merge-v1", 1)
    with fast.frozen():
        assert copy.deepcopy(fast)._index is None


# ----------------------------------------------------------------------------------------------
# Collisions


def crowded_road(road_class, seed, n=30):
    """``n`` vehicles in a 60 m x 12 m patch (many overlaps), random speeds (some negative),
    headings and actions, plus two obstacles and a landmark."""
    rng = np.random.default_rng(seed)
    geo = RoadGeometry(load_scenario("dense-highway-v1").road)
    road = road_class(network=geo.network, np_random=np.random.default_rng(0))
    for _ in range(n):
        v = Vehicle(road, [rng.uniform(0.0, 60.0), rng.uniform(0.0, 12.0)],
                    rng.uniform(-0.5, 0.5), rng.uniform(-5.0, 30.0))
        v.act({"steering": rng.uniform(-0.1, 0.1), "acceleration": rng.uniform(-5.0, 3.0)})
        road.vehicles.append(v)
    for kind in (Obstacle, Obstacle, Landmark):
        road.objects.append(kind(road, [rng.uniform(0.0, 60.0), rng.uniform(0.0, 12.0)]))
    return road


def collision_state(road):
    objs = road.vehicles + road.objects
    return {
        "position": np.array([o.position for o in objs]),
        "crashed": np.array([o.crashed for o in objs]),
        "hit": np.array([o.hit for o in objs]),
        "impact": [None if o.impact is None else o.impact.tolist() for o in objs],
    }


@pytest.mark.parametrize("seed", range(6))
def test_collision_handling_matches_stock_in_crowds(seed):
    stock, fast = crowded_road(Road, seed), crowded_road(IndexedRoad, seed)
    crashed = 0
    for frame in range(5):
        stock.step(DT_S)
        fast.step(DT_S)
        a, b = collision_state(stock), collision_state(fast)
        for key in ("position", "crashed", "hit"):
            assert np.array_equal(a[key], b[key]), (key, frame)
        assert a["impact"] == b["impact"], frame
        crashed = int(a["crashed"].sum())
    assert crashed > 5


def test_classes_with_their_own_collision_check_get_every_stock_call():
    calls = {Road: [], IndexedRoad: []}

    class Recording(Vehicle):
        def _is_colliding(self, other, dt):
            calls[type(self.road)].append((id_of[id(self)], id_of[id(other)]))
            return super()._is_colliding(other, dt)

    roads = {}
    for cls in (Road, IndexedRoad):
        road = crowded_road(cls, 7, n=12)
        # Every third vehicle records the calls it makes as the pair's first vehicle.
        road.vehicles = [Recording.create_from(v) if k % 3 == 0 else v
                         for k, v in enumerate(road.vehicles)]
        for v in road.vehicles:
            v.action = {"steering": 0.0, "acceleration": 0.0}
        roads[cls] = road
    for road in roads.values():
        id_of = {id(o): k for k, o in enumerate(road.vehicles + road.objects)}
        road.step(DT_S)
    n, n_objects = len(roads[Road].vehicles), len(roads[Road].objects)
    every_pair = sum(n - 1 - k + n_objects for k in range(0, n, 3))
    assert calls[IndexedRoad] == calls[Road] and len(calls[Road]) == every_pair


# ----------------------------------------------------------------------------------------------
# Configuration


def test_world_config_switch():
    scenario = load_scenario("twin-adjacent-v1")
    assert WorldConfig().fast_road is True
    world = World(scenario)
    world.reset(0)
    assert type(world.env.road) is IndexedRoad
    world = World(scenario, WorldConfig(fast_road=False))
    world.reset(0)
    assert type(world.env.road) is Road
    with pytest.raises(ScenarioError, match="'fast_road' parameter of WorldConfig must be a "
                                            "bool; got 1"):
        WorldConfig(fast_road=1)
