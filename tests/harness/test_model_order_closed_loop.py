"""The vehicle model order in closed loop: a lone car followed through the resolver is one
track (the physical outcome the order=vehicle key exists for)."""

from harness.loop import RunSpec, run_episode
from harness.loop.metrics import episode_metrics
from scenarios.registry import load_scenario


def test_a_lone_lead_resolved_every_frame_stays_one_track():
    """lead-brake-v1, seed 0, 300 frames (15 s), the resolver on every detection: with the
    GLRT model order the lone lead's splits make 3 false tracks and 10 ID switches; with the
    vehicle model order 1 and 0 (off: 0 and 1). Same seed, same result: these counts are
    deterministic, so the bound below is a regression guard, not a statistical claim
    (30 seeds across the library: README, "Where the evidence stands")."""
    scenario = load_scenario("lead-brake-v1")

    def tracking(policy: str) -> int:
        m = episode_metrics(run_episode(scenario, RunSpec(policy=policy, seed=0,
                                                          max_frames=300)))
        return m["false_tracks"] + m["id_switches"]

    assert tracking("always") >= 5  # the failure the order removes (13 with this seed)
    assert tracking("always+order=vehicle") <= 2  # 1 with this seed
