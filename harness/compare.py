"""Policies compared on the same scenario and seeds, with paired statistics.

For each pair (policy, ``off``) and metric, over the seeds where both are defined:

- ``delta``: mean of the paired differences policy - off;
- ``ci95``: paired bootstrap percentile interval of that mean (``BOOTSTRAP_RESAMPLES``
  resamples of the seeds, generator seeded from the comparison seed list, so the interval is
  reproducible);
- ``p_value``: two-sided Wilcoxon signed-rank test on the differences (1.0 when every
  difference is zero; null with fewer than two seeds).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy import stats

from harness.loop import EpisodeLog, RunSpec, run_episode, run_open_loop
from harness.metrics import METRIC_KEYS, episode_metrics, episode_timing
from scenarios.schema import Scenario

__all__ = ["ComparisonResult", "compare_policies", "paired_stats", "summary_markdown",
           "format_cell",
           "DEFAULT_POLICIES", "BOOTSTRAP_RESAMPLES"]

DEFAULT_POLICIES = ("off", "verify", "always", "oracle")
BOOTSTRAP_RESAMPLES = 2000
PLOT_KEYS = ("collisions", "phantom_brake_events", "min_ttc_s", "missed_lead_s",
             "lead_selection_accuracy", "max_decel_mps2", "gospa_mean", "false_tracks",
             "resolver_calls")


@dataclass(frozen=True)
class ComparisonResult:
    summary: dict  # the summary.json document (without timing noise in "policies")
    logs: dict[str, list[EpisodeLog]]  # per policy, per seed (in seed order)


def paired_stats(a: Sequence[float | None], b: Sequence[float | None], *,
                 seed: int) -> dict[str, object]:
    """delta, ci95 and p_value of a - b over the indices where both are defined."""
    pairs = [(x, y) for x, y in zip(a, b, strict=True) if x is not None and y is not None]
    if not pairs:
        return {"delta": None, "ci95": None, "p_value": None, "n": 0}
    d = np.array([x - y for x, y in pairs], dtype=float)
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, d.size, size=(BOOTSTRAP_RESAMPLES, d.size))
    boot = d[idx].mean(axis=1)
    lo, hi = np.percentile(boot, [2.5, 97.5])
    if d.size < 2:
        p = None
    elif np.all(d == 0):
        p = 1.0
    else:
        p = float(stats.wilcoxon(d, zero_method="zsplit").pvalue)
    return {"delta": float(d.mean()), "ci95": [float(lo), float(hi)], "p_value": p,
            "n": int(d.size)}


def _mean(values: Sequence[float | None]) -> float | None:
    vals = [v for v in values if v is not None]
    return float(np.mean(vals)) if vals else None


def compare_policies(scenario: Scenario, *, seeds: Sequence[int], policies: Sequence[str],
                     open_loop: bool = False, base_spec: RunSpec | None = None,
                     progress: Callable[[str], None] | None = None) -> ComparisonResult:
    """Run every (policy, seed) and build the summary."""
    base = base_spec or RunSpec(policy="off", seed=0)
    logs: dict[str, list[EpisodeLog]] = {p: [] for p in policies}
    per_seed: dict[str, list[dict]] = {p: [] for p in policies}
    timing: dict[str, dict[str, float]] = {}
    for policy in policies:
        for seed in seeds:
            spec = RunSpec(policy=policy, seed=seed, radar=base.radar, tracker=base.tracker,
                           verifier=base.verifier, detector=base.detector,
                           time_gap_s=base.time_gap_s,
                           max_frames=base.max_frames)
            log = run_open_loop(scenario, spec) if open_loop else run_episode(scenario, spec)
            logs[policy].append(log)
            per_seed[policy].append(episode_metrics(log))
            for k, v in episode_timing(log).items():
                timing.setdefault(policy, {}).setdefault(k, 0.0)
                timing[policy][k] += v / len(seeds)
            if progress is not None:
                progress(f"{policy} seed {seed}")
    summary: dict = {
        "scenario": scenario.name, "seeds": list(seeds), "open_loop": open_loop,
        "policies": {p: {"metrics": {k: _mean([m[k] for m in per_seed[p]])
                                     for k in METRIC_KEYS},
                         "per_seed": per_seed[p]} for p in policies},
        "paired": {},
        "timing": timing,
    }
    if "off" in policies:
        stat_seed = int(np.random.SeedSequence(list(seeds)).generate_state(1)[0])
        for p in policies:
            if p == "off":
                continue
            summary["paired"][f"{p}-vs-off"] = {
                k: paired_stats([m[k] for m in per_seed[p]], [m[k] for m in per_seed["off"]],
                                seed=stat_seed) for k in METRIC_KEYS}
    return ComparisonResult(summary=summary, logs=logs)


def format_cell(v: object) -> str:
    """A number for a Markdown table (3 significant digits; — for undefined)."""
    if v is None:
        return "—"
    if isinstance(v, float):
        if not math.isfinite(v):
            return "—"
        return f"{v:.3g}" if abs(v) < 1e4 else f"{v:.3e}"
    return str(v)


def summary_markdown(summary: dict) -> str:
    """summary.json as Markdown tables: means per policy, then paired deltas against off."""
    pols = list(summary["policies"])
    lines = [f"# {summary['scenario']}: {len(summary['seeds'])} seeds"
             f"{' (open loop)' if summary['open_loop'] else ''}", "",
             "| metric | " + " | ".join(pols) + " |", "|---|" + "---|" * len(pols)]
    for k in METRIC_KEYS:
        lines.append(f"| {k} | " + " | ".join(format_cell(summary["policies"][p]["metrics"][k])
                                             for p in pols) + " |")
    for name, table in summary["paired"].items():
        lines += ["", f"## {name} (paired over seeds)", "",
                  "| metric | delta | 95 % CI (bootstrap) | p (Wilcoxon) |", "|---|---|---|---|"]
        for k in METRIC_KEYS:
            s = table[k]
            ci = ("—" if s["ci95"] is None
                  else f"[{format_cell(s['ci95'][0])}, {format_cell(s['ci95'][1])}]")
            lines.append(f"| {k} | {format_cell(s['delta'])} | {ci} | "
                         f"{format_cell(s['p_value'])} |")
    if summary.get("timing"):
        keys = sorted(next(iter(summary["timing"].values())))
        lines += ["", "## Wall time per frame [ms] (not deterministic)", "",
                  "| policy | " + " | ".join(k.replace("_ms_per_frame", "") for k in keys) + " |",
                  "|---|" + "---|" * len(keys)]
        for p, t in summary["timing"].items():
            lines.append(f"| {p} | " + " | ".join(f"{t[k]:.2f}" for k in keys) + " |")
    return "\n".join(lines) + "\n"
