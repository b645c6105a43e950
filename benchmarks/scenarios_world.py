"""Per-frame cost of the scenario world: World.step split into highway-env stepping and the
truth extraction (WorldState). Prints figures; asserts nothing.

    .venv/bin/python benchmarks/scenarios_world.py [--frames 600] [--repeats 3] [NAME ...]

The ego is driven by a small truth-fed follower (outside the timed calls) so that it does not
crash into traffic, which would change what is being measured.
"""

from __future__ import annotations

import argparse
import statistics
import time

from scenarios import World, WorldState, load_scenario


def follower_accel(s: WorldState, set_speed_mps: float, time_gap_s: float) -> float:
    a = 0.5 * (set_speed_mps - s.ego.speed_mps)
    lead = s.lead()
    if lead is not None and lead.gap_m < 150.0:
        a = min(a, 0.25 * (lead.gap_m - 5.0 - time_gap_s * s.ego.speed_mps) + 0.6 * lead.vx_mps)
    return max(-8.0, min(2.0, a))


def measure(name: str, frames: int, seed: int) -> tuple[float, float, float, int]:
    """ms per frame: (World.step, ScenarioEnv.step, WorldState build), vehicle count."""
    scenario = load_scenario(name)
    world = World(scenario)
    s = world.reset(seed)
    env_s = state_s = 0.0
    frames = min(frames, world.env.n_frames)
    for _ in range(frames):
        a = follower_accel(s, scenario.ego.set_speed_mps, scenario.ego.time_gap_s)
        t0 = time.perf_counter()
        world.env.step(a)  # what World.step does, split in two
        t1 = time.perf_counter()
        s = world.state()
        t2 = time.perf_counter()
        env_s += t1 - t0
        state_s += t2 - t1
    n_vehicles = len(world.env.road.vehicles)
    return ((env_s + state_s) / frames * 1e3, env_s / frames * 1e3, state_s / frames * 1e3,
            n_vehicles)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("names", nargs="*", default=["twin-adjacent-v1", "dense-highway-v1"])
    parser.add_argument("--frames", type=int, default=600)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    print(f"{'scenario':24s} {'vehicles':>8s} {'World.step':>11s} {'env.step':>9s} "
          f"{'truth':>7s}   (ms per frame, median of {args.repeats} x {args.frames} frames; "
          "vehicles include the ego)")
    for name in args.names:
        runs = [measure(name, args.frames, args.seed) for _ in range(args.repeats)]
        total, env, truth = (statistics.median(r[i] for r in runs) for i in range(3))
        print(f"{name:24s} {runs[0][3]:8d} {total:11.2f} {env:9.2f} {truth:7.2f}")


if __name__ == "__main__":
    main()
