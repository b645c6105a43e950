"""The resolver's model order on vehicles: which splits are one car, which are two?

    .venv/bin/python benchmarks/resolver_model_order.py [--workers 2] [--seeds 100,101,102,103]
        [--frames 400] [--scenarios NAME,...] [--shares 0,0.01,0.02,0.05,0.1]
        [--json out/resolver_model_order.json]

Closed-loop ``off`` runs of library scenarios (the default model: extended vehicles), every
detection inside the field of view resolved offline by the two-source resolver
(:class:`radar.resolve.TwoSourceResolver`, GLRT model order), as ``always`` would. ``off``
runs are used so that every policy's cells come from one trajectory. Cells by truth:

- *single*: one object listed, no overlap (a lone car's cell);
- *pair*: two or more objects listed (an overlap of vehicles); *harmful* when its
  single-source ML angle lies more than ``HARM_ACROSS_M`` across the line of sight from every
  listed object (the phantom between two cars), and *resolved right* when the split's two
  sources lie within ``RIGHT_ACROSS_M`` across of the outermost two objects.

For the splits (the GLRT said two sources) the script prints the cross-range separation of
the two sources, the weaker source's power share, and for the rule of
:class:`radar.order.VehicleModelOrder` (split kept when wider than one outline and the weaker
source has at least a share ``p``) at each ``p`` of ``--shares``: the share of single-car
splits it merges (wanted) and of harmful and right-resolved harmful pair splits it keeps
(wanted). Nothing is asserted; counts are printed with the seed count.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # one BLAS thread per process, before numpy loads

SCENES = ("lead-brake-v1", "stop-and-go-v1", "cut-in-v1", "curve-follow-v1", "merge-v1",
          "cut-out-v1", "stationary-obstacle-v1", "masked-lead-v1", "twin-adjacent-v1",
          "iso-target-discrimination-v1", "dense-highway-v1", "wall-multipath-v1")
HARM_ACROSS_M = 1.0  # [m] an ML angle this far across from every car is a phantom between
RIGHT_ACROSS_M = 1.0  # [m] a split source this close across to its car is on it


def run_one(job: tuple[str, int, int]) -> list[dict]:
    """One ``off`` run; per detection its truth kind and the resolver's split, if any."""
    import numpy as np

    from harness.loop import RunSpec, run_episode
    from harness.loop.perception import run_radar_config
    from radar.resolve import TwoSourceResolver
    from scenarios.registry import load_scenario

    name, seed, frames = job
    marks = []

    def hook(_world, _state, overlay) -> None:
        marks.extend(d for d in overlay.detections
                     if d.snapshot is not None and math.isfinite(d.ml_azimuth_rad))

    scenario = load_scenario(name)
    spec = RunSpec(policy="off", seed=seed, max_frames=frames)
    run_episode(scenario, spec, frame_hook=hook)
    if not marks:
        return []
    resolver = TwoSourceResolver(run_radar_config(scenario, spec).array)
    out = resolver.resolve_many(np.array([d.snapshot for d in marks]),
                                ml_azimuths_rad=np.array([d.ml_azimuth_rad for d in marks]),
                                noise_variances=np.array([d.noise_variance for d in marks]))
    cells = []
    for d, res in zip(marks, out, strict=True):
        n_obj = len(d.truth_points)
        kind = ("single" if n_obj == 1 and not d.overlap else "pair" if n_obj >= 2
                else "other")
        cells.append({
            "scenario": name, "kind": kind, "range_m": d.range_m, "ml_rad": d.ml_azimuth_rad,
            "true_rad": [math.atan2(y, x) for x, y in d.truth_points],
            "angles_rad": [h.azimuth_rad for h in res.angles],
            "powers": [abs(h.amplitude) ** 2 for h in res.angles]})
    return cells


def _across_m(c: dict, a: float, b: float) -> float:
    return abs(c["range_m"] * (math.sin(a) - math.sin(b)))


def classify(cells: list[dict]) -> dict[str, list[dict]]:
    """The splits by truth: single, pair, harmful pair, right-resolved harmful pair."""
    single = [c for c in cells if c["kind"] == "single" and len(c["angles_rad"]) == 2]
    pair = [c for c in cells if c["kind"] == "pair" and len(c["angles_rad"]) == 2]
    harmful = [c for c in pair
               if min(_across_m(c, c["ml_rad"], t) for t in c["true_rad"]) > HARM_ACROSS_M]

    def right(c: dict) -> bool:
        ts = sorted(c["true_rad"], key=math.sin)
        hs = sorted(c["angles_rad"], key=math.sin)
        return (_across_m(c, hs[0], ts[0]) <= RIGHT_ACROSS_M
                and _across_m(c, hs[1], ts[-1]) <= RIGHT_ACROSS_M)

    return {"single": single, "pair": pair, "harmful": harmful,
            "harmful_right": [c for c in harmful if right(c)]}


def kept(c: dict, share: float) -> bool:
    """The rule of radar.order.VehicleModelOrder with min_weaker_share = ``share``."""
    from radar.order import VehicleModelOrder, VehicleOrderConfig
    from radar.resolve import AngleHypothesis

    a, b = (AngleHypothesis(t, 0.0, complex(math.sqrt(p))) for t, p in
            zip(c["angles_rad"], c["powers"], strict=True))
    return VehicleModelOrder(VehicleOrderConfig(min_weaker_share=share)).two_vehicles(
        (a, b), c["range_m"])


def _pct(values: list[float], qs: tuple[float, ...]) -> str:
    import numpy as np

    if not values:
        return "-"
    return " / ".join(f"{v:.2f}" for v in np.percentile(values, qs))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--seeds", default="100,101,102,103")
    parser.add_argument("--frames", type=int, default=400)
    parser.add_argument("--scenarios", default=",".join(SCENES))
    parser.add_argument("--shares", default="0,0.01,0.02,0.05,0.1")
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args()
    seeds = [int(s) for s in args.seeds.split(",")]
    shares = [float(s) for s in args.shares.split(",")]
    jobs = [(s, seed, args.frames) for s in args.scenarios.split(",") for seed in seeds]
    t0 = time.perf_counter()
    print(f"{len(jobs)} off runs ({len(seeds)} seeds: {args.seeds}) on {args.workers} "
          f"worker(s)", flush=True)
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        cells = [c for part in pool.map(run_one, jobs, chunksize=1) for c in part]
    print(f"wall time {time.perf_counter() - t0:.0f} s\n")
    groups = classify(cells)
    n_single = sum(c["kind"] == "single" for c in cells)
    n_pair = sum(c["kind"] == "pair" for c in cells)
    print(f"single-object cells {n_single}, split by the GLRT {len(groups['single'])} "
          f"({len(groups['single']) / max(n_single, 1):.1%}); pair cells {n_pair}, split "
          f"{len(groups['pair'])}; harmful pair splits {len(groups['harmful'])}, of them "
          f"resolved right {len(groups['harmful_right'])}\n")
    print("| splits | n | separation across p10 / p50 / p90 [m] | weaker share p10 / p50 / p90 |")
    print("|---|---|---|---|")
    for name, cs in groups.items():
        seps = [_across_m(c, *c["angles_rad"]) for c in cs]
        weak = [min(c["powers"]) / sum(c["powers"]) for c in cs if sum(c["powers"]) > 0]
        print(f"| {name} | {len(cs)} | {_pct(seps, (10, 50, 90))} | "
              f"{_pct(weak, (10, 50, 90))} |")
    print("\n| rule | single-car splits merged | harmful pair splits kept | "
          "right-resolved harmful kept | all pair splits kept |")
    print("|---|---|---|---|---|")
    doc = {"seeds": seeds, "frames": args.frames, "counts": {k: len(v) for k, v in
                                                             groups.items()}, "rules": {}}

    def frac(cs: list[dict], share: float, want_kept: bool) -> float:
        return sum(kept(c, share) == want_kept for c in cs) / max(len(cs), 1)

    print("| glrt (every split kept) | 0.0% | 100.0% | 100.0% | 100.0% |")
    for share in shares:
        row = {"single_merged": frac(groups["single"], share, False),
               "harmful_kept": frac(groups["harmful"], share, True),
               "harmful_right_kept": frac(groups["harmful_right"], share, True),
               "pair_kept": frac(groups["pair"], share, True)}
        doc["rules"][f"{share:g}"] = row
        print(f"| vehicle, min share {share:g} | {row['single_merged']:.1%} | "
              f"{row['harmful_kept']:.1%} | {row['harmful_right_kept']:.1%} | "
              f"{row['pair_kept']:.1%} |")
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(doc, indent=1), encoding="utf-8")
        print(f"\nwritten {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
