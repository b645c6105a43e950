"""Two chains of one sweep folder against each other, seed by seed, per scenario.

    .venv/bin/python benchmarks/paired_chains.py FOLDER CHAIN_A CHAIN_B
        [--metrics collisions,phantom_brake_events,missed_lead_s,...]

A study pairs every chain against ``off`` and ``always`` only; this pairs any two chains of a
``bench`` or ``study`` folder (its ``runs/*.json``): per scenario and metric, the means per run
of A and B over the seeds both have, and the paired delta B - A with its 95 % bootstrap
interval and Wilcoxon p value (:func:`harness.reports.stats.paired_stats`), marked ``*`` when
detectable by the study's rule (:func:`harness.reports.study.detectable`: the interval excludes
0 and p < 0.05). The last line gives each metric's total over the runs, and the number of runs
with a collision. Printed, never asserted.
"""

from __future__ import annotations

import argparse
import collections
import json
import math
from pathlib import Path

DEFAULT_METRICS = ("collisions", "phantom_brake_events", "missed_lead_s", "false_tracks",
                   "id_switches", "gospa_mean")


def main() -> int:
    from harness.reports.stats import paired_stats
    from harness.reports.study import detectable

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folder", type=Path)
    parser.add_argument("chain_a")
    parser.add_argument("chain_b")
    parser.add_argument("--metrics", default=",".join(DEFAULT_METRICS))
    args = parser.parse_args()
    metrics = args.metrics.split(",")
    runs: dict[tuple[str, str], dict[int, dict]] = collections.defaultdict(dict)
    for f in (args.folder / "runs").glob("*.json"):
        scenario, chain, seed = f.stem.split("__")
        runs[scenario, chain][int(seed.removeprefix("seed"))] = json.loads(f.read_text())["metrics"]
    scenarios = sorted({s for s, c in runs if c == args.chain_a} & {s for s, c in runs
                                                                    if c == args.chain_b})
    if not scenarios:
        raise SystemExit(f"{args.folder}: no scenario holds runs of both {args.chain_a!r} and "
                         f"{args.chain_b!r}")
    totals: dict[tuple[str, str], float] = collections.defaultdict(float)
    print(f"{args.chain_a} (A) -> {args.chain_b} (B): mean per run A -> B, paired p; "
          f"* detectable")
    print(f"{'scenario':30s} {'seeds':>5s} " + " ".join(f"{m[:24]:>26s}" for m in metrics))
    for scenario in scenarios:
        a, b = runs[scenario, args.chain_a], runs[scenario, args.chain_b]
        seeds = sorted(set(a) & set(b))
        cells = []
        for m in metrics:
            xa, xb = [a[s][m] for s in seeds], [b[s][m] for s in seeds]
            st = paired_stats(xb, xa, seed=1)
            totals[m, "a"] += sum(xa)
            totals[m, "b"] += sum(xb)
            p = st["p_value"] if st["p_value"] is not None else math.nan
            cells.append(f"{sum(xa) / len(xa):7.2f} -> {sum(xb) / len(xb):7.2f} p {p:5.3f}"
                         f"{'*' if detectable(st) else ' '}")
        for chain, rows in ((args.chain_a, a), (args.chain_b, b)):
            totals["collided runs", chain] += sum(rows[s]["collisions"] > 0 for s in seeds)
        print(f"{scenario:30s} {len(seeds):5d} " + " ".join(f"{c:>26s}" for c in cells))
    print("totals over the runs, A -> B: " + "; ".join(
        f"{m} {totals[m, 'a']:.1f} -> {totals[m, 'b']:.1f}" for m in metrics)
        + f"; collided runs {totals['collided runs', args.chain_a]:.0f} -> "
          f"{totals['collided runs', args.chain_b]:.0f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
