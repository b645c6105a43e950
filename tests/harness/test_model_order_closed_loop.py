"""The vehicle model order in closed loop: a lone car followed through the resolver is one
track (the physical outcome the order=vehicle key exists for)."""

import pytest

from harness.loop import RunSpec, run_episode
from harness.loop.metrics import episode_metrics
from scenarios.registry import load_scenario


def test_a_lone_lead_resolved_every_frame_stays_one_track():
    """lead-brake-v1, seed 0, 300 frames (15 s), the resolver on every detection: with the
    GLRT model order the lone lead's splits make 3 false tracks and 10 ID switches; with the
    vehicle model order 0 and 1 (off: 0 and 1). Same seed, same result: these counts are
    deterministic, so the bound below is a regression guard, not a statistical claim
    (30 seeds across the library: README, "Where the evidence stands")."""
    scenario = load_scenario("lead-brake-v1")

    def tracking(policy: str) -> int:
        m = episode_metrics(run_episode(scenario, RunSpec(policy=policy, seed=0,
                                                          max_frames=300)))
        return m["false_tracks"] + m["id_switches"]

    assert tracking("always") >= 5  # the failure the order removes (13 with this seed)
    assert tracking("always+order=vehicle") <= 2  # 1 with this seed (0 + 1)


@pytest.mark.parametrize(("folder", "chains"), [
    ("order", {"verify+order=vehicle+memory=on", "always+order=vehicle"}),
    ("merge", {"verify+order=vehicle+memory=on",
               "verify+order=vehicle+merge=dominant+memory=on"}),
])
def test_the_development_suite_keeps_clear_of_the_evaluation_seeds(folder, chains):
    """The share of radar.order (examples/order/dev.toml) and its merge rule
    (examples/merge/dev.toml) were chosen on development seeds; the README evaluates on
    acc-core seeds 0-29, which a development suite must not touch."""
    from pathlib import Path

    from harness.sweeps.suites import load_suite

    dev = load_suite(Path(__file__).resolve().parents[2] / "examples" / folder / "dev.toml")
    assert not set(dev.seeds) & set(range(30))
    assert chains <= set(dev.policies)
