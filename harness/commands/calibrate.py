"""``acc-harness calibrate``: the verifier's thresholds and how good the gate is (issue 6).

Runs :func:`radar.calibration.run_study` on the array of the (optionally overridden) radar
config and writes to ``--out``:

- ``fig3_k_hist.png`` / ``fig4_std_hist.png``: K and pair-angle std, one target against two,
  with the crossing thresholds (the project's versions of TW I470257 Figures 3 and 4);
- ``roc.png`` (every detector, all SNRs), ``roc_per_snr.png`` (one panel per SNR bin),
  ``pd_vs_separation.png`` (Pd at the Neyman-Pearson threshold for ``--pfa``);
- ``thresholds.json``: ``k_threshold_db``, ``std_threshold_deg``, ``rule``, ``command``, the
  NP thresholds and every detector's AUC and rates; ``radar.calibration.load_verifier_config``
  reads it;
- ``summary.md``: the summary table.

``--traffic-seeds N`` adds the same K / std distributions from the detections of N
``dense-highway-v1`` runs (policy ``verify``), labelled by the truth overlap flag.
"""

from __future__ import annotations

import argparse
import json
import math
import tomllib
from pathlib import Path

import numpy as np

from harness.cli import _int_at_least
from scenarios.schema import flatten_dotted

NAME = "calibrate"
HELP = "verifier calibration: K / std histograms, thresholds, ROC against the alternatives"

TRAFFIC_SCENARIO = "dense-highway-v1"


def _range(text: str) -> tuple[float, float]:
    parts = text.split(":")
    try:
        lo, hi = (float(p) for p in parts) if len(parts) == 2 else (None, None)
    except ValueError:
        lo = hi = None
    if lo is None or not (math.isfinite(lo) and math.isfinite(hi)) or lo > hi:
        raise argparse.ArgumentTypeError(f"expected LO:HI with finite numbers LO <= HI; "
                                         f"got {text!r}")
    return lo, hi


def _fraction(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number in (0, 0.5]; got {text!r}") from None
    if not 0 < value <= 0.5:
        raise argparse.ArgumentTypeError(f"expected a number in (0, 0.5]; got {text!r}")
    return value


def _non_negative(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number >= 0; got {text!r}") from None
    if not (value >= 0 and math.isfinite(value)):
        raise argparse.ArgumentTypeError(f"expected a finite number >= 0; got {text!r}")
    return value


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--config", default=None, metavar="RADAR.toml",
                        help="dotted radar overrides, as in a scenario's [radar] table")
    parser.add_argument("--antennas", type=_int_at_least(3), default=None, metavar="N",
                        help="number of antennas (overrides array.n_antennas)")
    parser.add_argument("--snr-db", type=_range, default=(15.0, 40.0), metavar="LO:HI",
                        help="SNR of the strongest source per channel [dB] (default 15:40; "
                             "write --snr-db=LO:HI when LO is negative)")
    parser.add_argument("--separation-bw", type=_range, default=(0.1, 1.0), metavar="LO:HI",
                        help="second source's separation [beamwidths] (default 0.1:1)")
    parser.add_argument("--trials", type=_int_at_least(100), default=20000, metavar="M",
                        help="trials per class (default 20000)")
    parser.add_argument("--seed", type=_int_at_least(0), default=20261213, metavar="S")
    parser.add_argument("--pfa", type=_fraction, default=0.05,
                        help="single-target false-alarm rate of the Neyman-Pearson thresholds "
                             "and of the GLRT (default 0.05)")
    parser.add_argument("--gain-error-db", type=_non_negative, default=0.0, metavar="STD",
                        help="per-channel gain error std [dB] (default 0)")
    parser.add_argument("--phase-error-deg", type=_non_negative, default=0.0, metavar="STD",
                        help="per-channel phase error std [deg] (default 0)")
    parser.add_argument("--no-cell-offset", action="store_true",
                        help="targets on the cell centre (no scalloping loss)")
    parser.add_argument("--harmful-bound-deg", type=_non_negative, default=1.0, metavar="DEG",
                        help="an overlap is harmful when the ML angle misses both targets by "
                             "more than this (default 1)")
    parser.add_argument("--traffic-seeds", type=_int_at_least(0), default=0, metavar="N",
                        help=f"also histogram K / std of {TRAFFIC_SCENARIO} detections from "
                             f"seeds 0..N-1 (default 0: none)")
    parser.add_argument("--traffic-frames", type=_int_at_least(1), default=None, metavar="F",
                        help="truncate each traffic run to F frames")
    parser.add_argument("--out", required=True, help="output folder")


def load_radar_config(path: str | None, antennas: int | None):
    """The default :class:`RadarConfig` with the TOML's dotted overrides (top level or under
    a ``[radar]`` table) and ``--antennas`` applied."""
    from harness.cli import UsageError
    from harness.overrides import apply_radar_overrides
    from radar.config import RadarConfig

    overrides: dict[str, object] = {}
    if path is not None:
        try:
            with open(path, "rb") as fh:
                data = tomllib.load(fh)
        except OSError as exc:
            raise UsageError(f"argument --config: cannot read {path!r}: "
                             f"{exc.strerror or exc}") from None
        except tomllib.TOMLDecodeError as exc:
            raise UsageError(f"argument --config: {path!r} is not valid TOML: {exc}") from None
        if set(data) == {"radar"} and isinstance(data["radar"], dict):
            data = data["radar"]
        overrides = flatten_dotted(data)
    if antennas is not None:
        overrides["array.n_antennas"] = antennas
    return apply_radar_overrides(RadarConfig(), overrides)


def traffic_statistics(seeds: int, *, radar=None, max_frames: int | None = None) -> dict:
    """K and std of every verified detection of ``dense-highway-v1`` runs (policy ``verify``,
    seeds 0..seeds-1), split by the truth overlap flag; cells without objects (false alarms)
    are left out. Returns ``{"k_db": (single, overlap), "std_deg": (single, overlap)}``."""
    from harness.loop import RunSpec, run_episode
    from radar.config import RadarConfig
    from scenarios.registry import load_scenario

    radar = radar or RadarConfig()
    k: dict[bool, list[float]] = {True: [], False: []}
    s: dict[bool, list[float]] = {True: [], False: []}

    def hook(world, state, overlay) -> None:
        for mark in overlay.detections:
            if mark.truth_points and mark.reliable is not None:  # a real, verified cell
                k[mark.overlap].append(mark.k_db)
                s[mark.overlap].append(mark.angle_std_deg)

    scenario = load_scenario(TRAFFIC_SCENARIO)
    for seed in range(seeds):
        run_episode(scenario, RunSpec(policy="verify", seed=seed, radar=radar,
                                      max_frames=max_frames), frame_hook=hook)
    return {"k_db": (np.array(k[False]), np.array(k[True])),
            "std_deg": (np.array(s[False]), np.array(s[True]))}


def _hist(path: Path, single: np.ndarray, multi: np.ndarray, threshold: float, xlabel: str,
          title: str, traffic: tuple[np.ndarray, np.ndarray] | None = None) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from radar.calibration import _finite

    both = _finite(np.concatenate([single, multi]))
    a, b = both[:single.size], both[single.size:]
    hi = float(np.percentile(both, 99.5))
    lo = float(np.min(both))
    bins = np.linspace(lo, hi, 81)
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.hist(np.clip(a, lo, hi), bins=bins, density=True, histtype="step", lw=1.5,
            label="one target (simulated)")
    ax.hist(np.clip(b, lo, hi), bins=bins, density=True, histtype="step", lw=1.5,
            label="two targets (simulated)")
    if traffic is not None:
        for arr, lab, ls in ((traffic[0], "single cells (traffic)", "--"),
                             (traffic[1], "overlap cells (traffic)", ":")):
            if arr.size:
                ax.hist(np.clip(_finite(arr), lo, hi), bins=bins, density=True,
                        histtype="step", ls=ls, lw=1.2, label=f"{lab}, n={arr.size}")
    ax.axvline(threshold, color="k", lw=1, label=f"crossing threshold {threshold:.2f}")
    ax.set_xlabel(xlabel + " (last bin: everything above)")
    ax.set_ylabel("density")
    ax.set_title(title)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _plots(out: Path, study: dict, traffic: dict | None) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ks, km = study["_gate"]["k_db"]
    ss, sm = study["_gate"]["std_deg"]
    _hist(out / "fig3_k_hist.png", ks, km, study["k_threshold_db"], "K = 10 log10(l1/l2) [dB]",
          "K, one target against two (cf. TW I470257 Fig. 3)",
          None if traffic is None else traffic["k_db"])
    _hist(out / "fig4_std_hist.png", ss, sm, study["std_threshold_deg"],
          "std of pair angles [deg]", "Pair-angle std, one target against two (cf. Fig. 4)",
          None if traffic is None else traffic["std_deg"])

    dets = study["detectors"]
    fig, ax = plt.subplots(figsize=(6, 5))
    for name, d in dets.items():
        ax.plot(d["roc"]["pfa"], d["roc"]["pd"], label=f"{name} (AUC {d['auc']:.3f})")
        ax.plot([d["operating_pfa"]], [d["operating_pd"]], "o", ms=4,
                color=ax.lines[-1].get_color())
    ax.plot([0, 1], [0, 1], color="0.7", lw=0.8)
    ax.set_xscale("symlog", linthresh=1e-2)
    ax.set_xlim(0, 1)
    ax.set_xlabel("false-alarm rate on single targets")
    ax.set_ylabel("detection rate on two-target cells")
    ax.set_title("ROC, all SNRs (dots: operating points)")
    ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    fig.savefig(out / "roc.png", dpi=100)
    plt.close(fig)

    edges = study["snr_bin_edges_db"]
    nb = len(edges) - 1
    fig, axes = plt.subplots(1, nb, figsize=(3.2 * nb, 3.4), squeeze=False)
    for i in range(nb):
        ax = axes[0, i]
        for name, d in dets.items():
            roc = d["roc_per_snr_bin"][i]
            if roc is not None:
                ax.plot(roc["pfa"], roc["pd"], label=name)
        ax.plot([0, 1], [0, 1], color="0.7", lw=0.8)
        ax.set_title(f"{edges[i]:g}-{edges[i + 1]:g} dB", fontsize=9)
        ax.set_xlabel("Pfa")
        if i == 0:
            ax.set_ylabel("Pd")
            ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "roc_per_snr.png", dpi=100)
    plt.close(fig)

    sep = np.asarray(study["separation_bin_edges_bw"])
    mid = 0.5 * (sep[1:] + sep[:-1])
    fig, ax = plt.subplots(figsize=(6, 4))
    for name, d in dets.items():
        pd = [np.nan if v is None else v for v in d["np_pd_per_separation_bin"]]
        ax.plot(mid, pd, "o-", ms=3, label=name)
    ax.set_xlabel("separation [beamwidths]")
    ax.set_ylabel(f"Pd at Pfa = {study['np_thresholds']['pfa']:g}")
    ax.set_ylim(0, 1.02)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "pd_vs_separation.png", dpi=100)
    plt.close(fig)


def _fmt(x: object, digits: int = 3) -> str:
    if x is None:
        return "—"
    if isinstance(x, float):
        return f"{x:.{digits}f}"
    return str(x)


def summary_markdown(doc: dict) -> str:
    """The summary table of a ``thresholds.json`` document."""
    spec, np_t = doc["spec"], doc["np_thresholds"]
    lines = [
        f"# Verifier calibration, seed {doc['seed']}",
        "",
        f"`{doc['command']}`",
        "",
        f"Array: {doc['array']['n_antennas']} antennas, d = "
        f"{doc['array']['spacing_wavelengths']} λ, FOV ±{doc['array']['fov_deg']}°. "
        f"{spec['trials']} trials per class, SNR {spec['snr_db_low']:g}–"
        f"{spec['snr_db_high']:g} dB, second source 0 to −{spec['overlap_margin_db']:g} dB, "
        f"{spec['separation_bw_low']:g}–{spec['separation_bw_high']:g} beamwidths, cell "
        f"offset {'on' if spec['cell_offset'] else 'off'}, channel errors "
        f"{spec['gain_error_db_std']:g} dB / {spec['phase_error_deg_std']:g}°.",
        "",
        f"Crossing thresholds (patent rule): T1 = {doc['k_threshold_db']:.2f} dB, "
        f"T2 = {doc['std_threshold_deg']:.2f}°. Neyman–Pearson at Pfa = {np_t['pfa']:g}: "
        f"K alone {_fmt(np_t['k_threshold_db'], 2)} dB, std alone "
        f"{_fmt(np_t['std_threshold_deg'], 2)}°, GLRT {_fmt(np_t['glrt'], 2)} "
        f"(chi-square design {np_t['glrt_chi2']:.2f}), fbss-l2 {_fmt(np_t['fbss-l2'], 2)}.",
        "",
        f"Harmful overlaps ({doc['harmful']['definition']}): "
        f"{100 * doc['harmful']['fraction_of_overlaps']:.1f} % of overlaps; single targets "
        f"exceeding the same bound by noise alone: "
        f"{100 * doc['harmful']['single_target_exceedance']:.1f} %.",
        "",
        "| detector | AUC | operating Pfa | operating Pd | Pd harmful | NP Pfa | NP Pd | "
        "NP Pd harmful | " + " | ".join(
            f"AUC {a:g}–{b:g} dB" for a, b in zip(doc["snr_bin_edges_db"][:-1],
                                                  doc["snr_bin_edges_db"][1:], strict=True))
        + " |",
        "|---" * (8 + len(doc["snr_bin_edges_db"]) - 1) + "|",
    ]
    for name, d in doc["detectors"].items():
        cells = [name, _fmt(d["auc"]), _fmt(d["operating_pfa"]), _fmt(d["operating_pd"]),
                 _fmt(d["operating_pd_harmful"]), _fmt(d["np_pfa"]), _fmt(d["np_pd"]),
                 _fmt(d["np_pd_harmful"])] + [_fmt(v) for v in d["auc_per_snr_bin"]]
        lines.append("| " + " | ".join(cells) + " |")
    sep = doc["separation_bin_edges_bw"]
    lines += ["", f"Pd against separation at the NP threshold (Pfa = {np_t['pfa']:g}):", "",
              "| detector | " + " | ".join(f"{a:.2f}–{b:.2f} bw" for a, b in
                                          zip(sep[:-1], sep[1:], strict=True)) + " |",
              "|---" * len(sep) + "|"]
    for name, d in doc["detectors"].items():
        lines.append("| " + " | ".join([name] + [_fmt(v, 2) for v in
                                                  d["np_pd_per_separation_bin"]]) + " |")
    lines += ["", "Operating points: patent and k-only / std-only at the crossing thresholds, "
              "glrt at its chi-square threshold, fbss-l2 at its NP threshold. The patent ROC "
              "moves both thresholds along the line through (T1, T2): flagged when "
              "K <= T1 (1 - c) or std >= T2 (1 + c)."]
    if "traffic" in doc:
        t = doc["traffic"]
        lines += ["", f"Traffic ({t['scenario']}, {t['seeds']} seeds): "
                  f"{t['single_cells']} single and {t['overlap_cells']} overlap cells; "
                  f"medians K {_fmt(t['median_k_db']['single'], 1)} / "
                  f"{_fmt(t['median_k_db']['overlap'], 1)} dB, std "
                  f"{_fmt(t['median_std_deg']['single'], 2)} / "
                  f"{_fmt(t['median_std_deg']['overlap'], 2)}°; at the crossing thresholds "
                  f"the gate flags {_fmt(t['flagged_single'])} of single and "
                  f"{_fmt(t['flagged_overlap'])} of overlap cells."]
    return "\n".join(lines) + "\n"


def run(args: argparse.Namespace, command_line: str) -> int:
    from harness.cli import UsageError
    from harness.report import json_ready, write_atomic
    from radar.calibration import StudySpec, run_study, thresholds_document

    if args.traffic_frames is not None and args.traffic_seeds == 0:
        raise UsageError("argument --traffic-frames: needs --traffic-seeds N with N >= 1")
    radar = load_radar_config(args.config, args.antennas)
    spec = StudySpec(trials=args.trials, snr_db_low=args.snr_db[0], snr_db_high=args.snr_db[1],
                     overlap_margin_db=radar.detection.overlap_margin_db,
                     separation_bw_low=args.separation_bw[0],
                     separation_bw_high=args.separation_bw[1],
                     cell_offset=not args.no_cell_offset, window=radar.window,
                     gain_error_db_std=args.gain_error_db,
                     phase_error_deg_std=args.phase_error_deg, pfa=args.pfa,
                     harmful_bound_deg=args.harmful_bound_deg)
    study = run_study(seed=args.seed, array=radar.array, spec=spec)
    doc = thresholds_document(study, command_line)
    traffic = None
    if args.traffic_seeds:
        traffic = traffic_statistics(args.traffic_seeds, radar=radar,
                                     max_frames=args.traffic_frames)
        (ks, ko), (ss, so) = traffic["k_db"], traffic["std_deg"]
        t1, t2 = doc["k_threshold_db"], doc["std_threshold_deg"]

        def flagged(k: np.ndarray, s: np.ndarray) -> float | None:
            return float(np.mean(~((k > t1) & (s < t2)))) if k.size else None

        def med(x: np.ndarray) -> float | None:
            return float(np.median(x)) if x.size else None

        doc["traffic"] = {"scenario": TRAFFIC_SCENARIO, "seeds": args.traffic_seeds,
                          "max_frames": args.traffic_frames, "single_cells": int(ks.size),
                          "overlap_cells": int(ko.size),
                          "median_k_db": {"single": med(ks), "overlap": med(ko)},
                          "median_std_deg": {"single": med(ss), "overlap": med(so)},
                          "flagged_single": flagged(ks, ss), "flagged_overlap": flagged(ko, so)}
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    _plots(out, study, traffic)
    write_atomic(out / "thresholds.json",
                 json.dumps(json_ready(doc), indent=2, sort_keys=True) + "\n")
    table = summary_markdown(json_ready(doc))
    write_atomic(out / "summary.md", table)
    print(table, end="")
    return 0
