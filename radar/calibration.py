"""Threshold calibration for the TW I470257 gate from simulated single- and two-target snapshots.

The patent sets T1 (on K) and T2 (on the pair-angle std) where the simulated distributions for
one target and for several targets cross (Figures 3 and 4, [0040] and [0045]). This module
draws those snapshots and finds the crossings; ``scripts/calibrate_defaults.py`` runs it on the
default array and writes ``radar/data/default_thresholds.json``, which the harness loads.

Snapshot model: r = sum_i s_i a(theta_i) + n, n ~ CN(0, I), so the SNR of the strongest source
is |s_1|^2 per channel. Sampled per trial (all uniform):
  - SNR of the strongest source in [snr_db_low, snr_db_high] dB;
  - its azimuth inside the FOV;
  - two-target trials: the second source's power ratio in [-overlap_margin_db, 0] dB (the
    radar's overlap definition), its separation in [sep_low, sep_high] beamwidths (either side,
    redrawn until inside the FOV) and its relative phase in [0, 2 pi).
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from scipy import stats

from radar.config import UniformLinearArray
from radar.errors import check_int, check_real
from radar.verify import VerifierConfig, verify_snapshots

__all__ = [
    "CalibrationSpec",
    "simulate_snapshots",
    "crossing_threshold",
    "calibrate",
    "DEFAULT_THRESHOLDS_PATH",
    "load_thresholds",
    "default_verifier_config",
]

DEFAULT_THRESHOLDS_PATH = Path(__file__).parent / "data" / "default_thresholds.json"


@dataclass(frozen=True, kw_only=True)
class CalibrationSpec:
    trials: int = 20000  # per class
    snr_db_low: float = 15.0  # [dB] per channel, strongest source
    snr_db_high: float = 40.0  # [dB]
    overlap_margin_db: float = 10.0  # [dB] second source at most this much weaker
    separation_bw_low: float = 0.1  # [beamwidths]
    separation_bw_high: float = 1.0  # [beamwidths]

    def __post_init__(self) -> None:
        owner = type(self).__name__
        check_int(owner, "trials", self.trials, minimum=100)
        check_real(owner, "snr_db_low", self.snr_db_low, low=-20.0, high=80.0)
        check_real(owner, "snr_db_high", self.snr_db_high, low=self.snr_db_low, high=80.0)
        check_real(owner, "overlap_margin_db", self.overlap_margin_db, low=0.0, low_open=True)
        check_real(owner, "separation_bw_low", self.separation_bw_low, low=0.0, low_open=True)
        check_real(owner, "separation_bw_high", self.separation_bw_high,
                   low=self.separation_bw_low, high=2.0)


def simulate_snapshots(rng: np.random.Generator, array: UniformLinearArray,
                       spec: CalibrationSpec) -> tuple[np.ndarray, np.ndarray]:
    """(single, multi) snapshots, each of shape ``(trials, N)``."""
    n, m = array.n_antennas, spec.trials
    fov = math.radians(array.fov_deg)
    snr = 10 ** (rng.uniform(spec.snr_db_low, spec.snr_db_high, (2, m)) / 10)
    theta1 = rng.uniform(-fov, fov, (2, m))
    phase1 = np.exp(1j * rng.uniform(0, 2 * math.pi, (2, m)))
    first = (np.sqrt(snr) * phase1)[..., None] * array.steering(theta1)  # (2, M, N)

    ratio = 10 ** (rng.uniform(-spec.overlap_margin_db, 0.0, m) / 20)
    sep = rng.uniform(spec.separation_bw_low, spec.separation_bw_high, m) * array.beamwidth_rad
    side = np.where(rng.uniform(size=m) < 0.5, -1.0, 1.0)
    theta2 = theta1[1] + side * sep
    outside = np.abs(theta2) > fov
    theta2[outside] = theta1[1][outside] - side[outside] * sep[outside]  # the other side
    # If neither side fits (sep > FOV), move the first source so that the pair straddles 0.
    still = np.abs(theta2) > fov
    theta1[1][still] = -sep[still] / 2
    theta2[still] = sep[still] / 2
    first[1][still] = ((np.sqrt(snr[1]) * phase1[1])[still, None]
                       * array.steering(theta1[1][still]))
    phase2 = np.exp(1j * rng.uniform(0, 2 * math.pi, m))
    second = (np.sqrt(snr[1]) * ratio * phase2)[:, None] * array.steering(theta2)

    noise = (rng.standard_normal((2, m, n)) + 1j * rng.standard_normal((2, m, n))) / math.sqrt(2)
    return first[0] + noise[0], first[1] + second + noise[1]


def crossing_threshold(single: np.ndarray, multi: np.ndarray) -> float:
    """Where the two (Gaussian-KDE) densities cross between the class medians: the patent's
    rule. Non-finite values (K = +inf) are clipped to the largest finite value first."""
    def finite(x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        top = np.max(x[np.isfinite(x)])
        return np.where(np.isfinite(x), x, top)

    a, b = finite(single), finite(multi)
    lo, hi = sorted((float(np.median(a)), float(np.median(b))))
    grid = np.linspace(lo, hi, 2001)
    diff = stats.gaussian_kde(a)(grid) - stats.gaussian_kde(b)(grid)
    sign_change = np.nonzero(np.diff(np.sign(diff)) != 0)[0]
    if sign_change.size == 0:
        return float(0.5 * (lo + hi))
    # The crossing nearest the midpoint, linearly interpolated.
    i = sign_change[np.argmin(np.abs(grid[sign_change] - 0.5 * (lo + hi)))]
    x0, x1, y0, y1 = grid[i], grid[i + 1], diff[i], diff[i + 1]
    return float(x0 - y0 * (x1 - x0) / (y1 - y0))


def calibrate(*, seed: int, array: UniformLinearArray, spec: CalibrationSpec) -> dict:
    """Run the Monte Carlo and return the thresholds with the figures that justify them."""
    rng = np.random.default_rng(seed)
    single, multi = simulate_snapshots(rng, array, spec)
    probe = dict(spacing_wavelengths=array.spacing_wavelengths, fov_deg=array.fov_deg,
                 k_threshold_db=0.0, std_threshold_deg=1e9)
    rs, rm = verify_snapshots(single, **probe), verify_snapshots(multi, **probe)
    t1 = crossing_threshold(rs.k_db, rm.k_db)
    t2 = crossing_threshold(rs.angle_std_deg, rm.angle_std_deg)
    cfg = dict(spacing_wavelengths=array.spacing_wavelengths, fov_deg=array.fov_deg,
               k_threshold_db=t1, std_threshold_deg=t2)
    ok_single = verify_snapshots(single, **cfg).reliable
    ok_multi = verify_snapshots(multi, **cfg).reliable
    return {
        "k_threshold_db": round(t1, 6),
        "std_threshold_deg": round(t2, 6),
        "rule": "crossing point of the single- and two-target densities (TW I470257 [0040], "
                "[0045])",
        "seed": seed,
        "array": asdict(array),
        "spec": asdict(spec),
        "single_target_reliable_rate": float(np.mean(ok_single)),
        "two_target_flagged_rate": float(np.mean(~ok_multi)),
        "median_k_db": {"single": float(np.median(rs.k_db)), "two": float(np.median(rm.k_db))},
        "median_std_deg": {"single": float(np.median(rs.angle_std_deg)),
                           "two": float(np.median(rm.angle_std_deg))},
    }


def load_thresholds(path: Path | str = DEFAULT_THRESHOLDS_PATH) -> dict:
    with open(path, encoding="utf-8") as fh:
        return json.load(fh)


def default_verifier_config() -> VerifierConfig:
    """The shipped thresholds (``radar/data/default_thresholds.json``)."""
    data = load_thresholds()
    return VerifierConfig(k_threshold_db=data["k_threshold_db"],
                          std_threshold_deg=data["std_threshold_deg"])
