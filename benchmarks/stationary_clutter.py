"""The stationary-clutter rule of the tracker, measured: the cell statistics it was chosen on,
and its closed-loop effect at several thresholds.

    .venv/bin/python benchmarks/stationary_clutter.py cells [--seeds 100-103] [--json F]
    .venv/bin/python benchmarks/stationary_clutter.py loop [--seeds 100-103]
        [--thresholds none,0,1,2] [--policies off,verify+order=vehicle+memory=on] [--workers 2]

``cells``: every detection of closed-loop runs (policy off) on the scenes with guardrails
(``wall-multipath-v1`` as shipped; ``lead-brake-v1``, ``stop-and-go-v1``,
``twin-adjacent-v1`` and ``stationary-obstacle-v1`` at the realism level ``extended+rails``,
both rails with posts) and on the stopped-car scenes without rails (``stationary-obstacle-v1``,
``cut-out-v1``): its apparent RCS (:func:`radar.scene.apparent_rcs_dbsm`), its range rate
against a stationary point's -u cos(az) at its ML azimuth, and its truth source (object,
ghost, clutter, noise) with the object's over-ground speed. Printed: quantiles of the
apparent RCS of rail clutter and of stopped cars (over-ground speed < 0.5 m/s), and, per
threshold, the share of clutter detections the rule keeps out and the share of stopped-car and
of moving-car detections it keeps out too. To see each detection with its truth the script
wraps :meth:`radar.sensor.RadarSensor.observe` and
:func:`harness.loop.perception.to_measurements` (they record and change nothing).

``loop``: the same scenes closed loop with ``TrackerConfig(stationary_clutter_max_rcs_dbsm=T)``
for each threshold (``none``: no rule), per scenario and policy the means over the seeds of
collisions, false / clutter / ghost tracks, ID switches, phantom brakes and missed-lead
seconds. Printed, never asserted; the seeds default to the development seeds 100-103, which
no study evaluates on.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
from concurrent.futures import ProcessPoolExecutor

CELL_CASES = (("wall-multipath-v1", "scenario"), ("stationary-obstacle-v1", "scenario"),
              ("cut-out-v1", "scenario"), ("lead-brake-v1", "extended+rails"),
              ("stop-and-go-v1", "extended+rails"), ("twin-adjacent-v1", "extended+rails"),
              ("stationary-obstacle-v1", "extended+rails"))
LOOP_CASES = (*CELL_CASES[:3], ("stop-and-go-v1", "scenario"), *CELL_CASES[3:4],
              *CELL_CASES[5:])
STOPPED_MPS = 0.5  # [m/s] over-ground speed below which an object counts as stopped
RANGE_BANDS_M = ((0.0, 30.0), (30.0, 60.0), (60.0, 100.0), (100.0, 250.0))  # [m]
LOOP_METRICS = ("collisions", "false_tracks", "clutter_tracks", "ghost_tracks", "id_switches",
                "phantom_brake_events", "missed_lead_s")
SOURCES = {"object": 0, "ghost": 1, "clutter": 2}  # anything else: 3 (noise)


def _cells_of(case: tuple[str, str, int]) -> list[tuple]:
    """(apparent RCS [dBsm], |range-rate residual| [m/s], ego speed [m/s], source, object
    over-ground speed [m/s] or NaN, range [m]) of every detection of one run. The residual
    is taken against the radar's full velocity (vx, vy) over ground; the tracker uses the ego
    speed alone (-u cos az), which differs by vy sin(az), at most about 0.3 m/s here."""
    name, level, seed = case
    from harness.executors import single_blas_thread

    single_blas_thread()
    import harness.loop.perception as perception_module
    from harness.loop import RunSpec, run_episode
    from harness.loop.realism import apply_realism
    from scenarios.registry import load_scenario

    rows: list[tuple] = []
    last: dict = {}
    observe, to_measurements = (perception_module.RadarSensor.observe,
                                perception_module.to_measurements)

    def recording_observe(sensor, objects, *, time_s, rng, roadside=(), radar_motion=None):
        frame = observe(sensor, objects, time_s=time_s, rng=rng, roadside=roadside,
                        radar_motion=radar_motion)
        last.update(frame=frame, motion=radar_motion, objects=objects, config=sensor.config)
        return frame

    def recording_to_measurements(processed, time_s, rcs_dbsm=None):
        frame, motion = last["frame"], last["motion"]
        vx, vy = (motion.vx_mps, motion.vy_mps) if motion else (0.0, 0.0)
        speed = {o.object_id: math.hypot(o.vx_mps + vx, o.vy_mps + vy) for o in last["objects"]}
        for rep in processed.reports:  # at the ML azimuth the tracker gets
            az = rep.ml_azimuth_rad
            if not math.isfinite(az):
                continue
            det, truth = frame.detections[rep.detection_index], frame.truths[rep.detection_index]
            residual = det.range_rate_mps + vx * math.cos(az) + vy * math.sin(az)
            rcs = float(rcs_dbsm[rep.detection_index])  # what the tracker is handed
            obj = speed.get(truth.object_ids[0], math.nan) if truth.object_ids else math.nan
            rows.append((rcs, abs(residual), math.hypot(vx, vy), SOURCES.get(truth.source, 3),
                         obj, det.range_m))
        return to_measurements(processed, time_s, rcs_dbsm)

    perception_module.RadarSensor.observe = recording_observe
    perception_module.to_measurements = recording_to_measurements
    try:
        scenario, spec = apply_realism(load_scenario(name), RunSpec(policy="off", seed=seed),
                                       level)
        run_episode(scenario, spec)
    finally:
        perception_module.RadarSensor.observe = observe
        perception_module.to_measurements = to_measurements
    return rows


def cells(seeds: range, workers: int, json_path: str | None) -> None:
    import numpy as np

    from tracker.config import DEFAULT_STATIONARY_RANGE_RATE_TOL_MPS, MERGED_ANGLE_SPEED_FRACTION

    jobs = [(n, lvl, s) for n, lvl in CELL_CASES for s in seeds]
    with ProcessPoolExecutor(workers) as ex:
        per_run = list(ex.map(_cells_of, jobs))
    out = {}
    for rail_level in ("scenario", "extended+rails"):
        rows = np.array([r for job, rs in zip(jobs, per_run, strict=True) if job[1] == rail_level
                         for r in rs], dtype=float)
        rcs, res, speed, src, obj, rng = rows.T
        stationary = res <= np.maximum(DEFAULT_STATIONARY_RANGE_RATE_TOL_MPS,
                                       MERGED_ANGLE_SPEED_FRACTION * speed)
        clutter, stopped = src == 2, (src == 0) & (obj < STOPPED_MPS)
        moving = (src == 0) & (obj >= STOPPED_MPS)
        q = [5, 50, 95]
        print(f"level {rail_level}: {len(rows)} detections, {clutter.sum()} clutter, "
              f"{stopped.sum()} of stopped cars, {moving.sum()} of moving cars")
        if clutter.any():
            print(f"  apparent RCS [dBsm] q5/50/95: clutter "
                  f"{np.percentile(rcs[clutter], q).round(1).tolist()}")
        if stopped.any():
            print(f"  apparent RCS [dBsm] q5/50/95: stopped cars "
                  f"{np.percentile(rcs[stopped], q).round(1).tolist()}")
        if clutter.any():
            tail = [99, 99.9, 100]
            relative = res[clutter] / np.maximum(speed[clutter], 1e-3)
            print(f"  clutter |range-rate residual| [m/s] q99/99.9/max: "
                  f"{np.percentile(res[clutter], tail).round(2).tolist()}; as a fraction of "
                  f"the ego speed: {np.percentile(relative, tail).round(3).tolist()}")
        for lo, hi in RANGE_BANDS_M:
            band = (rng >= lo) & (rng < hi)
            parts = [f"{name} n {int((band & m).sum())} median "
                     f"{np.median(rcs[band & m]):.1f}" for name, m in
                     (("clutter", clutter), ("stopped", stopped)) if (band & m).any()]
            print(f"  {lo:.0f}-{hi:.0f} m: apparent RCS [dBsm] " + "; ".join(parts))
        level_out = {}
        for t in (-2.0, -1.0, 0.0, 1.0, 2.0):
            kept_out = stationary & (rcs < t)
            shares = {"clutter": float(kept_out[clutter].mean()) if clutter.any() else None,
                      "stopped": float(kept_out[stopped].mean()) if stopped.any() else None,
                      "moving": float(kept_out[moving].mean()) if moving.any() else None}
            level_out[str(t)] = shares
            print(f"  threshold {t:+.0f} dBsm: kept out " + ", ".join(
                f"{k} {v:.4f}" for k, v in shares.items() if v is not None))
        out[rail_level] = level_out
    print(f"seeds {seeds.start}-{seeds.stop - 1} ({len(seeds)} per case), policy off")
    if json_path:
        with open(json_path, "w", encoding="utf-8") as fh:
            json.dump(out, fh, indent=1)


def _loop_one(job: tuple) -> dict:
    name, level, policy, seed, threshold = job
    from harness.executors import single_blas_thread

    single_blas_thread()
    from harness.loop import RunSpec, run_episode
    from harness.loop.metrics import episode_metrics
    from harness.loop.realism import apply_realism
    from scenarios.registry import load_scenario
    from tracker.config import TrackerConfig

    scenario, spec = apply_realism(load_scenario(name), RunSpec(policy=policy, seed=seed), level)
    spec = dataclasses.replace(
        spec, tracker=TrackerConfig(stationary_clutter_max_rcs_dbsm=threshold))
    m = episode_metrics(run_episode(scenario, spec))
    return {"scenario": name, "level": level, "policy": policy, "seed": seed,
            "threshold": "none" if threshold is None else threshold,
            **{k: m[k] for k in LOOP_METRICS}}


def loop(seeds: range, thresholds: list[float | None], policies: list[str],
         workers: int) -> None:
    import pandas as pd

    jobs = [(n, lvl, p, s, t) for n, lvl in LOOP_CASES for p in policies for s in seeds
            for t in thresholds]
    with ProcessPoolExecutor(workers) as ex:
        rows = list(ex.map(_loop_one, jobs))
    table = pd.DataFrame(rows).astype({"threshold": str})
    pd.set_option("display.width", 250)
    pd.set_option("display.max_columns", 20)
    print(table.groupby(["scenario", "level", "policy", "threshold"])[list(LOOP_METRICS)]
          .mean().round(2).to_string())
    print(f"means over seeds {seeds.start}-{seeds.stop - 1} ({len(seeds)} per row)")


def _seeds(text: str) -> range:
    lo, _, hi = text.partition("-")
    return range(int(lo), int(hi or lo) + 1)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("what", choices=("cells", "loop"))
    ap.add_argument("--seeds", type=_seeds, default=_seeds("100-103"))
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--thresholds", default="none,0,1,2",
                    help="apparent RCS thresholds [dBsm] for loop; 'none' = no rule")
    ap.add_argument("--policies", default="off,verify+order=vehicle+memory=on")
    ap.add_argument("--json", default=None, help="cells: write the shares here")
    args = ap.parse_args()
    if args.what == "cells":
        cells(args.seeds, args.workers, args.json)
    else:
        loop(args.seeds, [None if t == "none" else float(t) for t in args.thresholds.split(",")],
             args.policies.split(","), args.workers)


if __name__ == "__main__":
    main()
