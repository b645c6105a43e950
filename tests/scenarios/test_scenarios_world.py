"""The highway-env world: determinism, ego dynamics, scripted actors, frames, collisions."""

import ast
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scenarios_helpers import idm, make_scenario, run

from scenarios import load_scenario, scenario_names
from scenarios.errors import ScenarioError
from scenarios.schema import (
    ActorSpec,
    BrakeBehaviour,
    CutInBehaviour,
    RoadSpec,
    SpeedProfileBehaviour,
    StationaryBehaviour,
    TrafficSpec,
    speed_profile_at,
)
from scenarios.world import TRAFFIC_CLEARANCE_M, ScenarioEnv, World, WorldConfig

NAMES = scenario_names()
DT_S = 0.05
FRAMES_3S = 60
REPO = Path(__file__).resolve().parents[2]


def trajectory(scenario, seed, frames=FRAMES_3S, accel_mps2=-0.5):
    world = World(scenario)
    return [world.reset(seed)] + run(world, accel_mps2, frames)


# ----------------------------------------------------------------------------------------------
# Determinism


@pytest.mark.parametrize("name", NAMES)
def test_same_seed_gives_bit_identical_truth(name):
    scenario = load_scenario(name)
    a, b = trajectory(scenario, 3), trajectory(scenario, 3)
    assert a == b and repr(a) == repr(b)  # repr also tells -0.0 from 0.0


@pytest.mark.parametrize("name", NAMES)
def test_different_seeds_differ_where_the_scenario_is_random(name):
    scenario = load_scenario(name)
    assert scenario.sample or scenario.traffic  # every library scenario has one of them
    assert trajectory(scenario, 3, frames=5) != trajectory(scenario, 4, frames=5)


def test_a_scenario_without_sample_or_traffic_ignores_the_seed():
    scenario = make_scenario(idm("lead", 1, 40.0, 24.0), idm("left", 0, 20.0, 26.0))
    assert trajectory(scenario, 1) == trajectory(scenario, 2)


def test_reset_restarts_the_same_episode_on_the_same_world():
    world = World(load_scenario("dense-highway-v1"))
    first = [world.reset(9)] + run(world, 0.3, 20)
    again = [world.reset(9)] + run(world, 0.3, 20)
    assert first == again


def _trajectory_digest_script(name: str, seed: int) -> str:
    return ("import hashlib\n"
            "from scenarios import World, load_scenario\n"
            f"w = World(load_scenario({name!r}))\n"
            f"states = [w.reset({seed})] + [w.step(0.2) for _ in range(40)]\n"
            "print(hashlib.sha256(repr(states).encode()).hexdigest())\n")


def test_determinism_holds_across_processes_and_hash_seeds():
    script = _trajectory_digest_script("dense-highway-v1", 5)
    digests = set()
    for hash_seed in ("0", "12345"):
        env = dict(os.environ, PYTHONHASHSEED=hash_seed)
        out = subprocess.run([sys.executable, "-c", script], env=env, cwd=REPO, check=True,
                             capture_output=True, text=True).stdout.strip()
        digests.add(out)
    assert len(digests) == 1


# ----------------------------------------------------------------------------------------------
# The ego


def test_zero_acceleration_keeps_speed_and_lane_on_a_straight_road():
    world = World(make_scenario(ego_speed_mps=27.0))
    states = [world.reset(0)] + run(world, 0.0, 100)
    for s in states:
        assert s.ego.speed_mps == 27.0 and s.ego.accel_mps2 == 0.0
        assert abs(s.ego.lateral_offset_m) < 1e-9 and s.ego.yaw_rate_radps == 0.0


@pytest.mark.parametrize("sim_hz", [20, 100])
def test_external_acceleration_integrates_with_euler(sim_hz):
    world = World(make_scenario(ego_speed_mps=20.0), WorldConfig(simulation_frequency_hz=sim_hz))
    s0 = world.reset(0)
    states = run(world, 1.0, 20)
    assert states[-1].time_s == pytest.approx(1.0)
    assert states[-1].ego.speed_mps == pytest.approx(21.0, abs=1e-6)
    assert all(s.ego.accel_mps2 == 1.0 for s in states)
    # Explicit Euler moves with the speed at the start of each physics frame.
    n = sim_hz
    expected_m = sum(20.0 + k / sim_hz for k in range(n)) / sim_hz
    assert states[-1].ego.station_m - s0.ego.station_m == pytest.approx(expected_m, abs=1e-9)


def test_full_braking_stops_at_zero_and_never_reverses():
    world = World(make_scenario(ego_speed_mps=25.0))
    world.reset(0)
    states = run(world, -100.0, 80)
    assert all(s.ego.speed_mps >= 0.0 for s in states)
    assert states[0].ego.accel_mps2 == -10.0 and states[0].ego.commanded_accel_mps2 == -100.0
    stopped = [s for s in states if s.ego.speed_mps == 0.0]
    assert len(stopped) >= 25 and stopped[0].time_s == pytest.approx(2.5, abs=DT_S)
    assert all(s.ego.accel_mps2 == 0.0 for s in stopped[1:])
    assert states[-1].ego.station_m == pytest.approx(stopped[0].ego.station_m)


def test_speeds_above_highway_envs_40_mps_cap_are_kept():
    road = RoadSpec(lanes=3, length_m=3000.0, speed_limit_mps=50.0)
    world = World(make_scenario(idm("fast", 0, 30.0, 45.0), road=road, ego_speed_mps=45.0))
    world.reset(0)
    s = run(world, 0.0, 40)[-1]
    assert s.ego.speed_mps == 45.0 and s.named("fast").speed_mps == pytest.approx(45.0)


def test_acceleration_is_clamped_to_the_configured_range():
    world = World(make_scenario(ego_speed_mps=20.0),
                  WorldConfig(ego_accel_min_mps2=-8.0, ego_accel_max_mps2=2.0))
    world.reset(0)
    assert world.step(50.0).ego.accel_mps2 == 2.0
    assert world.step(-50.0).ego.accel_mps2 == -8.0


@pytest.mark.parametrize("direction", ["left", "right"])
def test_the_ego_keeps_its_lane_through_a_curve(direction):
    road = RoadSpec(lanes=3, length_m=1000.0, curve_radius_m=500.0, curve_direction=direction,
                    curve_start_m=50.0)
    world = World(make_scenario(road=road, ego_speed_mps=30.0))
    states = [world.reset(0)] + run(world, 0.0, 400)  # 20 s: 550 m of arc
    assert max(abs(s.ego.lateral_offset_m) for s in states) < 0.1
    sign = 1.0 if direction == "left" else -1.0
    on_arc = [s for s in states if s.ego.station_m > 120.0]
    for s in on_arc:
        assert s.ego.yaw_rate_radps == pytest.approx(sign * 30.0 / 500.0, rel=0.02)
    turned = states[-1].ego.world_heading_rad
    assert turned == pytest.approx(sign * (states[-1].ego.station_m - 50.0) / 500.0, abs=0.01)


def test_library_curve_keeps_the_ego_in_lane_and_puts_the_lead_to_the_left():
    world = World(load_scenario("curve-follow-v1"))
    states = [world.reset(1)] + run(world, 0.0, 600)
    assert max(abs(s.ego.lateral_offset_m) for s in states) < 0.1
    assert not any(s.collisions for s in states)
    # Once both are on the left-hand arc, the in-lane lead is ahead and to the left.
    late = states[-1].named("lead")
    assert late.relative_lane == 0 and late.x_m > 0 and late.y_m > 0.5


# ----------------------------------------------------------------------------------------------
# Scripted actors


def test_brake_actor_decelerates_at_its_rate_then_holds_its_speed():
    lead = ActorSpec(id="lead", lane=1, offset_m=60.0, speed_mps=25.0,
                     behaviour=BrakeBehaviour(start_s=2.0, decel_mps2=6.0, until_speed_mps=10.0))
    world = World(make_scenario(lead, ego_lane=0))
    states = [world.reset(0)] + run(world, 0.0, 120)
    v = np.array([s.named("lead").speed_mps for s in states])
    t = np.array([s.time_s for s in states])
    assert np.all(v[t <= 2.0 + 1e-9] == 25.0)
    braking = (t > 2.0 + 1e-9) & (t <= 4.5 + 1e-9)  # 15 m/s at 6 m/s^2 takes 2.5 s
    steps = -np.diff(v)[braking[1:]] / DT_S
    assert steps == pytest.approx(6.0, abs=1e-9)
    assert np.all(v[t > 4.5 + 1e-9] == pytest.approx(10.0, abs=1e-9))
    assert states[50].named("lead").accel_mps2 == pytest.approx(-6.0)


def test_brake_with_a_duration_stops_braking_after_it():
    lead = ActorSpec(id="lead", lane=1, offset_m=60.0, speed_mps=25.0,
                     behaviour=BrakeBehaviour(start_s=1.0, decel_mps2=4.0, duration_s=1.0))
    world = World(make_scenario(lead, ego_lane=0))
    world.reset(0)
    states = run(world, 0.0, 80)
    assert states[-1].named("lead").speed_mps == pytest.approx(21.0, abs=1e-9)


@pytest.mark.parametrize("duration_s", [2.0, 3.0, 5.0])
@pytest.mark.parametrize("speed_mps", [20.0, 30.0])
def test_cut_in_reaches_the_target_lane_within_its_duration(duration_s, speed_mps):
    cutter = ActorSpec(id="cutter", lane=2, offset_m=40.0, speed_mps=speed_mps,
                       behaviour=CutInBehaviour(start_s=1.0, duration_s=duration_s, to_lane=1))
    world = World(make_scenario(cutter, ego_lane=0, ego_speed_mps=speed_mps, length_m=2000.0))
    states = [world.reset(0)] + run(world, 0.0, int((1.0 + duration_s + 3.0) / DT_S))
    # The ego is in lane 0; lane 1 is 4 m to its right (y = -4), lane 2 at y = -8.
    offset = {round(s.time_s, 6): s.named("cutter").y_m + 4.0 for s in states}
    lane = {round(s.time_s, 6): s.named("cutter").lane_index for s in states}
    assert all(abs(offset[t] + 4.0) < 1e-9 for t in offset if t <= 1.0)  # not before start_s
    end = round(1.0 + duration_s, 6)
    assert abs(offset[end]) <= 0.4 * 1.15  # 90 % done (measured 0.90-1.04 x duration_s)
    assert abs(offset[round(1.0 + 0.8 * duration_s, 2)]) > 0.4  # and not much earlier
    assert lane[end] == 1
    last = offset[max(offset)]  # 3 s later: still closing in (exponential tail)
    assert abs(last) < min(abs(offset[end]), 0.15)


def test_merge_actor_ends_in_the_ego_lane():
    world = World(load_scenario("merge-v1"))
    world.reset(2)
    b = world.episode.actor("merger").behaviour
    states = run(world, 0.0, int((b.start_s + b.duration_s + 1.0) / DT_S))
    merger = states[-1].named("merger")
    assert merger.lane_index == world.episode.ego.lane and merger.relative_lane == 0
    assert abs(merger.y_m) < 0.5


def test_stationary_actor_stays_put():
    stopped = ActorSpec(id="stopped", lane=1, offset_m=150.0, speed_mps=0.0,
                        behaviour=StationaryBehaviour())
    world = World(make_scenario(stopped, ego_lane=0))
    states = [world.reset(0)] + run(world, 0.0, 100)
    for s in states:
        o = s.named("stopped")
        assert o.speed_mps == 0.0 and o.vx_mps == pytest.approx(-25.0)
        assert s.ego.station_m + o.along_m == pytest.approx(150.0, abs=1e-9)


def test_speed_profile_actor_follows_its_profile_exactly():
    points = ((0.0, 20.0), (1.0, 20.0), (3.0, 10.0), (4.0, 10.0), (5.0, 14.0))
    lead = ActorSpec(id="lead", lane=1, offset_m=80.0, speed_mps=20.0,
                     behaviour=SpeedProfileBehaviour(points=points))
    world = World(make_scenario(lead, ego_lane=2))
    states = [world.reset(0)] + run(world, 0.0, 120)
    for s in states:
        expected, _ = speed_profile_at(points, 20.0, s.time_s)
        assert s.named("lead").speed_mps == pytest.approx(expected, abs=1e-9)


def test_idm_follower_behind_a_stopped_car_never_reverses():
    stopped = ActorSpec(id="stopped", lane=1, offset_m=120.0, speed_mps=0.0,
                        behaviour=StationaryBehaviour())
    follower = idm("follower", 1, 60.0, 20.0)
    world = World(make_scenario(stopped, follower, ego_lane=0))
    world.reset(0)
    states = run(world, 0.0, 300)
    speeds = [s.named("follower").speed_mps for s in states]
    assert min(speeds) >= 0.0 and speeds[-1] < 0.1
    assert states[-1].named("follower").crashed is False


# ----------------------------------------------------------------------------------------------
# Frames, truth fields, collisions


def test_left_lane_is_positive_y_and_ahead_is_positive_x():
    world = World(make_scenario(idm("left", 0, 30.0, 27.0), idm("right", 2, -20.0, 22.0),
                                idm("lead", 1, 50.0, 24.0)))
    s = world.reset(0)
    left, right, lead = s.named("left"), s.named("right"), s.named("lead")
    # Origin at the ego's front bumper (2.5 m ahead of its centre).
    assert (left.x_m, left.y_m) == pytest.approx((27.5, 4.0))
    assert (right.x_m, right.y_m) == pytest.approx((-22.5, -4.0))
    assert (lead.x_m, lead.y_m) == pytest.approx((47.5, 0.0))
    assert (left.relative_lane, right.relative_lane, lead.relative_lane) == (1, -1, 0)
    assert left.vx_mps == pytest.approx(2.0) and lead.vx_mps == pytest.approx(-1.0)
    assert lead.gap_m == pytest.approx(45.0) and right.gap_m == pytest.approx(15.0)
    assert lead.range_m == pytest.approx(47.5) and left.azimuth_rad > 0 > right.azimuth_rad
    assert s.lead() is lead
    centred = World(make_scenario(idm("lead", 1, 50.0, 24.0)),
                    WorldConfig(origin_ahead_of_centre_m=0.0)).reset(0)
    assert centred.named("lead").x_m == pytest.approx(50.0)


def test_truth_values_are_plain_python_numbers():
    world = World(load_scenario("curve-follow-v1"))
    world.reset(0)
    s = run(world, 0.0, 5)[-1]
    for o in s.objects:
        for name in ("x_m", "y_m", "vx_mps", "vy_mps", "heading_rad", "speed_mps", "along_m",
                     "gap_m"):
            assert type(getattr(o, name)) is float
        assert type(o.object_id) is int and type(o.lane_index) is int


def test_collisions_are_computed_from_the_boxes():
    stopped = ActorSpec(id="stopped", lane=1, offset_m=30.0, speed_mps=0.0,
                        behaviour=StationaryBehaviour())
    world = World(make_scenario(stopped))
    states = [world.reset(0)] + run(world, 0.0, 40)
    hit = [s for s in states if s.collisions]
    assert hit and hit[0].collisions == (1,)
    before = states[states.index(hit[0]) - 1]
    assert before.named("stopped").gap_m > 0
    assert hit[0].time_s == pytest.approx(25.0 / 25.0, abs=DT_S)
    assert hit[-1].ego.crashed and hit[-1].named("stopped").crashed


def test_random_traffic_surrounds_the_ego_without_overlapping_it():
    world = World(load_scenario("dense-highway-v1"))
    s = world.reset(4)
    traffic = [o for o in s.objects if o.behaviour == "traffic"]
    assert 30 <= len(traffic) <= 40
    assert len({o.object_id for o in s.objects}) == len(s.objects)
    assert min(o.along_m for o in traffic) < -50 and max(o.along_m for o in traffic) > 150
    assert all(0 <= o.lane_index < 4 for o in traffic)
    assert all(o.gap_m >= TRAFFIC_CLEARANCE_M - 1e-9 for o in traffic if o.relative_lane == 0)
    assert world.env.road.np_random is not None


def test_traffic_count_zero_adds_nothing():
    s = World(make_scenario(traffic=TrafficSpec(count=0))).reset(0)
    assert s.objects == ()


# ----------------------------------------------------------------------------------------------
# Configuration, API, env


@pytest.mark.parametrize(("kwargs", "message"), [
    (dict(simulation_frequency_hz=30),
     "the 'simulation_frequency_hz' parameter of WorldConfig must be a whole multiple of "
     "policy_frequency_hz = 20; got 30"),
    (dict(simulation_frequency_hz=15),
     "the 'simulation_frequency_hz' parameter of WorldConfig must be a whole multiple of "
     "policy_frequency_hz = 20; got 15"),
    (dict(policy_frequency_hz=0),
     "the 'policy_frequency_hz' parameter of WorldConfig must be an int in [1, 1000]; got 0"),
    (dict(ego_accel_min_mps2=0.0),
     "the 'ego_accel_min_mps2' parameter of WorldConfig must be a float in [-15, 0); got 0.0"),
    (dict(ego_accel_max_mps2=12),
     "the 'ego_accel_max_mps2' parameter of WorldConfig must be a float in (0, 10]; got 12"),
], ids=["non-integer-ratio", "ratio-below-one", "zero-policy", "min-accel", "max-accel"])
def test_world_config_is_validated(kwargs, message):
    with pytest.raises(ScenarioError) as info:
        WorldConfig(**kwargs)
    assert str(info.value) == message


def test_world_api_misuse_raises():
    world = World(make_scenario(duration_s=1.0))
    with pytest.raises(RuntimeError):
        world.step(0.0)
    with pytest.raises(ScenarioError, match="'seed' parameter of World.reset"):
        world.reset(-1)
    world.reset(0)
    with pytest.raises(ScenarioError, match="'ego_accel_mps2' parameter of World.step"):
        world.step(float("nan"))
    states = run(world, 0.0, 20)
    assert [s.done for s in states] == [False] * 19 + [True]
    assert states[-1].time_s == 1.0
    with pytest.raises(RuntimeError):
        world.step(0.0)


def test_scenario_env_is_a_plain_highway_env_with_trivial_observation():
    env = ScenarioEnv(load_scenario("curve-follow-v1"))
    obs, info = env.reset(seed=1)
    assert obs.shape == (1,) and not obs.any()
    assert env.action_space.shape == (1,)
    assert (env.action_space.low[0], env.action_space.high[0]) == (-10.0, 5.0)
    assert env.road.neighbour_vehicles_connected_lanes  # straight run-in + arc
    assert (env.config["simulation_frequency"], env.config["policy_frequency"]) == (20, 20)
    truncated = False
    steps = 0
    while not truncated:
        obs, reward, terminated, truncated, info = env.step(np.array([0.0]))
        steps += 1
        assert reward == 0.0 and not terminated
    assert steps == 600 and env.time == pytest.approx(30.0)


def test_scenarios_imports_none_of_the_other_packages():
    forbidden = {"radar", "tracker", "harness"}
    for path in (REPO / "scenarios").glob("*.py"):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                roots = {a.name.split(".")[0] for a in node.names}
            elif isinstance(node, ast.ImportFrom):
                roots = {(node.module or "").split(".")[0]}
            else:
                continue
            assert not roots & forbidden, f"{path.name} imports {roots & forbidden}"
    script = ("import sys, scenarios\n"
              "light = 'highway_env' not in sys.modules\n"
              "import scenarios.world, scenarios.registry\n"
              "bad = sorted(m for m in sys.modules if m.split('.')[0] in "
              f"{sorted(forbidden)!r})\n"
              "print(light, bad)\n")
    out = subprocess.run([sys.executable, "-c", script], cwd=REPO, check=True,
                         capture_output=True, text=True).stdout.strip()
    assert out == "True []"


@pytest.mark.slow
@pytest.mark.parametrize("name", NAMES)
def test_every_library_scenario_runs_to_the_end(name):
    world = World(load_scenario(name))
    s = world.reset(0)
    while not s.done:
        s = world.step(0.0)
    assert s.time_s == pytest.approx(world.episode.duration_s, abs=DT_S)
    assert math.isfinite(s.ego.station_m)
