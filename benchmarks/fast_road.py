"""Per-frame cost of highway-env stepping with the stock Road and with
scenarios.fast_road.IndexedRoad, at several vehicle counts. Prints figures; asserts nothing.

    .venv/bin/python benchmarks/fast_road.py [--frames 200] [--repeats 5] [--counts 10 25 50 100]

Scenario: dense-highway-v1 with its traffic count set so that the road holds the requested
number of vehicles (the ego included). Each repeat builds both worlds afresh, then times
``ScenarioEnv.step`` (one 20 Hz physics frame, trivial observation) for the same seed, the
same ego accelerations, stock and fast interleaved so that machine drift hits both. The ego
is a small truth-fed follower computed outside the timed calls, so that it does not ram the
traffic (a crash changes what is measured). Reported: medians over repeats of ms per frame,
their ratio, and the growth exponent k of a log-log fit ms ~ vehicles^k. Every repeat also
checks that both roads ended in bit-identical states.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import statistics
import time

import numpy as np
from scenarios_world import follower_accel  # the same follower as the world benchmark

from scenarios import Scenario, World, WorldConfig, load_scenario


def scenario_with(vehicles: int, base: Scenario, seed: int) -> Scenario:
    """``base`` with the traffic count that puts exactly ``vehicles`` cars (ego included) on
    the road at reset (the generator skips cars too close to the ego, so search upwards)."""
    for count in range(vehicles - 1, 2 * vehicles + 10):
        s = dataclasses.replace(base, traffic=dataclasses.replace(base.traffic, count=count))
        world = World(s, WorldConfig(fast_road=False))
        world.reset(seed)
        if len(world.env.road.vehicles) >= vehicles:
            return s
    raise RuntimeError(f"could not place {vehicles} vehicles")


def state_of(world: World) -> tuple:
    vs = world.env.road.vehicles
    return (np.array([v.position for v in vs]), np.array([v.heading for v in vs]),
            np.array([v.speed for v in vs]), [v.lane_index for v in vs],
            np.array([v.crashed for v in vs]))


def run_pair(scenario: Scenario, seed: int, frames: int) -> tuple[float, float, bool, int]:
    """(stock ms/frame, fast ms/frame, identical final state, vehicles crashed)."""
    worlds = [World(scenario, WorldConfig(fast_road=f)) for f in (False, True)]
    states = [w.reset(seed) for w in worlds]
    spent = [0.0, 0.0]
    frames = min(frames, worlds[0].env.n_frames)
    for _ in range(frames):
        # The stock world's truth drives both egos: the two must stay identical anyway.
        a = follower_accel(states[0], scenario.ego.set_speed_mps, scenario.ego.time_gap_s)
        for i, w in enumerate(worlds):
            t0 = time.perf_counter()
            w.env.step(a)
            spent[i] += time.perf_counter() - t0
            states[i] = w.state()
    a, b = (state_of(w) for w in worlds)
    same = all(x == y if isinstance(x, list) else np.array_equal(x, y)
               for x, y in zip(a, b, strict=True))
    crashed = int(a[4].sum())
    return spent[0] / frames * 1e3, spent[1] / frames * 1e3, same, crashed


def growth_exponent(counts: list[int], ms: list[float]) -> float:
    """Slope of log(ms per frame) against log(vehicles), least squares."""
    return float(np.polyfit(np.log(counts), np.log(ms), 1)[0])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--counts", type=int, nargs="+", default=[10, 25, 50, 100])
    parser.add_argument("--frames", type=int, default=200)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    base = load_scenario("dense-highway-v1")
    print(f"dense-highway-v1, seed {args.seed}: ms per frame (ScenarioEnv.step, 20 Hz), median "
          f"of {args.repeats} x {args.frames} frames")
    print(f"{'vehicles':>8s} {'stock':>8s} {'fast':>8s} {'ratio':>6s}  identical  crashed")
    stock_ms, fast_ms = [], []
    for n in args.counts:
        scenario = scenario_with(n, base, args.seed)
        runs = [run_pair(scenario, args.seed, args.frames) for _ in range(args.repeats)]
        s = statistics.median(r[0] for r in runs)
        f = statistics.median(r[1] for r in runs)
        stock_ms.append(s)
        fast_ms.append(f)
        same = "yes" if all(r[2] for r in runs) else "NO"
        print(f"{n:8d} {s:8.2f} {f:8.2f} {s / f:6.2f}  {same:>9s}  {runs[0][3]:7d}")
    if len(args.counts) >= 2 and all(math.isfinite(x) and x > 0 for x in stock_ms + fast_ms):
        print(f"growth exponent (ms ~ vehicles^k): stock k = "
              f"{growth_exponent(args.counts, stock_ms):.2f}, fast k = "
              f"{growth_exponent(args.counts, fast_ms):.2f}")


if __name__ == "__main__":
    main()
