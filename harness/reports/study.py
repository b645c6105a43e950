"""The verifier study's report: study.json, study.md, operating_curves.png and compute.png.

It answers a design review's questions from the result documents of one sweep
(``acc-harness study``, :mod:`harness.commands.study`) and the study's design (its policies,
grids and operating curves, ``config.study`` of the sweep's manifest):

- **Operating curves** (pooled over the suite): per gate, one point per threshold, phantom
  brake events per hour [1/h] against missed-lead time per hour [s/h]; each rate is the sum
  over the suite's runs of one seed divided by their driven hours, and its 95 % interval is a
  percentile bootstrap over seeds (:data:`~harness.reports.stats.BOOTSTRAP_RESAMPLES`
  resamples of the seeds, the suite's runs of a seed kept together). Points whose runs
  collided are marked, the shipped threshold is the star.
- **Compute**: resolver calls per detection and angle-chain wall time per frame (ML estimator
  + verifier + resolver [ms]) per policy, pooled the same way, and each as a share of
  ``always``'s (a paired bootstrap over the same resampled seeds). The wall time of a
  scenario is the median over seeds of its runs' ms per frame (the first run in each worker
  process also loads the compiled resolver, an outlier a mean would keep), weighted by its
  frames. Wall times come from runs that share the machine, so they are measured in the same
  sweep but are not bit-for-bit reproducible: they live under ``timing`` in study.json and
  never enter a verdict.
- **Per scenario**: every policy's safety and tracking metrics (:data:`TABLE_METRICS`), mean
  and 95 % t-interval (:func:`~harness.reports.stats.mean_ci95`), and the paired deltas
  against ``off`` and ``always`` over the seeds both ran
  (:func:`~harness.reports.stats.paired_stats`: bootstrap interval, Wilcoxon signed-rank p).
- **Verdicts**, generated from those numbers (:func:`scenario_verdict`, :func:`suite_verdict`).
  A difference is called *detectable* when its 95 % interval excludes 0 **and** its Wilcoxon
  p value is below :data:`ALPHA`; otherwise the sentence says that no difference was
  detectable with that many seeds.

Everything except ``timing`` is a pure function of the result documents: the same sweep
gives the same study.json bit for bit on any executor.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from harness.io import write_atomic, write_json
from harness.reports.stats import BOOTSTRAP_RESAMPLES, comparison_seed, mean_ci95, paired_stats
from harness.reports.style import format_number, order_policies, policy_colour, pyplot, save_figure

__all__ = ["study_summary", "study_markdown", "scenario_verdict", "suite_verdict",
           "write_study_report", "plot_operating_curves", "plot_compute", "TABLE_METRICS",
           "VERDICT_METRICS", "ALPHA", "ANGLE_CHAIN_STAGES", "detectable"]

ALPHA = 0.05  # a difference is detectable when its 95 % interval excludes 0 and p < ALPHA
S_PER_H = 3600.0  # [s/h]
# the stages of the angle chain (EpisodeLog.timing keys, as episode_timing names them)
ANGLE_CHAIN_STAGES = ("estimator", "verifier", "resolver")
# per-scenario table: (metric, column head, higher is better)
TABLE_METRICS: tuple[tuple[str, str, bool], ...] = (
    ("collisions", "collisions", False),
    ("phantom_brake_events", "phantom brakes", False),
    ("missed_lead_s", "missed lead [s]", False),
    ("min_ttc_s", "min TTC [s]", True),
    ("max_decel_mps2", "max decel [m/s²]", False),
    ("false_tracks", "false tracks", False),
    ("id_switches", "ID switches", False),
    ("gospa_mean", "GOSPA [m]", False),
)
_HIGHER_BETTER = {k: h for k, _, h in TABLE_METRICS}
# the metrics a verdict speaks of, in the order it names them, and their words
VERDICT_METRICS = ("collisions", "phantom_brake_events", "missed_lead_s", "min_ttc_s",
                   "false_tracks", "id_switches")
_WORDS = {  # metric: (noun, word when lower, word when higher)
    "missed_lead_s": ("missed-lead time", "less", "more"),
    "min_ttc_s": ("minimum time to collision", "a shorter", "a longer"),
    "false_tracks": ("false tracks", "fewer", "more"),
    "id_switches": ("ID switches", "fewer", "more"),
}

_fmt = format_number


def detectable(stat: Mapping | None) -> bool:
    """Whether a paired comparison shows a difference: its 95 % interval excludes 0 and its
    Wilcoxon p value is below :data:`ALPHA`."""
    if not stat or stat.get("ci95") is None or stat.get("p_value") is None:
        return False
    lo, hi = stat["ci95"]
    return (lo > 0 or hi < 0) and stat["p_value"] < ALPHA


# --------------------------------------------------------------------------------------------
# Aggregation


def _by_scenario_policy_seed(results: Sequence[dict]) -> dict[str, dict[str, dict[int, dict]]]:
    out: dict[str, dict[str, dict[int, dict]]] = {}
    for r in results:
        if r.get("status") == "ok":
            out.setdefault(r["scenario"], {}).setdefault(r["policy"], {})[r["seed"]] = r
    return out


def _hours(r: Mapping) -> float:
    return r["frames"] * r["dt_s"] / S_PER_H


def _angle_chain_ms(r: Mapping) -> float:
    """Angle-chain wall time of a run [ms], summed over its frames."""
    t = r.get("timing") or {}
    return r["frames"] * sum(t.get(f"{s}_ms_per_frame", 0.0) for s in ANGLE_CHAIN_STAGES)


def _bootstrap_idx(n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.integers(0, n, size=(BOOTSTRAP_RESAMPLES, n))


def _ratio_ci(num: np.ndarray, den: np.ndarray, idx: np.ndarray) -> dict:
    """sum(num) / sum(den) over seeds, and its bootstrap interval over ``idx``."""
    if den.sum() <= 0:
        return {"value": None, "ci95": None}
    value = float(num.sum() / den.sum())
    if num.size < 2:
        return {"value": value, "ci95": None}
    with np.errstate(divide="ignore", invalid="ignore"):
        boot = num[idx].sum(axis=1) / den[idx].sum(axis=1)
    boot = boot[np.isfinite(boot)]
    lo, hi = np.percentile(boot, [2.5, 97.5])
    return {"value": value, "ci95": [float(lo), float(hi)]}


def _share_ci(num: np.ndarray, den: np.ndarray, ref_num: np.ndarray, ref_den: np.ndarray,
              idx: np.ndarray) -> dict:
    """(sum num / sum den) / (sum ref_num / sum ref_den), paired over the resampled seeds."""
    if den.sum() <= 0 or ref_den.sum() <= 0 or ref_num.sum() <= 0:
        return {"value": None, "ci95": None}
    value = float((num.sum() / den.sum()) / (ref_num.sum() / ref_den.sum()))
    if num.size < 2:
        return {"value": value, "ci95": None}
    with np.errstate(divide="ignore", invalid="ignore"):
        boot = (num[idx].sum(1) / den[idx].sum(1)) / (ref_num[idx].sum(1) / ref_den[idx].sum(1))
    boot = boot[np.isfinite(boot)]
    lo, hi = np.percentile(boot, [2.5, 97.5])
    return {"value": value, "ci95": [float(lo), float(hi)]}


def _with_ci(value: float, boot: np.ndarray) -> dict:
    boot = boot[np.isfinite(boot)]
    if boot.size == 0 or value is None:
        return {"value": value, "ci95": None}
    lo, hi = np.percentile(boot, [2.5, 97.5])
    return {"value": float(value), "ci95": [float(lo), float(hi)]}


def _median_chain_ms(table, policy: str, scenarios: Sequence[str], seeds: Sequence[int],
                     idx: np.ndarray) -> tuple[float, np.ndarray]:
    """Angle-chain wall time per frame [ms] of ``policy`` over the suite, and its bootstrap
    replicates over ``idx``: per scenario the median over seeds of each run's ms per frame
    (robust to the first run of a worker process, which also loads the compiled resolver),
    weighted by the scenario's mean frame count."""
    num = 0.0
    boot = np.zeros(idx.shape[0])
    weight = 0.0
    for s in scenarios:
        runs = [table[s][policy][seed] for seed in seeds]
        per_run = np.array([_angle_chain_ms(r) / r["frames"] for r in runs])
        frames = float(np.mean([r["frames"] for r in runs]))
        num += float(np.median(per_run)) * frames
        boot += np.median(per_run[idx], axis=1) * frames
        weight += frames
    return num / weight, boot / weight


def _complete_seeds(table: Mapping[str, Mapping[str, Mapping[int, dict]]], policy: str,
                    scenarios: Sequence[str]) -> list[int]:
    """The seeds at which ``policy`` ran every scenario successfully."""
    sets = [set(table[s].get(policy, {})) for s in scenarios]
    return sorted(set.intersection(*sets)) if sets else []


def _per_seed(table, policy: str, scenarios: Sequence[str], seeds: Sequence[int], fn) -> np.ndarray:
    return np.array([sum(fn(table[s][policy][seed]) for s in scenarios) for seed in seeds],
                    dtype=float)


def _pooled(table, scenarios: Sequence[str], policies: Sequence[str], always: str) -> dict:
    """Suite-level figures per policy: operating-curve rates, compute (deterministic) and
    wall time (``timing``)."""
    rates: dict[str, dict] = {}
    compute: dict[str, dict] = {}
    timing: dict[str, dict] = {}
    ref_seeds = _complete_seeds(table, always, scenarios)
    for pol in policies:
        seeds = _complete_seeds(table, pol, scenarios)
        if not seeds:
            continue
        idx = _bootstrap_idx(len(seeds), comparison_seed(seeds))
        hours = _per_seed(table, pol, scenarios, seeds, _hours)
        coll = _per_seed(table, pol, scenarios, seeds, lambda r: r["metrics"]["collisions"])
        rates[pol] = {
            "seeds": len(seeds), "hours": float(hours.sum()),
            "phantom_per_h": _ratio_ci(_per_seed(table, pol, scenarios, seeds, lambda r:
                                                 r["metrics"]["phantom_brake_events"]),
                                       hours, idx),
            "missed_lead_s_per_h": _ratio_ci(_per_seed(table, pol, scenarios, seeds, lambda r:
                                                       r["metrics"]["missed_lead_s"]),
                                             hours, idx),
            "collisions": int(coll.sum()),
            "collision_runs": int(sum(1 for s in scenarios for seed in seeds
                                      if table[s][pol][seed]["metrics"]["collisions"] > 0)),
        }
        both = sorted(set(seeds) & set(ref_seeds))
        if not both:
            continue
        pidx = _bootstrap_idx(len(both), comparison_seed(both))
        calls = _per_seed(table, pol, scenarios, both, lambda r: r["metrics"]["resolver_calls"])
        dets = _per_seed(table, pol, scenarios, both, lambda r: r["metrics"]["detections"])
        ref_calls = _per_seed(table, always, scenarios, both,
                              lambda r: r["metrics"]["resolver_calls"])
        ref_dets = _per_seed(table, always, scenarios, both, lambda r: r["metrics"]["detections"])
        compute[pol] = {"seeds": len(both),
                        "resolver_calls_per_detection": _ratio_ci(calls, dets, pidx),
                        "resolver_share_of_always": _share_ci(calls, dets, ref_calls, ref_dets,
                                                              pidx)}
        own = _median_chain_ms(table, pol, scenarios, both, pidx)
        ref = _median_chain_ms(table, always, scenarios, both, pidx)
        timing[pol] = {"angle_chain_ms_per_frame": _with_ci(own[0], own[1]),
                       "angle_chain_share_of_always": (
                           _with_ci(own[0] / ref[0], own[1] / ref[1]) if ref[0] > 0
                           else {"value": None, "ci95": None})}
    return {"rates": rates, "compute": compute, "timing": timing}


def _paired(table_s: Mapping[str, Mapping[int, dict]], pol: str, ref: str) -> dict:
    """Paired deltas of ``pol`` - ``ref`` for every table metric, with both totals."""
    seeds = sorted(set(table_s[pol]) & set(table_s.get(ref, {})))
    if not seeds:
        return {}
    seed = comparison_seed(seeds)
    out = {}
    for k, _, _ in TABLE_METRICS:
        a = [table_s[pol][s]["metrics"][k] for s in seeds]
        b = [table_s[ref][s]["metrics"][k] for s in seeds]
        st = paired_stats(a, b, seed=seed)
        st["total"] = float(sum(v for v in a if v is not None))
        st["ref_total"] = float(sum(v for v in b if v is not None))
        out[k] = st
    return out


def _scenario_entry(table_s: Mapping[str, Mapping[int, dict]], policies: Sequence[str],
                    references: Sequence[str]) -> dict:
    off, always = references
    entry: dict = {"policies": {}, "compute": {}}
    all_seeds: set[int] = set()
    ref_calls = None
    if always in table_s:
        runs = table_s[always].values()
        dets = sum(r["metrics"]["detections"] for r in runs)
        ref_calls = sum(r["metrics"]["resolver_calls"] for r in runs) / dets if dets else None
    for pol in policies:
        if pol not in table_s:
            continue
        runs = [table_s[pol][s] for s in sorted(table_s[pol])]
        all_seeds |= set(table_s[pol])
        entry["policies"][pol] = {
            "seeds": sorted(table_s[pol]),
            "metrics": {k: mean_ci95([r["metrics"][k] for r in runs]) for k, _, _ in TABLE_METRICS},
            "vs_off": _paired(table_s, pol, off) if pol != off else {},
            "vs_always": _paired(table_s, pol, always) if pol != always else {},
        }
        dets = sum(r["metrics"]["detections"] for r in runs)
        calls = sum(r["metrics"]["resolver_calls"] for r in runs)
        per_det = calls / dets if dets else None
        entry["compute"][pol] = {
            "resolver_calls_per_detection": per_det,
            "share_of_always": (per_det / ref_calls if per_det is not None and ref_calls
                                else None)}
    entry["n_seeds"] = len(all_seeds)
    return entry


def study_summary(results: Sequence[dict], design: Mapping) -> dict:
    """The study.json document of a sweep's result documents and the study's ``design``
    (``policies``, ``references`` (off, always), ``curves``: family -> points with
    ``policy``, ``label``, ``shipped``)."""
    table = _by_scenario_policy_seed(results)
    policies = [p for p in design["policies"]]
    references = tuple(design["references"])
    scenarios = sorted(table)
    failed = sorted(r["key"] for r in results if r.get("status") != "ok")
    pooled = _pooled(table, scenarios, policies, references[1]) if scenarios else \
        {"rates": {}, "compute": {}, "timing": {}}
    curves = {}
    for fam, points in design["curves"].items():
        curves[fam] = [{**pt, **pooled["rates"][pt["policy"]]} for pt in points
                       if pt["policy"] in pooled["rates"]]
    per_scenario = {s: _scenario_entry(table[s], policies, references) for s in scenarios}
    summary = {
        "runs": len(results), "ok": len(results) - len(failed), "failed": failed,
        "scenarios": scenarios, "policies": policies, "references": list(references),
        "seeds": sorted({r["seed"] for r in results if r.get("status") == "ok"}),
        "decision_rule": f"detectable: 95 % interval excludes 0 and Wilcoxon p < {ALPHA}",
        "curves": curves,
        "reference_points": {p: pooled["rates"][p] for p in references if p in pooled["rates"]},
        "compute": pooled["compute"],
        "per_scenario": per_scenario,
        "timing": pooled["timing"],
    }
    for s in scenarios:
        per_scenario[s]["verdict"] = scenario_verdict(s, per_scenario[s], references)
    summary["verdict"] = {"suite": suite_verdict(summary)}
    return summary


# --------------------------------------------------------------------------------------------
# Verdicts


def _num(x: float) -> str:
    return f"{x:.3g}"


def _stat_text(st: Mapping) -> str:
    lo, hi = st["ci95"]
    return (f"{st['delta']:+.3g} per run [{_num(lo)}, {_num(hi)}], "
            f"p {st['p_value']:.2g}")


def _change(metric: str, st: Mapping, ref: str) -> str:
    """One detectable change of ``metric`` against ``ref``, in words."""
    total, ref_total = st["total"], st["ref_total"]
    if metric in ("phantom_brake_events", "collisions"):
        noun = "phantom brakes" if metric == "phantom_brake_events" else "collisions"
        if total < ref_total:
            verb = "removes" if metric == "phantom_brake_events" else "avoids"
            text = f"{verb} {ref_total - total:g} of {ref_total:g} {noun}"
        else:
            text = f"has {total - ref_total:g} more {noun} than {ref}'s {ref_total:g}"
    else:
        noun, lower, higher = _WORDS[metric]
        text = f"{lower if st['delta'] < 0 else higher} {noun}"
    return f"{text} ({_stat_text(st)})"


def _changes(stats: Mapping[str, Mapping], ref: str) -> tuple[list[str], list[str]]:
    """(better, worse) detectable changes against ``ref``, in :data:`VERDICT_METRICS` order."""
    better, worse = [], []
    for k in VERDICT_METRICS:
        st = stats.get(k)
        if not detectable(st):
            continue
        lower = st["delta"] < 0
        (better if lower != _HIGHER_BETTER[k] else worse).append(_change(k, st, ref))
    return better, worse


def scenario_verdict(name: str, entry: Mapping, references: Sequence[str] = ("off", "always")
                     ) -> str:
    """The plain-language verdict of one scenario's entry of study.json (see the module
    docstring for what *detectable* means)."""
    off, always = references
    n = entry["n_seeds"]
    pols = entry["policies"]
    head = f"{name} ({n} seeds)"
    if off in pols:
        tot = {k: pols[off]["metrics"][k]["mean"] for k in ("phantom_brake_events",
                                                            "collisions", "missed_lead_s")}
        nseeds = len(pols[off]["seeds"])
        head += (f": {off} has {_num(tot['phantom_brake_events'] * nseeds)} phantom brakes, "
                 f"{_num(tot['collisions'] * nseeds)} collisions and "
                 f"{_num(tot['missed_lead_s'] * nseeds)} s of missed lead in total")
    parts = [head + "."]
    for pol in order_policies(pols):
        if pol == off or pol == "oracle":
            continue
        p = pols[pol]
        better, worse = _changes(p["vs_off"], off)
        if better or worse:
            text = "; ".join(better + (["worse: " + "; ".join(worse)] if worse else []))
        else:
            n_pairs = p["vs_off"][VERDICT_METRICS[0]]["n"] if p["vs_off"] else 0
            text = f"no difference from {off} detectable with {n_pairs} seeds"
        if pol != always and p["vs_always"]:
            ab, aw = _changes(p["vs_always"], always)
            if aw:
                text += f"; against {always}: " + "; ".join(aw)
            elif ab:
                text += f"; against {always}: " + "; ".join(ab)
            else:
                text += f"; no difference from {always} detectable"
        share = entry["compute"].get(pol, {}).get("share_of_always")
        if share is not None and pol != always:
            text += f"; resolver calls {100 * share:.0f} % of {always}'s"
        parts.append(f"{pol}: {text}.")
    return " ".join(parts)


def suite_verdict(summary: Mapping) -> list[str]:
    """One line per policy (off and the oracle apart): phantom brakes removed over the suite,
    the scenarios where it is detectably better or worse than off, and its resolver calls as
    a share of always's."""
    off, always = summary["references"]
    lines = []
    n = len(summary["seeds"])
    per = summary["per_scenario"]
    for pol in order_policies(summary["policies"]):
        if pol in (off, "oracle"):
            continue
        total = ref_total = 0.0
        worse_in, better_in = [], []
        for scen, entry in per.items():
            p = entry["policies"].get(pol)
            if p is None or not p["vs_off"]:
                continue
            st = p["vs_off"]["phantom_brake_events"]
            total += st["total"]
            ref_total += st["ref_total"]
            b, w = _changes(p["vs_off"], off)
            if w:
                worse_in.append(f"{scen} ({'; '.join(x.split(' (')[0] for x in w)})")
            if b:
                better_in.append(scen)
        # net over the suite: the per-scenario verdicts say where they were removed or added
        if ref_total > total:
            text = f"removes a net {ref_total - total:g} of {off}'s {ref_total:g} phantom brakes"
        elif total > ref_total:
            text = (f"has a net {total - ref_total:g} more phantom brakes than {off}'s "
                    f"{ref_total:g}")
        else:
            text = f"has as many phantom brakes as {off} ({ref_total:g})"
        text += f" over {len(per)} scenarios x {n} seeds"
        share = summary["compute"].get(pol, {}).get("resolver_share_of_always", {})
        if pol != always and share.get("value") is not None:
            ci = share["ci95"]
            text += (f", at {100 * share['value']:.0f} % of {always}'s resolver calls per "
                     f"detection" + (f" [{100 * ci[0]:.0f}, {100 * ci[1]:.0f} %]" if ci else ""))
        text += (f"; detectably better than {off} in {len(better_in)} scenario"
                 f"{'' if len(better_in) == 1 else 's'}")
        if worse_in:
            text += f"; detectably worse in {len(worse_in)}: " + ", ".join(worse_in)
        else:
            text += "; no scenario gets detectably worse"
        lines.append(f"{pol}: {text}.")
    return lines


# --------------------------------------------------------------------------------------------
# Markdown


def _ci(ci, scale: float = 1.0, digits: int = 3) -> str:
    if ci is None:
        return ""
    return f" [{_fmt(ci[0] * scale, digits)}, {_fmt(ci[1] * scale, digits)}]"


def _val(d: Mapping | None, scale: float = 1.0) -> str:
    if not d or d.get("value") is None:
        return "—"
    return _fmt(d["value"] * scale) + _ci(d.get("ci95"), scale)


def _pct(d: Mapping | None) -> str:
    if not d or d.get("value") is None:
        return "—"
    ci = d.get("ci95")
    return f"{100 * d['value']:.1f} %" + (f" [{100 * ci[0]:.1f}, {100 * ci[1]:.1f}]"
                                          if ci else "")


def _delta_cell(st: Mapping | None) -> str:
    if not st or st.get("delta") is None:
        return "—"
    text = f"{st['delta']:+.3g}{_ci(st['ci95'])}"
    if st.get("p_value") is not None:
        text += f" p {st['p_value']:.2g}"
    return f"**{text}**" if detectable(st) else text


def study_markdown(summary: Mapping, *, command: str | None = None, plots: bool = True) -> str:
    """study.json as one Markdown page: verdicts, operating curves, compute, per scenario."""
    off, always = summary["references"]
    n = len(summary["seeds"])
    lines = [f"# Verifier study: {len(summary['scenarios'])} scenarios x {n} seeds x "
             f"{len(summary['policies'])} policies", "",
             f"{summary['ok']} of {summary['runs']} runs ok."
             + (f" Failed (traceback in runs/<key>.json): {', '.join(summary['failed'])}."
                if summary["failed"] else "")]
    if command:
        lines += ["", f"`{command}`"]
    lines += ["", f"A difference is **detectable** when its 95 % interval excludes 0 and its "
              f"paired Wilcoxon p value is below {ALPHA} (bold in the tables); intervals are "
              "percentile bootstraps over seeds.", "", "## Verdict", ""]
    lines += [f"- {line}" for line in summary["verdict"]["suite"]]
    lines += ["", "## Operating curves (pooled over the suite)", ""]
    if plots:
        lines += ["![operating curves](operating_curves.png)", ""]
    lines += ["| curve | point | runs collided | phantom brakes [1/h] | missed lead [s/h] | "
              "driven [h] |", "|---|---|---|---|---|---|"]
    rows = [(fam, pt) for fam, pts in summary["curves"].items() for pt in pts]
    rows += [(p, {**summary["reference_points"][p], "label": "reference", "shipped": False})
             for p in summary["reference_points"]]
    for fam, pt in rows:
        label = pt["label"] + (" (shipped)" if pt.get("shipped") else "")
        lines.append(f"| {fam} | {label} | {pt['collision_runs']} | "
                     f"{_val(pt['phantom_per_h'])} | {_val(pt['missed_lead_s_per_h'])} | "
                     f"{_fmt(pt['hours'])} |")
    lines += ["", f"## Compute (pooled over the suite; share of {always})", ""]
    if plots:
        lines += ["![compute](compute.png)", ""]
    lines += ["| policy | resolver calls / detection | share of always | angle chain [ms/frame] "
              "| share of always |", "|---|---|---|---|---|"]
    for pol in order_policies(summary["compute"]):
        if pol == "oracle":
            continue
        c, t = summary["compute"][pol], summary["timing"].get(pol, {})
        lines.append(f"| {pol} | {_val(c['resolver_calls_per_detection'])} | "
                     f"{_pct(c['resolver_share_of_always'])} | "
                     f"{_val(t.get('angle_chain_ms_per_frame'))} | "
                     f"{_pct(t.get('angle_chain_share_of_always'))} |")
    lines += ["", "Angle chain: ML estimator + verifier + resolver, wall time measured in this "
              "sweep (shared machine: indicative, not reproducible bit for bit).", "",
              "## Per-scenario verdicts", ""]
    for entry in summary["per_scenario"].values():
        lines.append(f"- {entry['verdict']}")
    lines += ["", "## Per scenario", ""]
    heads = [h for _, h, _ in TABLE_METRICS]
    for scen, entry in summary["per_scenario"].items():
        pols = order_policies(entry["policies"])
        lines += [f"### {scen} ({entry['n_seeds']} seeds)", "",
                  "Mean [95 % t-interval] per run:", "",
                  "| policy | n | " + " | ".join(heads) + " |",
                  "|---|---|" + "---|" * len(heads)]
        for pol in pols:
            p = entry["policies"][pol]
            cells = [_fmt(p["metrics"][k]["mean"]) + _ci(p["metrics"][k]["ci95"])
                     for k, _, _ in TABLE_METRICS]
            lines.append(f"| {pol} | {len(p['seeds'])} | " + " | ".join(cells) + " |")
        for ref, key in ((off, "vs_off"), (always, "vs_always")):
            lines += ["", f"Paired delta against {ref} (mean [95 % bootstrap] p Wilcoxon):", "",
                      "| policy | n | " + " | ".join(heads) + " |",
                      "|---|---|" + "---|" * len(heads)]
            for pol in pols:
                st = entry["policies"][pol][key]
                if not st:
                    continue
                n_pairs = st[TABLE_METRICS[0][0]]["n"]
                lines.append(f"| {pol} | {n_pairs} | "
                             + " | ".join(_delta_cell(st[k]) for k, _, _ in TABLE_METRICS)
                             + " |")
        lines.append("")
    return "\n".join(lines)


# --------------------------------------------------------------------------------------------
# Plots


def _err(d: Mapping) -> tuple[float, float]:
    """(below, above) error-bar lengths of a value with an interval (0 without one)."""
    if d.get("ci95") is None:
        return 0.0, 0.0
    return max(d["value"] - d["ci95"][0], 0.0), max(d["ci95"][1] - d["value"], 0.0)


def _extent(summary: Mapping) -> tuple[float, float]:
    """The largest missed-lead and phantom rates drawn (upper interval ends included)."""
    pts = [p for pts in summary["curves"].values() for p in pts]
    pts += list(summary["reference_points"].values())
    def top(d: Mapping) -> float:
        if d.get("value") is None:
            return 0.0
        return d["ci95"][1] if d.get("ci95") else d["value"]
    x = max([top(p["missed_lead_s_per_h"]) for p in pts], default=0.0)
    y = max([top(p["phantom_per_h"]) for p in pts], default=0.0)
    return (x if x > 0 else 1.0), (y if y > 0 else 1.0)


# a zoom panel is added when the gates' points and intervals span less than this share of the
# full view on both axes: their labels would otherwise print over each other
ZOOM_SHARE = 0.3


def _curve_points(summary: Mapping) -> dict[str, list[Mapping]]:
    """Each gate's points that have both rates."""
    return {fam: [p for p in summary["curves"][fam]
                  if p["phantom_per_h"]["value"] is not None
                  and p["missed_lead_s_per_h"]["value"] is not None]
            for fam in summary["curves"]}


def _zoom_box(summary: Mapping) -> tuple[float, float, float, float] | None:
    """(x0, x1, y0, y1) around every gate point and its interval, with a margin; None when
    they are spread enough to read in the full view (or there are none)."""
    pts = [p for pts in _curve_points(summary).values() for p in pts]
    if len(pts) < 2:
        return None
    def span(key: str) -> tuple[float, float]:
        lo = [p[key]["ci95"][0] if p[key].get("ci95") else p[key]["value"] for p in pts]
        hi = [p[key]["ci95"][1] if p[key].get("ci95") else p[key]["value"] for p in pts]
        return min(lo), max(hi)
    (x0, x1), (y0, y1) = span("missed_lead_s_per_h"), span("phantom_per_h")
    x_hi, y_hi = _extent(summary)
    if x1 - x0 > ZOOM_SHARE * x_hi or y1 - y0 > ZOOM_SHARE * y_hi:
        return None
    # margins: a third of the span, at least 3 % of the full view; not below the full view's
    # own lower limits (rates are >= 0)
    mx, my = max(0.33 * (x1 - x0), 0.03 * x_hi), max(0.33 * (y1 - y0), 0.03 * y_hi)
    x0, x1, y0, y1 = x0 - mx, x1 + mx, y0 - my, y1 + my
    # a reference just beside the box (within another margin) is taken in whole, with half a
    # margin around it, rather than cut by the panel's edge
    for ref in summary["reference_points"].values():
        x, y = ref["missed_lead_s_per_h"]["value"], ref["phantom_per_h"]["value"]
        if x is None or y is None:
            continue
        if x0 - mx <= x <= x1 + mx and y0 - my <= y <= y1 + my:
            x0, x1 = min(x0, x - 0.5 * mx), max(x1, x + 0.5 * mx)
            y0, y1 = min(y0, y - 0.5 * my), max(y1, y + 0.5 * my)
    return (max(x0, -0.04 * x_hi), x1, max(y0, -0.04 * y_hi), y1)


def _draw_curves(ax, summary: Mapping) -> list[tuple]:
    """The gates' curves (stars, collision rings) and the references on ``ax``; returns the
    point labels to place (:func:`_place_labels`), ``(x, y, text, colour)``."""
    placed: list[tuple] = []
    order = summary["policies"]  # the colours of compute.png and of every other plot
    collided_label = False
    for fam, pts in _curve_points(summary).items():
        if not pts:
            continue
        colour = policy_colour(fam, order)
        xs = [p["missed_lead_s_per_h"]["value"] for p in pts]
        ys = [p["phantom_per_h"]["value"] for p in pts]
        xerr = np.array([_err(p["missed_lead_s_per_h"]) for p in pts]).T
        yerr = np.array([_err(p["phantom_per_h"]) for p in pts]).T
        ax.errorbar(xs, ys, xerr=xerr, yerr=yerr, fmt="-o", color=colour, ms=5, capsize=3,
                    lw=1.5, elinewidth=0.8, alpha=0.9, label=f"{fam} ({len(pts)} point"
                    f"{'' if len(pts) == 1 else 's'})")
        for p, x, y in zip(pts, xs, ys, strict=True):
            if p.get("shipped"):
                ax.plot(x, y, marker="*", ms=17, color=colour, mec="black", mew=1.0,
                        zorder=5, ls="none")
            if p["collision_runs"]:
                ax.plot(x, y, marker="o", ms=15, mfc="none", mec="red", mew=2.0, zorder=6,
                        ls="none", label=None if collided_label else "runs with a collision")
                collided_label = True
            text = p["label"] if len(pts) > 1 else ""
            if p["collision_runs"]:
                text = f"{text}, {p['collision_runs']} coll." if text \
                    else f"{p['collision_runs']} coll."
            if text:  # the family's colour: the ring already marks the collisions
                placed.append((x, y, text, colour))
    markers = {"off": "s", "always": "^"}
    # the references are drawn above the curves' stars and collision rings (zorder 5-6): a
    # gate whose shipped point lands on always's must not hide always (the star is larger)
    reference_zorder = 7
    for pol, p in summary["reference_points"].items():
        x, y = p["missed_lead_s_per_h"]["value"], p["phantom_per_h"]["value"]
        if x is None or y is None:
            continue
        ax.errorbar([x], [y], xerr=np.array([_err(p["missed_lead_s_per_h"])]).T,
                    yerr=np.array([_err(p["phantom_per_h"])]).T, fmt=markers.get(pol, "D"),
                    color=policy_colour(pol, order), ms=9, capsize=3, mec="black",
                    label=f"{pol} (reference)", zorder=reference_zorder)
        if p["collision_runs"]:
            ax.plot(x, y, marker="o", ms=17, mfc="none", mec="red", mew=2.0, ls="none",
                    zorder=reference_zorder,
                    label=None if collided_label else "runs with a collision")
            collided_label = True
            placed.append((x, y, f"{pol}, {p['collision_runs']} coll.", "red"))
    ax.set_xlabel("missed-lead time [s per hour driven]")
    ax.set_ylabel("phantom brake events [per hour driven]")
    ax.grid(alpha=0.3)
    return placed


# the smallest vertical distance [points] between two point labels, and their offset right
LABEL_SPACING_PT = 11.0
LABEL_OFFSET_PT = 13.0  # clear of the collision ring (radius 7.5-8.5 points)


def _spread(ys: list[float], gap: float) -> list[float]:
    """Positions for labels at ascending ``ys``, at least ``gap`` apart: labels that would
    overlap form a block centred on their points' mean, blocks merged until none overlap."""
    blocks = [[y] for y in ys]  # each block: the points' ys it holds
    def placed(block: list[float]) -> list[float]:
        mid = sum(block) / len(block)
        return [mid + (k - (len(block) - 1) / 2) * gap for k in range(len(block))]
    merged = True
    while merged:
        merged = False
        for k in range(len(blocks) - 1):
            if placed(blocks[k + 1])[0] - placed(blocks[k])[-1] < gap:
                blocks[k:k + 2] = [blocks[k] + blocks[k + 1]]
                merged = True
                break
    return [y for block in blocks for y in placed(block)]


def _place_labels(ax, labels: list[tuple]) -> None:
    """Annotate ``(x, y, text, colour)`` points right of each point, the labels pushed apart
    vertically (in display space, after the layout) so that none prints over another; a thin
    leader joins a label that had to move to its point."""
    fig = ax.figure
    fig.canvas.draw()  # the layout engine's final positions, for the display transform
    to_display = ax.transData
    pt = fig.dpi / 72.0
    inside = []
    x_lo, x_hi = sorted(ax.get_xlim())
    y_lo, y_hi = sorted(ax.get_ylim())
    for x, y, text, colour in labels:
        if x_lo <= x <= x_hi and y_lo <= y <= y_hi:  # a zoom panel's labels of its own points
            inside.append((*to_display.transform((x, y)), x, y, text, colour))
    inside.sort(key=lambda item: item[1])
    ys = _spread([item[1] for item in inside], LABEL_SPACING_PT * pt)
    for (_, yd, x, y, text, colour), y_new in zip(inside, ys, strict=True):
        dy = (y_new - yd) / pt
        moved = abs(dy) > 2.0
        ax.annotate(text, (x, y), textcoords="offset points",
                    xytext=(LABEL_OFFSET_PT + (6.0 if moved else 0.0), dy - 3.0),
                    fontsize=7.5, color=colour, zorder=9,
                    bbox=dict(boxstyle="round,pad=0.1", fc="white", ec="none", alpha=0.75),
                    arrowprops=dict(arrowstyle="-", color=colour, lw=0.6, alpha=0.7)
                    if moved else None)


def plot_operating_curves(path: Path, summary: Mapping) -> None:
    """Phantom brake events per hour against missed-lead seconds per hour, one curve per
    gate, one point per threshold, 95 % intervals on both axes, collisions marked, the
    shipped threshold a star, off and always as references. When the gates' points crowd
    a small part of the view (:data:`ZOOM_SHARE`), a second panel shows them enlarged, with
    their labels, and the full view marks the zoomed box."""
    plt = pyplot()
    zoom = _zoom_box(summary)
    if zoom is None:
        fig, ax = plt.subplots(figsize=(9.5, 6.2), layout="constrained")
        axes = (ax,)
    else:
        fig, axes = plt.subplots(1, 2, figsize=(13.5, 6.2), layout="constrained",
                                 width_ratios=(1.0, 1.15))
        ax = axes[0]
    full_labels = _draw_curves(ax, summary)
    # room for the labels right and above, and points on 0 clear of the axes
    x_hi, y_hi = _extent(summary)
    ax.set_xlim(-0.04 * x_hi, 1.15 * x_hi)
    ax.set_ylim(-0.04 * y_hi, 1.1 * y_hi)
    n = len(summary["seeds"])
    # two lines: one would be wider than the axes, which the legend on the right narrows,
    # and the layout clips a title wider than the figure
    ax.set_title(f"Closed-loop operating curves: {len(summary['scenarios'])} scenarios x "
                 f"{n} seeds\n95 % bootstrap intervals over seeds", fontsize=11)
    if zoom is not None:
        x0, x1, y0, y1 = zoom
        ax.add_patch(plt.Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, ls="--", lw=1.0,
                                   ec="0.35", zorder=8))
        zoom_labels = _draw_curves(axes[1], summary)
        axes[1].set_xlim(x0, x1)
        axes[1].set_ylim(y0, y1)
        axes[1].set_title("the gates' points enlarged (dashed box on the left)", fontsize=11)
    ax.plot([], [], marker="*", ms=13, color="white", mec="black", ls="none",
            label="shipped threshold")
    axes[-1].legend(*ax.get_legend_handles_labels(), fontsize=8, loc="upper left",
                    bbox_to_anchor=(1.01, 1.0), frameon=False)
    if zoom is None:
        _place_labels(ax, full_labels)
    else:
        # the full view labels only the references outside the box; the panel the rest
        x0, x1, y0, y1 = zoom
        _place_labels(ax, [lb for lb in full_labels
                           if not (x0 <= lb[0] <= x1 and y0 <= lb[1] <= y1)])
        _place_labels(axes[1], zoom_labels)
    save_figure(fig, path, dpi=110)


def plot_compute(path: Path, summary: Mapping) -> None:
    """Per policy, resolver calls per detection and angle-chain ms per frame as a share of
    always's [%], with 95 % bootstrap intervals."""
    plt = pyplot()
    pols = [p for p in order_policies(summary["compute"]) if p != "oracle"]
    fig, axes = plt.subplots(1, 2, figsize=(11, 0.45 * len(pols) + 1.8), sharey=True,
                             layout="constrained")
    panels = ((axes[0], "resolver calls per detection [% of always]",
               lambda p: summary["compute"][p]["resolver_share_of_always"]),
              (axes[1], "angle-chain wall time per frame [% of always]\n(shared machine: "
                        "indicative)",
               lambda p: summary["timing"].get(p, {}).get("angle_chain_share_of_always", {})))
    ys = np.arange(len(pols))
    for ax, label, get in panels:
        for y, pol in zip(ys, pols, strict=True):
            d = get(pol) or {}
            if d.get("value") is None:
                continue
            v = 100 * d["value"]
            err = np.array([[100 * e] for e in _err(d)])
            ax.barh(y, v, color=policy_colour(pol, summary["policies"]), alpha=0.75,
                    xerr=err, capsize=3)
            right = v + float(err[1, 0])  # the label clear of the error bar
            ax.annotate(f"{v:.0f} %", (right, y), textcoords="offset points",
                        xytext=(5, -3), fontsize=8, va="center")
        ax.axvline(100, color="black", lw=0.8, ls="--")
        ax.set_xlabel(label)
        ax.set_xlim(0, max(115, ax.get_xlim()[1] * 1.08))
        ax.grid(alpha=0.3, axis="x")
    axes[0].set_yticks(ys, pols, fontsize=8.5)
    axes[0].invert_yaxis()
    fig.suptitle(f"Compute against always ({len(summary['seeds'])} seeds, pooled over "
                 f"{len(summary['scenarios'])} scenarios)", fontsize=11)
    save_figure(fig, path, dpi=110)


def write_study_report(root: Path, results: Sequence[dict], design: Mapping, *,
                       plots: bool = True, command: str | None = None) -> dict:
    """Write study.json, study.md and (``plots``) operating_curves.png and compute.png into
    ``root``; returns the summary."""
    root = Path(root)
    summary = study_summary(results, design)
    write_json(root / "study.json", summary)
    write_atomic(root / "study.md", study_markdown(summary, command=command, plots=plots))
    if plots and summary["scenarios"]:
        plot_operating_curves(root / "operating_curves.png", summary)
        plot_compute(root / "compute.png", summary)
    return summary
