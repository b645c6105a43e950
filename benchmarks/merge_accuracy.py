"""Where does a merged split's angle land? The splits the vehicle model order decides, closed
loop, by cell truth and by the order's reason, with how far each candidate angle lies from the
cell's nearest true car.

    .venv/bin/python benchmarks/merge_accuracy.py [--scenarios masked-lead-v1,...]
        [--seeds 100-104] [--policy verify+order=vehicle+memory=on] [--workers 2]
        [--json FILE]

Every call of :meth:`radar.order.VehicleModelOrder.two_vehicles` in the runs is recorded (by
wrapping it; nothing is changed) with the cell's truth label: a **pair** (a truth overlap of two
or more cars) or a **single** car, and the order's outcome: **kept** (two vehicles), **narrow**
(merged: the sources closer across the line of sight than the outline's extent) or **weak**
(merged: the weaker source adds less than ``min_added_share`` of the fitted power). Per class:
the count, the fitted and the true separation across the line of sight [m] (of a pair's two
strongest cars), the lateral miss [m] (``r |sin(angle - truth)|``, to the nearest true car of
the cell, each car at its scatterers' power-weighted azimuth) of three angles: the chain's
single-source ML angle (what ``merge=ml`` hands on), the stronger fitted source
(``merge=dominant``) and the worse of the two fitted sources (what the split would have handed
on); and the lateral standard deviation [m] (``r sigma``) each of the two rules hands the
tracker with its angle: the ML angle's CRB and the stronger source's two-source CRB; median and
90th percentile.
Printed, never asserted; the seeds default to development seeds, which no study evaluates on
(docs/angles.md, "What a merge hands on").
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

KINDS = ("single", "pair")
REASONS = ("kept", "narrow", "weak")


def _one(job: tuple) -> list[dict]:
    """The order's decisions of one closed-loop run ``(scenario, policy, seed)``."""
    name, policy, seed = job
    from harness.executors import single_blas_thread

    single_blas_thread()
    from dev_cases import case_run

    import radar.order as order
    import radar.pipeline as pipeline
    from harness.loop import run_episode
    rows: list[dict] = []
    truth_of: dict[bytes, object] = {}  # a detection's snapshot -> its cell's truth
    ml_of: dict[bytes, float] = {}  # a detection's snapshot -> the chain's ML angle [rad]
    decide = order.VehicleModelOrder.two_vehicles
    process = pipeline.AngleProcessor.process
    locate = pipeline.AngleProcessor._locate
    ml_hypothesis = pipeline.AngleProcessor._ml_hypothesis

    def two_vehicles(self, angles, range_m, snapshot):
        kept = decide(self, angles, range_m, snapshot)
        truth = truth_of.get(snapshot.tobytes())
        if truth is None or len(angles) != 2 or not truth.object_ids:
            return kept
        t1, t2 = angles[0].azimuth_rad, angles[1].azimuth_rad
        cfg = self.config
        extent = order.outline_cross_extent_m(0.5 * (t1 + t2), cfg.max_length_m,
                                              cfg.max_width_m)
        separation = order.across_los_separation_m(range_m, t1, t2)
        pair = truth.overlap and len(truth.object_ids) >= 2
        cars = truth.azimuths_rad
        strongest = sorted(range(len(cars)), key=lambda k: -truth.power_shares[k])[:2]

        def miss(angle: float) -> float:
            return min(abs(range_m * math.sin(angle - car)) for car in cars)

        ml = ml_of[snapshot.tobytes()]
        dominant = self.dominant(angles)
        ml_sigma = math.sqrt(ml_hypothesis(processor[0], ml, detection_of[snapshot.tobytes()])[0]
                             .variance_rad2)
        rows.append({
            "kind": "pair" if pair else "single",
            "reason": "kept" if kept else ("narrow" if separation <= extent else "weak"),
            "fitted_sep_m": separation,
            "true_sep_m": (order.across_los_separation_m(range_m, cars[strongest[0]],
                                                         cars[strongest[1]])
                           if pair else 0.0),
            "miss_ml_m": miss(ml),
            "miss_dominant_m": miss(dominant.azimuth_rad),
            "miss_worse_m": max(miss(t1), miss(t2)),
            "sigma_ml_m": range_m * ml_sigma,
            "sigma_dominant_m": range_m * math.sqrt(dominant.variance_rad2)})
        return kept

    processor: list = [None]
    detection_of: dict[bytes, object] = {}

    def locate_frame(self, snaps):
        keep, ml = locate(self, snaps)
        ml_of.update({snaps[i].tobytes(): float(a) for i, a in zip(keep, ml, strict=True)})
        return keep, ml

    def process_frame(self, frame, **kwargs):
        processor[0] = self
        for table in (truth_of, ml_of, detection_of):
            table.clear()
        truth_of.update({d.snapshot.tobytes(): t for d, t in zip(frame.detections,
                                                                 frame.truths, strict=True)})
        detection_of.update({d.snapshot.tobytes(): d for d in frame.detections})
        return process(self, frame, **kwargs)

    patches = ((order.VehicleModelOrder, "two_vehicles", two_vehicles),
               (pipeline.AngleProcessor, "process", process_frame),
               (pipeline.AngleProcessor, "_locate", locate_frame))
    originals = [(cls, attr, getattr(cls, attr)) for cls, attr, _ in patches]
    try:
        for cls, attr, wrapper in patches:
            setattr(cls, attr, wrapper)
        scenario, spec = case_run(name, "scenario", policy, seed)
        run_episode(scenario, spec)
    finally:  # a reused pool worker's next job wraps the originals, not these wrappers
        for cls, attr, original in originals:
            setattr(cls, attr, original)
    for r in rows:
        r["scenario"] = name
    return rows


def _quantiles(values: list[float]) -> str:
    if not values:
        return "-"
    q50, q90 = np.percentile(values, [50, 90])
    return f"{q50:.2f} / {q90:.2f}"


def main() -> int:
    sys.path.insert(0, str(Path(__file__).parent))
    from dev_cases import seed_range

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenarios", default="masked-lead-v1,lead-brake-v1,stop-and-go-v1,"
                                               "cut-in-v1")
    parser.add_argument("--seeds", type=seed_range, default=seed_range("100-102"))
    parser.add_argument("--policy", default="verify+order=vehicle+memory=on")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--json", default=None, metavar="FILE")
    args = parser.parse_args()
    jobs = [(name, args.policy, seed) for name in args.scenarios.split(",")
            for seed in args.seeds]
    with ProcessPoolExecutor(args.workers) as pool:
        rows = [r for part in pool.map(_one, jobs) for r in part]
    print(f"policy {args.policy}, seeds {args.seeds.start}-{args.seeds.stop - 1}; lateral "
          f"miss [m] from the nearest true car, median / 90th percentile")
    print(f"{'scenario':24s} {'cell':6s} {'order':6s} {'n':>5s} {'fitted sep':>11s} "
          f"{'true sep':>9s} {'ML angle':>12s} {'dominant':>12s} {'worse of two':>13s} "
          f"{'ML r sigma':>12s} {'dom. r sigma':>13s}")
    for name in args.scenarios.split(","):
        for kind in KINDS:
            for reason in REASONS:
                sel = [r for r in rows if r["scenario"] == name and r["kind"] == kind
                       and r["reason"] == reason]
                if not sel:
                    continue
                print(f"{name:24s} {kind:6s} {reason:6s} {len(sel):5d} "
                      f"{np.median([r['fitted_sep_m'] for r in sel]):11.2f} "
                      f"{np.median([r['true_sep_m'] for r in sel]):9.2f} "
                      f"{_quantiles([r['miss_ml_m'] for r in sel]):>12s} "
                      f"{_quantiles([r['miss_dominant_m'] for r in sel]):>12s} "
                      f"{_quantiles([r['miss_worse_m'] for r in sel]):>13s} "
                      f"{_quantiles([r['sigma_ml_m'] for r in sel]):>12s} "
                      f"{_quantiles([r['sigma_dominant_m'] for r in sel]):>13s}")
    if args.json:
        Path(args.json).write_text(json.dumps(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
