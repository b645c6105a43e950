"""Writing runs and comparisons: per-frame JSON Lines, metrics.json, summary.json/.md, plots.

Files are written atomically (temporary file in the same folder, then ``os.replace``), so an
interrupted run never leaves a half-written result behind.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from harness.loop import EpisodeLog

__all__ = ["write_atomic", "write_run", "json_ready", "plot_time_series", "plot_metrics"]


def json_ready(value: object) -> object:
    """Plain JSON values; NaN and inf become null (JSON has neither)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, (np.floating, np.integer)):
        return json_ready(value.item())
    if isinstance(value, Mapping):
        return {str(k): json_ready(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_ready(v) for v in value]
    return value


def write_atomic(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_run(out_dir: Path, log: EpisodeLog, metrics: Mapping, timing: Mapping,
              command: str) -> None:
    """``frames.jsonl`` (one row per frame) and ``metrics.json`` (metrics, then timing)."""
    rows = "".join(json.dumps(json_ready(dataclasses.asdict(f)), sort_keys=True) + "\n"
                   for f in log.frames)
    write_atomic(out_dir / "frames.jsonl", rows)
    doc = {"scenario": log.scenario, "policy": log.spec.policy, "seed": log.spec.seed,
           "sampled": dict(log.sampled), "command": command, "metrics": metrics,
           "timing": timing}
    write_atomic(out_dir / "metrics.json", json.dumps(json_ready(doc), indent=2,
                                                      sort_keys=True) + "\n")


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")  # files only, no display
    import matplotlib.pyplot as plt

    return plt


def plot_time_series(path: Path, logs: Mapping[str, EpisodeLog]) -> None:
    """One seed, every policy: ego speed, acceleration, true and used gap, selected lead."""
    plt = _pyplot()
    fig, axes = plt.subplots(4, 1, figsize=(9, 9), sharex=True)
    for policy, log in logs.items():
        t = [f.time_s for f in log.frames]
        axes[0].plot(t, [f.ego_speed_mps for f in log.frames], label=policy)
        axes[1].plot(t, [f.ego_accel_mps2 for f in log.frames], label=policy)
        axes[2].plot(t, [f.est_gap_m for f in log.frames], label=f"{policy} (used)")
        lead = [np.nan if f.selected_lead is None else f.selected_lead for f in log.frames]
        axes[3].step(t, lead, where="post", label=policy)
    first = next(iter(logs.values()))
    axes[2].plot([f.time_s for f in first.frames], [f.true_gap_m for f in first.frames], "k--",
                 label="true lead gap (first policy)")
    for ax, label in zip(axes, ("ego speed [m/s]", "ego accel [m/s²]", "gap [m]",
                                "selected lead id"), strict=True):
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, ncol=3)
    axes[2].legend(fontsize=7, ncol=2)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(f"{first.scenario}, seed {first.spec.seed}")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)


def plot_metrics(path: Path, per_seed: Mapping[str, Sequence[Mapping]],
                 keys: Sequence[str], title: str) -> None:
    """Per metric, the mean per policy with every seed as a dot."""
    plt = _pyplot()
    cols = 3
    rows = int(math.ceil(len(keys) / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(4 * cols, 2.8 * rows), squeeze=False)
    policies = list(per_seed)
    for ax, key in zip(axes.ravel(), keys, strict=False):
        for i, pol in enumerate(policies):
            vals = [m[key] for m in per_seed[pol] if m.get(key) is not None]
            if vals:
                ax.bar(i, float(np.mean(vals)), color=f"C{i}", alpha=0.6)
                ax.plot([i] * len(vals), vals, "k.", ms=4)
        ax.set_xticks(range(len(policies)), policies, fontsize=8)
        ax.set_title(key, fontsize=9)
        ax.grid(alpha=0.3, axis="y")
    for ax in axes.ravel()[len(keys):]:
        ax.set_visible(False)
    fig.suptitle(title)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)
