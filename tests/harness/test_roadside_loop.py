"""Road-side rails in the closed loop: the world's rails reach the radar, and ghosts, rail
clutter and the overlaps they make are counted in the metrics."""

from __future__ import annotations

import pytest

from harness.loop import RunSpec, run_episode
from harness.loop.metrics import episode_metrics
from harness.loop.overrides import load_checked_scenario
from harness.loop.perception import radar_roadside
from scenarios.registry import library_dir
from scenarios.world import World
from tracker import TrackerConfig

RAILS = """
[road.guardrail.left]
[road.guardrail.right]
reflection_loss_db = {loss}
"""


def _file(tmp_path, name: str, rails: str) -> str:
    text = (library_dir() / "twin-adjacent-v1.toml").read_text(encoding="utf-8")
    text = text.replace('name = "twin-adjacent-v1"', f'name = "{name}"')
    text = text.replace("speed_limit_mps = 33.33\n", "speed_limit_mps = 33.33\n" + rails)
    path = tmp_path / f"{name}.toml"
    path.write_text(text, encoding="utf-8")
    return str(path)


def test_the_worlds_rails_reach_the_radar_with_the_radar_motion(tmp_path):
    scenario = load_checked_scenario(_file(tmp_path, "railed-v1", RAILS.format(loss=15.0)))
    world = World(scenario)
    state = world.reset(0)
    rails, motion = radar_roadside(state)
    world.close()
    assert [r.points_xy_m.shape[1] for r in rails] == [2, 2]
    left, right = (r.points_xy_m[:, 1] for r in rails)
    assert left.min() > 0 > right.max()  # left rail to the left, right rail to the right
    assert motion.vx_mps == pytest.approx(state.ego.speed_mps, rel=1e-9)
    plain = load_checked_scenario("twin-adjacent-v1")
    world = World(plain)
    assert radar_roadside(world.reset(0)) == ((), None)
    world.close()


def test_rails_add_clutter_and_a_reflective_wall_adds_ghosts_counted_in_the_metrics(tmp_path):
    spec = RunSpec(policy="verify", seed=0, max_frames=60)
    plain = episode_metrics(run_episode(load_checked_scenario("twin-adjacent-v1"), spec))
    rails = run_episode(load_checked_scenario(
        _file(tmp_path, "wall-v1", RAILS.format(loss=2.0))), spec)
    m = episode_metrics(rails)
    for key in ("ghost_detections_per_frame", "clutter_detections_per_frame",
                "self_ghost_overlaps", "clutter_overlaps", "ghost_tracks", "clutter_tracks"):
        assert plain[key] == 0, key
    assert m["clutter_detections_per_frame"] > 1.0  # the posts of two rails
    assert m["self_ghost_overlaps"] + m["ghost_detections_per_frame"] > 0  # a 2 dB wall
    assert sum(f.counts.ghost_detections for f in rails.frames) == \
        round(m["ghost_detections_per_frame"] * len(rails.frames))
    assert any(rails.ghost_points) and any(rails.clutter_points)
    assert m["ghost_tracks"] <= m["false_tracks"] and m["clutter_tracks"] <= m["false_tracks"]


@pytest.mark.parametrize("threshold,most_clutter_tracked", [
    (TrackerConfig().stationary_clutter_max_rcs_dbsm, False),  # the default rule
    (None, True),  # no rule: the tracker tracks the posts
])
def test_the_rails_posts_stay_out_of_the_tracks(tmp_path, threshold, most_clutter_tracked):
    """Physical outcome: with the stationary-clutter rule (apparent RCS from the radar's link
    budget, handed with every measurement) the posts of two W-beam rails make no clutter
    tracks in 200 frames; without it they make many."""
    spec = RunSpec(policy="off", seed=0, max_frames=200,
                   tracker=TrackerConfig(stationary_clutter_max_rcs_dbsm=threshold))
    m = episode_metrics(run_episode(load_checked_scenario(
        _file(tmp_path, "railed-v1", RAILS.format(loss=15.0))), spec))
    assert m["clutter_detections_per_frame"] > 1.0
    if most_clutter_tracked:
        assert m["clutter_tracks"] >= 5
    else:
        assert m["clutter_tracks"] <= 1
