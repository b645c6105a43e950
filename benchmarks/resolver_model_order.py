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

For the splits (the GLRT said two sources) the script prints the separation of the two
sources across the line of sight, the power the weaker adds
(:func:`radar.order.added_power_shares`), the share pinned on the FOV edge, and for the rule
of :class:`radar.order.VehicleModelOrder` (split kept when the sources are wider apart than
one outline and the weaker adds at least a share ``p``) at each ``p`` of
``--shares``: the share of single-car splits it merges (wanted) and of harmful and
right-resolved harmful pair splits it keeps (wanted), pooled and by range band. Every printed
figure is also in ``--json``. Nothing is asserted; counts are printed with the seed count.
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
RANGE_BANDS_M = ((0.0, 40.0), (40.0, 90.0), (90.0, math.inf))  # [m]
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
            "snapshot": [[float(v.real), float(v.imag)] for v in d.snapshot]})
    return cells


def _across_m(c: dict, a: float, b: float) -> float:
    """Across the line of sight [m] between two azimuths at the cell's range (the chord)."""
    from radar.order import across_los_separation_m

    return across_los_separation_m(c["range_m"], a, b)


def _snapshot(c: dict):
    import numpy as np

    return np.array([complex(re, im) for re, im in c["snapshot"]])


def _added(c: dict) -> float:
    """The weaker source's added power share (radar.order.added_power_shares)."""
    from radar.config import UniformLinearArray
    from radar.order import added_power_shares

    return min(added_power_shares(UniformLinearArray(), _snapshot(c), *c["angles_rad"]))


FOV_EDGE_TOLERANCE_RAD = 1e-6  # [rad] a source this close to +-FOV is on the search's bound


def _on_edge(c: dict) -> bool:
    from radar.config import UniformLinearArray

    edge = math.radians(UniformLinearArray().fov_deg) - FOV_EDGE_TOLERANCE_RAD
    return any(abs(a) >= edge for a in c["angles_rad"])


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
    """The rule of radar.order.VehicleModelOrder with min_added_share = ``share`` (the
    benchmark's cells come from the default array)."""
    from radar.config import UniformLinearArray
    from radar.order import VehicleModelOrder, VehicleOrderConfig
    from radar.resolve import AngleHypothesis

    hyps = tuple(AngleHypothesis(t, 0.0) for t in c["angles_rad"])
    order = VehicleModelOrder(UniformLinearArray(), VehicleOrderConfig(min_added_share=share))
    return order.two_vehicles(hyps, c["range_m"], _snapshot(c))


def _share(x: float) -> str:
    return "-" if not math.isfinite(x) else f"{x:.1%}"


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
    parser.add_argument("--shares", default="0,0.005,0.01,0.02,0.05,0.1")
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
    doc: dict = {"seeds": seeds, "frames": args.frames, "runs": len(jobs),
                 "cells": {"single": n_single, "pair": n_pair},
                 "splits": {k: len(v) for k, v in groups.items()}, "percentiles": {},
                 "rules": {}, "bands": {}}
    print(f"single-object cells {n_single}, split by the GLRT {len(groups['single'])} "
          f"({len(groups['single']) / max(n_single, 1):.1%}); pair cells {n_pair}, split "
          f"{len(groups['pair'])}; harmful pair splits {len(groups['harmful'])}, of them "
          f"resolved right {len(groups['harmful_right'])}\n")
    print("| splits | n | across p10 / p50 / p90 [m] | weaker adds p10 / p50 / p90 | "
          "a source on the FOV edge |")
    print("|---|---|---|---|---|")
    for name, cs in groups.items():
        seps = [_across_m(c, *c["angles_rad"]) for c in cs]
        added = [_added(c) for c in cs]
        edge = sum(_on_edge(c) for c in cs) / len(cs) if cs else math.nan
        doc["percentiles"][name] = {"across_m_p10_p50_p90": _pct(seps, (10, 50, 90)),
                                    "added_share_p10_p50_p90": _pct(added, (10, 50, 90)),
                                    "fov_edge_share": edge}
        print(f"| {name} | {len(cs)} | {_pct(seps, (10, 50, 90))} | "
              f"{_pct(added, (10, 50, 90))} | {_share(edge)} |")

    def frac(cs: list[dict], share: float, want_kept: bool) -> float:
        return sum(kept(c, share) == want_kept for c in cs) / len(cs) if cs else math.nan

    def rule_row(gs: dict[str, list[dict]], share: float) -> dict:
        return {"single_merged": frac(gs["single"], share, False),
                "harmful_kept": frac(gs["harmful"], share, True),
                "harmful_right_kept": frac(gs["harmful_right"], share, True),
                "pair_kept": frac(gs["pair"], share, True)}

    header = ("| rule | single-car splits merged | harmful pair splits kept | "
              "right-resolved harmful kept | all pair splits kept |\n|---|---|---|---|---|")
    print("\n" + header)
    print("| glrt (every split kept) | 0.0% | 100.0% | 100.0% | 100.0% |")
    for share in shares:
        row = rule_row(groups, share)
        doc["rules"][f"{share:g}"] = row
        print(f"| vehicle, added share {share:g} | " + " | ".join(
            _share(row[k]) for k in ("single_merged", "harmful_kept", "harmful_right_kept",
                                     "pair_kept")) + " |")
    for lo, hi in RANGE_BANDS_M:
        band = {k: [c for c in v if lo <= c["range_m"] < hi] for k, v in groups.items()}
        name = f"{lo:g}-{hi:g} m"
        print(f"\n{name}: splits single {len(band['single'])}, pair {len(band['pair'])}, "
              f"harmful {len(band['harmful'])}, right-resolved {len(band['harmful_right'])}")
        print(header)
        doc["bands"][name] = {"splits": {k: len(v) for k, v in band.items()}, "rules": {}}
        for share in shares:
            row = rule_row(band, share)
            doc["bands"][name]["rules"][f"{share:g}"] = row
            print(f"| vehicle, added share {share:g} | " + " | ".join(
                _share(row[k]) for k in ("single_merged", "harmful_kept",
                                         "harmful_right_kept", "pair_kept")) + " |")
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(doc, indent=1), encoding="utf-8")
        print(f"\nwritten {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
