"""What came before each ID switch? The angle chain's handling of the cells the involved tracks
took in the frames before every switch of a run, and of every overlap cell the tracks took.

    .venv/bin/python benchmarks/id_switch_causes.py [--scenario masked-lead-v1]
        [--policy verify+order=vehicle+memory=on] [--seeds 100-109] [--window 8]
        [--workers 2] [--verbose]

ID switches are counted as the run metric counts them (:func:`tracker.metrics.evaluate_tracks`:
a truth object whose GOSPA-assigned track changes). For every switch, the frames from
``--window`` before it to the switch frame are read for the two tracks involved (the old and
the new one): a switch is put down to a **merged pair** when one of those tracks took a cell
that is a truth overlap and that the resolver was called on and handed on as one angle (the
vehicle model order's merge, :mod:`radar.order`), and to an **unresolved overlap** when it took
a truth overlap the resolver was not called on (the gate called it reliable and no memory
forced it). Over the whole run every overlap cell a track took is counted by what the chain
did with it: resolved into two angles, resolved and handed on as one, or not resolved; and
every single-object cell likewise. ``--verbose`` prints each switch with the frames before it
(``track:M`` under the verdict memory, ``ov`` / ``sg`` overlap or single cell, ``R1`` / ``R2``
resolved into one or two angles, ``+`` / ``x`` the gate's verdict). The chain is read by
wrapping :meth:`radar.pipeline.AngleProcessor.process`, :meth:`tracker.MultiTargetTracker.step`
and :meth:`harness.loop.perception.RadarPerception.perceive` (they record and change
nothing). Printed, never asserted; the seeds default to development seeds.
"""

from __future__ import annotations

import argparse
import collections
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path


def _one(job: tuple) -> dict:
    """One closed-loop run ``(scenario, policy, seed, window)``: the counts and the switches."""
    name, policy, seed, window = job
    from harness.executors import single_blas_thread

    single_blas_thread()
    from dev_cases import case_run

    import harness.loop.perception as perception
    from harness.loop import run_episode
    from harness.loop.metrics import GOSPA_CUTOFF_M, GOSPA_ORDER
    from tracker.metrics import MetricsConfig, evaluate_tracks

    frames: list[dict] = []
    perceive = perception.RadarPerception.perceive

    def perceive_frame(self, state, truth, detail=False):
        rec: dict = {"pending": dict(self.memory.pending) if self.memory else {}}
        process, step = self.processor.process, self.tracker.step

        def process_frame(frame, force_resolve=()):
            out = process(frame, force_resolve=force_resolve)
            rec["cells"] = {
                r.detection_index: (r.reliable, r.resolver_called, len(r.angles),
                                    frame.truths[r.detection_index].overlap,
                                    bool(frame.truths[r.detection_index].object_ids))
                for r in out.reports}
            return out

        def step_frame(meas, t, ego):
            s = step(meas, t, ego)
            rec["taken"] = [(tid, meas[m].detection_id)
                            for tid, m in (*s.assignments, *s.births)]
            return s

        self.processor.process, self.tracker.step = process_frame, step_frame
        try:
            return perceive(self, state, truth, detail=detail)
        finally:
            self.processor.process, self.tracker.step = process, step
            frames.append(rec)

    perception.RadarPerception.perceive = perceive_frame
    try:
        scenario, spec = case_run(name, "scenario", policy, seed)
        log = run_episode(scenario, spec)
    finally:
        perception.RadarPerception.perceive = perceive
    metrics = evaluate_tracks(log.truth_points, log.track_points,
                              MetricsConfig(cutoff_m=GOSPA_CUTOFF_M, order_p=GOSPA_ORDER))
    counts: collections.Counter = collections.Counter()
    for rec in frames:
        for _, det in rec.get("taken", []):
            reliable, called, n_angles, overlap, has_object = rec["cells"][det]
            if not has_object:
                continue
            kind = "overlap" if overlap else "single"
            how = "two" if called and n_angles == 2 else "one" if called else "unresolved"
            counts[f"{kind} cells {how}"] += 1
    switches, last = [], {}
    for k, res in enumerate(metrics.frames):
        for obj, trk in res.assignment:
            if obj in last and last[obj] != trk:
                switches.append((k, obj, last[obj], trk))
            last[obj] = trk
    lines = []
    for k, obj, old, new in switches:
        merged = unresolved = False
        history = []
        for j in range(max(0, k - window), k + 1):
            rec = frames[j]
            tags = []
            for tid, det in rec.get("taken", []):
                if tid not in (old, new):
                    continue
                reliable, called, n_angles, overlap, _ = rec["cells"][det]
                merged |= overlap and called and n_angles == 1
                unresolved |= overlap and not called
                verdict = "" if reliable is None else ("+" if reliable else "x")
                tags.append(f"{tid}:{'M' if tid in rec['pending'] else '-'}"
                            f"{'ov' if overlap else 'sg'}"
                            f"{f'R{n_angles}' if called else ''}{verdict}")
            history.append(f"f{j}[{' '.join(tags)}]")
        counts["switches"] += 1
        counts["switches after a merged pair"] += merged
        counts["switches after an unresolved overlap"] += unresolved
        lines.append(f"  seed {seed} frame {k} object {obj}: track {old} -> {new}; "
                     + " ".join(history))
    return {"seed": seed, "counts": dict(counts), "lines": lines,
            "id_switches": metrics.id_switches}


def main() -> int:
    sys.path.insert(0, str(Path(__file__).parent))
    from dev_cases import seed_range

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="masked-lead-v1")
    parser.add_argument("--policy", default="verify+order=vehicle+memory=on")
    parser.add_argument("--seeds", type=seed_range, default=seed_range("100-109"))
    parser.add_argument("--window", type=int, default=8, help="frames before a switch")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--verbose", action="store_true")
    args = parser.parse_args()
    jobs = [(args.scenario, args.policy, seed, args.window) for seed in args.seeds]
    with ProcessPoolExecutor(args.workers) as pool:
        runs = list(pool.map(_one, jobs))
    total: collections.Counter = collections.Counter()
    for run in runs:
        total.update(run["counts"])
        if args.verbose:
            print("\n".join(run["lines"]))
    metric = sum(run["id_switches"] for run in runs)
    print(f"{args.scenario}, {args.policy}, seeds {args.seeds.start}-{args.seeds.stop - 1}: "
          f"{total['switches']} ID switches (the run metric: {metric})")
    for key in ("switches after a merged pair", "switches after an unresolved overlap"):
        print(f"  {key}: {total[key]}")
    for kind in ("overlap", "single"):
        n = sum(total[f"{kind} cells {how}"] for how in ("two", "one", "unresolved"))
        shares = ", ".join(f"{how} {100 * total[f'{kind} cells {how}'] / max(n, 1):.1f} %"
                           for how in ("two", "one", "unresolved"))
        print(f"  {kind} cells the tracks took: {n} (resolved into {shares})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
