"""Noise-only false alarms of the full map: their law, derived exactly, and measured.

A *false alarm* here is a detection of :func:`radar.detect.detect` on a noise-only region of
the map: a cell in the CFAR mask (X > alpha Z) that is also a 3 x 3 local maximum of X and
lies at range bin >= ``min_range_bin``. The ``sparse`` fidelity (:mod:`radar.sparse`) computes
the map only around the scatterers and draws the false alarms of the rest of the map from the
law derived here, so that law must be the one the full map realises.

Two rates, both per frame of the default sensor (P x Q = 141 x 128, N = 4, Hann, guard (2, 2),
training (8, 4), ``pfa`` = 1e-6, ``min_range_bin`` = 1: 140 x 128 = 17,920 eligible cells)
--------------------------------------------------------------------------------------------
- *per cell* (the CFAR mask): P(X > alpha Z) for one noise-only cell. This is what
  ``DetectionConfig.pfa`` configures; :func:`radar.detect.cfar_threshold` makes it exact.
- *per frame* (detections after peak picking): sum over eligible cells of
  P(X > alpha Z and X is a 3 x 3 maximum). Peak picking removes the mask cells that have a
  larger neighbour; at pfa = 1e-6 that is rare, so the two figures nearly coincide.

Measured on the full map (``python -m radar.false_alarms measure --frames 12000 --seed 1``,
fast fidelity, both thresholds on the same 12,000 noise-only frames; exact 95 % Poisson
intervals):

=======================  ========================  ========================  ================
threshold                mask cells per frame      detections per frame      per cell / design
=======================  ========================  ========================  ================
design pfa x cells       0.01792                                             1
independent (before)     0.0270 (0.0241-0.0301)    0.0266 (0.0238-0.0297)    1.51 (1.35-1.68)
exact (after)            0.0180 (0.0157-0.0206)    0.0177 (0.0154-0.0202)    1.00 (0.87-1.15)
=======================  ========================  ========================  ================

The excess of the old threshold is the correlated-training-cells effect: the F-distribution
threshold assumes 248 independent training cells, the Hann window makes them behave like 72
(:mod:`radar.detect`), so Z fluctuates more and the realised per-cell rate is 1.48 x pfa
(exact value, :func:`radar.detect.cfar_pfa`; the measurement above agrees). Peak picking then
removes about 3 % of the mask cells (1 - 0.971 below); that, not the correlation, is the whole
difference between the per-cell and the per-frame figures. The issue's 0.030 +- 0.003 per
frame (3,000 frames) was 1.7 x the design within its own sampling error; 12,000 frames give
1.48-1.51 x. With the exact threshold the per-cell rate is the design's, and the per-frame rate
is that times 0.971.

The law of one false alarm (derived, :func:`false_alarm_model`)
-------------------------------------------------------------
With guard cells >= 2 on each axis the cell under test (CUT) is independent of its training
cells, but the 3 x 3 neighbours that peak picking compares it with are correlated with the
CUT (Hann: -2/3 per axis at lag 1) and, weakly, with the training cells next to the guard
(lag 2). :func:`false_alarm_model` samples that joint law exactly, by importance sampling:

1. draw the noise of the whole 21 x 13 CFAR box (the 3-tap window filter of iid cells, as the
   fast fidelity does) and its training mean Z;
2. weight the draw by the probability that the CUT crosses, w = Q(N, alpha Z / sigma^2),
   and draw the CUT power X from the Gamma(N) tail above alpha Z (inverse survival function);
3. give the CUT snapshot a uniform direction on the complex N-sphere and condition the iid
   cells under the CUT's filter on that snapshot (Gaussian conditioning on a linear
   functional: z <- z + h (v - h . z) / |h|^2), which leaves the training cells untouched and
   gives the neighbours their exact conditional law;
4. keep the draw when the CUT is a 3 x 3 maximum (range neighbours outside the map ignored),
   and record X / sigma^2 and the log-parabolic offsets delta_r, delta_d.

mean(w x kept) estimates the per-cell false-detection probability, with the weighted kept
draws as the law of (X, delta_r, delta_d) given a false detection. Range bins whose training
window is cut by the map's ends (10 at each end by default) have their own alpha, Z and
neighbours and get their own estimate from the same draws.

The snapshot of a false alarm: the decision depends on the channels only through powers summed
over channels, which a common unitary rotation of the N channels leaves unchanged, and the
noise law is invariant under that rotation. So given the decision, the CUT's power and its
neighbours' powers, the snapshot's direction is uniform on the complex N-sphere: it *is* N iid
complex Gaussians conditioned on their power sum, but that power is not Gamma(N) above a fixed
threshold; it is the mixture over Z described above (the correlated training mean makes low
thresholds more likely).

Derived figures, default sensor (``python -m radar.false_alarms derive --draws 262144``,
effective sample size 87,798): crossing probability 1.002e-6 (the exact threshold's 1e-6,
recovered by the sampler); per-cell false-detection probability 0.973e-6 in the interior
(P(3 x 3 maximum | crossing) = 0.971), 0.965e-6 at range bin 1 and 0.978e-6 at range bin 140
(no neighbour beyond it); **0.01743 +- 0.00005 false detections per frame** on the whole map
(measured 0.0177, above; design pfa x cells 0.01792). X / sigma^2 given a false detection:
median 21.70, 95th percentile 24.77, against alpha N = 22.03 at the mean training power (the
low-Z draws dominate). The count per frame is Poisson: its index of dispersion in the
measurement above is 1.01. The sparse fidelity builds the model at its first frame with
``MODEL_DRAWS`` = 16,384 draws (2.7 s of CPU on the development machine; rate to 1 %) and
caches it per process, and on disk beside the package (``radar/__pycache__/false_alarms/``,
as numba caches its kernels there; a read-only install just skips it): the file holds the
model's arrays bit for bit, keyed by a hash of everything the model depends on (the CFAR
config, the map's size, the window, the channel count, the draws and their seed, and
``MODEL_FORMAT``), so every later process loads it in milliseconds.

Figures at the test's pfa = 1e-3 are compared with brute-force maps in
``tests/radar/test_false_alarms.py`` (rate, power, offsets, snapshot direction, dispersion).
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import math
import os
import sys
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
from scipy import special

from radar.config import DetectionConfig, RadarConfig
from radar.detect import ca_cfar, cfar_threshold, find_peaks, interpolate_peaks, log_parabola
from radar.windows import WINDOW_COEFFICIENTS

__all__ = [
    "MODEL_DRAWS",
    "MODEL_SEED",
    "FalseAlarmModel",
    "FalseAlarms",
    "false_alarm_model",
    "derive_false_alarm_model",
    "draw_false_alarms",
    "model_supported",
    "measure_false_alarms",
    "main",
]

MODEL_DRAWS = 16384  # importance draws per model: rate to about 1 % (1 sigma)
MODEL_SEED = 20_261_213  # the model is a fixed function of the config: same draws every run
_CHUNK = 2048  # draws per vectorised batch (about 45 MB of complex noise for N = 4)
# bump when the derivation changes, so that cached models are not reused. 2: the CFAR
# threshold's eigenvalues on one BLAS thread (models cached by format 1 hold the thresholds of
# whatever pool the deriving process had)
MODEL_FORMAT = 2
_CACHE_DIR = Path(__file__).parent / "__pycache__" / "false_alarms"


def model_supported(config: RadarConfig) -> bool:
    """Whether :func:`false_alarm_model` is exact for ``config``: guard cells >= 2 on both axes
    (the CUT independent of its training cells) and axes long enough that the CFAR box plus the
    window filter's reach does not wrap onto itself."""
    det = config.detection
    (g_r, g_d), (t_r, t_d) = det.guard_cells, det.training_cells
    wf = config.waveform
    return (min(g_r, g_d) >= 2 and wf.chirps_per_frame >= 2 * (g_d + t_d) + 5
            and wf.samples_per_chirp >= 2 * (g_r + t_r) + 5)


@dataclass(frozen=True)
class FalseAlarmModel:
    """The law of noise-only false detections for one config and channel count.

    ``cell_rate`` ``(P,)``: probability that a noise-only cell of range bin p is a detection
    (0 below ``min_range_bin``). ``row_class`` ``(P,)``: index of the training geometry of
    each range bin into ``records`` / ``cum_weights``. ``records[c]`` ``(K, 3)``: X / sigma^2,
    delta_r, delta_d of the weighted draws of class c, ``cum_weights[c]`` ``(K,)`` their
    cumulative importance weights (0 weight: draw not kept). ``crossing_rate`` ``(P,)``: the
    estimated P(X > alpha Z) (should equal pfa; a check of the sampler). ``cell_rate_se``,
    ``crossing_rate_se`` ``(P,)``: their Monte Carlo standard errors.
    """

    n_channels: int
    n_draws: int
    cell_rate: np.ndarray
    crossing_rate: np.ndarray
    cell_rate_se: np.ndarray
    crossing_rate_se: np.ndarray
    row_class: np.ndarray
    records: tuple[np.ndarray, ...]
    cum_weights: tuple[np.ndarray, ...]

    def frame_rate(self, n_doppler_bins: int) -> float:
        """Expected false detections per frame on a whole noise-only map."""
        return float(self.cell_rate.sum() * n_doppler_bins)

    def frame_rate_se(self, n_doppler_bins: int) -> float:
        """Monte Carlo standard error of :meth:`frame_rate` (the classes share draws: their
        errors are added, not combined in quadrature)."""
        return float(self.cell_rate_se.sum() * n_doppler_bins)


def _complex_normal(rng: np.random.Generator, shape: tuple[int, ...],
                    dtype: type = np.float64) -> np.ndarray:
    """CN(0, 1) iid, ``shape``; ``dtype`` of the real and imaginary parts."""
    z = rng.standard_normal(shape + (2,), dtype=dtype)
    z *= math.sqrt(0.5)
    return z.view(np.complex64 if dtype == np.float32 else np.complex128).reshape(shape)


def _filter3(z: np.ndarray, h: np.ndarray, axis: int) -> np.ndarray:
    """Valid 3-tap correlation sum_i h[i] z[.. j + i ..] along ``axis`` (length - 2)."""
    n = z.shape[axis]
    take = [slice(None)] * z.ndim

    def part(i: int) -> np.ndarray:
        take[axis] = slice(i, n - 2 + i)
        return z[tuple(take)]

    return h[0] * part(0) + h[1] * part(1) + h[2] * part(2)


@dataclass
class _ClassAccumulator:
    below: int
    above: int
    alpha: float
    m: int
    weights: list[np.ndarray] = dataclasses.field(default_factory=list)
    crossing: list[np.ndarray] = dataclasses.field(default_factory=list)
    records: list[np.ndarray] = dataclasses.field(default_factory=list)


def _draw_chunk(acc: Sequence[_ClassAccumulator], det: DetectionConfig, window: str,
                n_channels: int, k: int, rng: np.random.Generator) -> None:
    """One batch of ``k`` importance draws, recorded for every row class in ``acc``."""
    g_r, g_d = det.guard_cells
    o_r, o_d = g_r + det.training_cells[0], g_d + det.training_cells[1]
    a0, a1 = WINDOW_COEFFICIENTS[window]
    h = np.array([-0.5 * a1, a0, -0.5 * a1])
    r0 = float(h @ h)  # variance gain of one axis' filter
    hh = np.outer(h, h) / r0  # the CUT's weights on its 3 x 3 iid cells, sum hh^2 = 1
    # iid cells of the box plus the filter's reach; the CUT is box cell (o_r, o_d). Single
    # precision for the box (a Monte Carlo table: 1e-7 relative rounding is immaterial, and it
    # halves the cost); the CUT's neighbourhood is recomputed in double below.
    z = _complex_normal(rng, (k, 2 * o_r + 3, 2 * o_d + 3, n_channels), np.float32)
    h32 = h.astype(np.float32)
    field = _filter3(_filter3(z, h32, 2), h32, 1)  # (k, 2 o_r + 1, 2 o_d + 1, N), var r0^2
    power = (np.einsum("kpqn,kpqn->kpq", field.real, field.real)
             + np.einsum("kpqn,kpqn->kpq", field.imag, field.imag)).astype(float) / r0 ** 2
    row_all = power.sum(axis=2)  # (k, rows), unit noise power per cell
    row_guard = power[:, :, o_d - g_d:o_d + g_d + 1].sum(axis=2)
    dp = np.arange(-o_r, o_r + 1)
    in_guard_rows = np.abs(dp) <= g_r
    row_train = row_all - np.where(in_guard_rows, row_guard, 0.0)  # (k, rows)
    z5 = z[:, o_r - 1:o_r + 4, o_d - 1:o_d + 4, :].astype(complex)  # iid cells within 2
    z3 = z5[:, 1:4, 1:4, :]
    v0 = np.einsum("ij,kijn->kn", hh, z3)  # the CUT as drawn
    for c in acc:
        rows = (dp >= -c.below) & (dp <= c.above)
        zt = row_train[:, rows].sum(axis=1) / c.m  # training mean / sigma^2
        t = c.alpha * zt
        w = special.gammaincc(n_channels, t)  # P(X > alpha Z | training cells)
        u = rng.random(k)
        x = special.gammainccinv(n_channels, u * w)  # X | X > alpha Z, per draw
        x = np.maximum(x, t)  # guard the inverse's rounding at the threshold
        g = _complex_normal(rng, (k, n_channels))
        v = g * (np.sqrt(x) / np.linalg.norm(g, axis=1))[:, None]
        zc = z5.copy()
        zc[:, 1:4, 1:4, :] += hh[None, :, :, None] * (v - v0)[:, None, None, :]
        nb = _filter3(_filter3(zc, h, 2), h, 1) / r0  # (k, 3, 3, N): the CUT and neighbours
        pn = np.einsum("kpqn,kpqn->kpq", nb.real, nb.real) \
            + np.einsum("kpqn,kpqn->kpq", nb.imag, nb.imag)
        xc = pn[:, 1, 1]
        peak = np.ones(k, dtype=bool)
        for i in range(3):
            if (i == 0 and c.below == 0) or (i == 2 and c.above == 0):
                continue  # that range neighbour is outside the map: find_peaks ignores it
            for j in range(3):
                if i == 1 and j == 1:
                    continue
                before = (i - 1, j - 1) < (0, 0)
                peak &= (xc > pn[:, i, j]) if before else (xc >= pn[:, i, j])
        edge = c.below == 0 or c.above == 0
        d_r = np.zeros(k) if edge else log_parabola(pn[:, 0, 1], xc, pn[:, 2, 1])
        d_d = log_parabola(pn[:, 1, 0], xc, pn[:, 1, 2])
        c.weights.append(w * peak)
        c.crossing.append(w)
        c.records.append(np.stack([xc, d_r, d_d], axis=1))


def _cache_path(config: RadarConfig, n: int, n_draws: int, seed: int) -> Path:
    wf = config.waveform
    key = repr((MODEL_FORMAT, config.detection, wf.n_range_bins, wf.chirps_per_frame,
                wf.samples_per_chirp, config.window, n, n_draws, seed))
    return _CACHE_DIR / f"{hashlib.sha256(key.encode()).hexdigest()[:24]}.npz"


def _load_cached(path: Path) -> FalseAlarmModel | None:
    try:
        with np.load(path) as z:
            n_classes = int(z["n_classes"])
            arrays = {k: z[k] for k in ("cell_rate", "crossing_rate", "cell_rate_se",
                                        "crossing_rate_se", "row_class")}
            records = tuple(z[f"records_{c}"] for c in range(n_classes))
            cum = tuple(z[f"cum_weights_{c}"] for c in range(n_classes))
            n_channels, n_draws = int(z["n_channels"]), int(z["n_draws"])
    except (OSError, KeyError, ValueError):
        return None
    for a in (*arrays.values(), *records, *cum):
        a.setflags(write=False)
    return FalseAlarmModel(n_channels=n_channels, n_draws=n_draws, records=records,
                           cum_weights=cum, **arrays)


def _store_cached(path: Path, model: FalseAlarmModel) -> None:
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp")
        with os.fdopen(fd, "wb") as fh:
            np.savez(fh, n_classes=len(model.records), n_channels=model.n_channels,
                     n_draws=model.n_draws, cell_rate=model.cell_rate,
                     crossing_rate=model.crossing_rate, cell_rate_se=model.cell_rate_se,
                     crossing_rate_se=model.crossing_rate_se, row_class=model.row_class,
                     **{f"records_{c}": r for c, r in enumerate(model.records)},
                     **{f"cum_weights_{c}": w for c, w in enumerate(model.cum_weights)})
        os.replace(tmp, path)  # whole or not at all, whatever other process writes it too
    except OSError:  # a read-only install: no cache, the model is rebuilt per process
        pass


@lru_cache(maxsize=16)
def false_alarm_model(config: RadarConfig, n_channels: int | None = None,
                      n_draws: int = MODEL_DRAWS, seed: int = MODEL_SEED) -> FalseAlarmModel:
    """The derived law of noise-only false detections of ``config``'s full map (see the module
    docstring), with ``n_channels`` valid channels (default: all). Deterministic: the draws
    come from ``numpy.random.default_rng(seed)``; cached per process and on disk."""
    if not model_supported(config):
        raise ValueError("the false-alarm model needs guard cells >= 2 on both axes and axes "
                         "longer than the CFAR box plus 4 bins")
    n = config.array.n_antennas if n_channels is None else int(n_channels)
    path = _cache_path(config, n, n_draws, seed)
    cached = _load_cached(path)
    if cached is not None:
        return cached
    model = derive_false_alarm_model(config, n, n_draws, seed)
    _store_cached(path, model)
    return model


def derive_false_alarm_model(config: RadarConfig, n_channels: int | None = None,
                             n_draws: int = MODEL_DRAWS,
                             seed: int = MODEL_SEED) -> FalseAlarmModel:
    """:func:`false_alarm_model` computed afresh (no cache)."""
    if not model_supported(config):
        raise ValueError("the false-alarm model needs guard cells >= 2 on both axes and axes "
                         "longer than the CFAR box plus 4 bins")
    det = config.detection
    wf = config.waveform
    n = config.array.n_antennas if n_channels is None else int(n_channels)
    p, q = wf.n_range_bins, wf.chirps_per_frame
    o_r = det.guard_cells[0] + det.training_cells[0]
    alpha = cfar_threshold(det, p, q, n, window=config.window,
                           range_period=wf.samples_per_chirp)
    rows = np.arange(p)
    keys = list(zip(np.minimum(rows, o_r).tolist(), np.minimum(p - 1 - rows, o_r).tolist(),
                    strict=True))
    classes: dict[tuple[int, int], int] = {}
    acc: list[_ClassAccumulator] = []
    row_class = np.empty(p, dtype=np.int64)
    for i, key in enumerate(keys):
        if key not in classes:
            classes[key] = len(acc)
            m = int(np.count_nonzero(_train_mask(det, *key)))
            acc.append(_ClassAccumulator(below=key[0], above=key[1], alpha=float(alpha[i]),
                                         m=m))
        row_class[i] = classes[key]
    rng = np.random.default_rng(seed)
    done = 0
    while done < n_draws:
        k = min(_CHUNK, n_draws - done)
        _draw_chunk(acc, det, config.window, n, k, rng)
        done += k
    rate = np.array([np.concatenate(c.weights).mean() for c in acc])
    crossing = np.array([np.concatenate(c.crossing).mean() for c in acc])
    rate_se = np.array([np.concatenate(c.weights).std() for c in acc]) / math.sqrt(n_draws)
    crossing_se = np.array([np.concatenate(c.crossing).std() for c in acc]) / math.sqrt(n_draws)
    records, cum = [], []
    for c in acc:
        rec = np.concatenate(c.records)
        rec.setflags(write=False)
        cw = np.cumsum(np.concatenate(c.weights))
        cw.setflags(write=False)
        records.append(rec)
        cum.append(cw)
    cell_rate = rate[row_class]
    cell_rate_se = rate_se[row_class]
    cell_rate[:det.min_range_bin] = 0.0
    cell_rate_se[:det.min_range_bin] = 0.0
    crossing_rate, crossing_rate_se = crossing[row_class], crossing_se[row_class]
    for a in (cell_rate, cell_rate_se, crossing_rate, crossing_rate_se, row_class):
        a.setflags(write=False)
    return FalseAlarmModel(n_channels=n, n_draws=n_draws, cell_rate=cell_rate,
                           crossing_rate=crossing_rate, cell_rate_se=cell_rate_se,
                           crossing_rate_se=crossing_rate_se, row_class=row_class,
                           records=tuple(records), cum_weights=tuple(cum))


def _train_mask(det: DetectionConfig, below: int, above: int) -> np.ndarray:
    g_r, g_d = det.guard_cells
    o_r, o_d = g_r + det.training_cells[0], g_d + det.training_cells[1]
    dp, dq = np.meshgrid(np.arange(-o_r, o_r + 1), np.arange(-o_d, o_d + 1), indexing="ij")
    return ((np.abs(dp) > g_r) | (np.abs(dq) > g_d)) & (dp >= -below) & (dp <= above)


@dataclass(frozen=True, kw_only=True)
class FalseAlarms:
    """False detections drawn for one frame, each array ``(D,)`` except ``snapshot``."""

    range_bin: np.ndarray  # int
    doppler_index: np.ndarray  # int, fftshifted
    range_offset: np.ndarray  # delta_r
    doppler_offset: np.ndarray  # delta_d
    power: np.ndarray  # X, channel-sum power in map units
    snapshot: np.ndarray  # (D, N) complex


def draw_false_alarms(model: FalseAlarmModel, eligible: np.ndarray, noise_variance: float,
                      rng: np.random.Generator) -> FalseAlarms:
    """The noise-only false detections of the cells where ``eligible`` ``(P, Q)`` is True.

    Random draws, in this order: the count (Poisson with mean sum of ``cell_rate`` over the
    eligible cells), then, only if it is > 0, the cells (one ``rng.choice`` over the eligible
    cells weighted by ``cell_rate``, without replacement), one uniform per false alarm to pick
    its record (X, delta_r, delta_d) by importance weight within its range bin's class, and N
    complex normals per false alarm for the snapshot's direction. A drawn cell next to an
    earlier drawn one is dropped (two neighbours cannot both be 3 x 3 maxima; it happens with
    probability ~ 9 x count^2 / cells).
    """
    p, q = eligible.shape
    weights = np.where(eligible, model.cell_rate[:, None], 0.0).ravel()
    mean = float(weights.sum())
    count = int(rng.poisson(mean)) if mean > 0 else 0
    n = model.n_channels
    if count == 0:
        z = np.zeros(0)
        return FalseAlarms(range_bin=z.astype(np.int64), doppler_index=z.astype(np.int64),
                           range_offset=z, doppler_offset=z, power=z,
                           snapshot=np.zeros((0, n), dtype=complex))
    count = min(count, int(np.count_nonzero(weights)))
    cells = rng.choice(p * q, size=count, replace=False, p=weights / mean)
    r, d = np.divmod(cells, q)
    keep = np.ones(count, dtype=bool)
    for i in range(1, count):
        near = (np.abs(r[:i] - r[i]) <= 1) & (np.minimum((d[:i] - d[i]) % q,
                                                          (d[i] - d[:i]) % q) <= 1)
        keep[i] = not np.any(near & keep[:i])
    u = rng.random(count)
    rec = np.empty((count, 3))
    for i in range(count):
        c = int(model.row_class[r[i]])
        cw = model.cum_weights[c]
        j = min(int(np.searchsorted(cw, u[i] * cw[-1], side="right")), cw.size - 1)
        rec[i] = model.records[c][j]
    g = _complex_normal(rng, (count, n))
    power = rec[:, 0] * noise_variance
    snap = g * (np.sqrt(power) / np.linalg.norm(g, axis=1))[:, None]
    order = np.lexsort((d[keep], r[keep]))
    return FalseAlarms(range_bin=r[keep][order], doppler_index=d[keep][order],
                       range_offset=rec[keep, 1][order], doppler_offset=rec[keep, 2][order],
                       power=power[keep][order], snapshot=snap[keep][order])


# --- brute force on full maps --------------------------------------------------------------


@dataclass(frozen=True, kw_only=True)
class Measurement:
    """Brute-force false alarms of noise-only full maps, per threshold model.

    ``mask_counts[t]``, ``detection_counts[t]``: ``(frames,)`` CFAR-mask cells (range bin >=
    ``min_range_bin``) and detections per frame. ``records``: ``(D, 4)`` range bin,
    X / sigma^2, delta_r, delta_d of every detection with the exact threshold;
    ``snapshots`` ``(D, N)`` normalised to unit norm.
    """

    frames: int
    eligible_cells: int
    pfa: float
    mask_counts: dict[str, np.ndarray]
    detection_counts: dict[str, np.ndarray]
    records: np.ndarray
    snapshots: np.ndarray


def noise_only_map(config: RadarConfig, rng: np.random.Generator,
                   fidelity: str = "fast") -> np.ndarray:
    """One noise-only map ``(P, Q, N)`` of ``fidelity`` (``fast`` or ``cube``)."""
    from radar.scene import build_scene
    from radar.synth import config_windows, cube_map, windowed_noise
    wf = config.waveform
    if fidelity == "cube":
        return cube_map(build_scene([], config), config, rng=rng)
    return windowed_noise(rng, config_windows(config), wf.n_range_bins, config.array.n_antennas)


def measure_false_alarms(config: RadarConfig, frames: int, rng: np.random.Generator, *,
                         fidelity: str = "fast",
                         thresholds: Sequence[str] = ("independent", "exact")) -> Measurement:
    """CA-CFAR and peak picking with each threshold model on the same ``frames`` noise-only
    maps of ``fidelity``."""
    from radar.synth import config_windows
    det = config.detection
    wf = config.waveform
    sigma2 = config_windows(config).noise_variance
    masks = {t: np.zeros(frames, dtype=np.int64) for t in thresholds}
    dets = {t: np.zeros(frames, dtype=np.int64) for t in thresholds}
    records, snaps = [], []
    for f in range(frames):
        rd = noise_only_map(config, rng, fidelity)
        for t in thresholds:
            cfar = ca_cfar(rd, det, window=config.window, range_period=wf.samples_per_chirp,
                           threshold=t)
            masks[t][f] = int(cfar.mask[det.min_range_bin:].sum())
            r, d = find_peaks(cfar.power, cfar.mask, det.min_range_bin)
            dets[t][f] = r.size
            if t == "exact" and r.size:
                dr, dd = interpolate_peaks(cfar.power, r, d)
                records.append(np.stack([r, cfar.power[r, d] / sigma2, dr, dd], axis=1))
                s = rd[r, d, :]
                snaps.append(s / np.linalg.norm(s, axis=1, keepdims=True))
    n = config.array.n_antennas
    return Measurement(
        frames=frames, eligible_cells=(wf.n_range_bins - det.min_range_bin) * wf.chirps_per_frame,
        pfa=det.pfa, mask_counts=masks, detection_counts=dets,
        records=np.concatenate(records) if records else np.zeros((0, 4)),
        snapshots=np.concatenate(snaps) if snaps else np.zeros((0, n), dtype=complex))


def _poisson_interval(count: int, frames: int) -> tuple[float, float]:
    """Exact (Garwood) 95 % interval of a Poisson rate per frame."""
    from scipy import stats
    lo = 0.0 if count == 0 else stats.chi2.ppf(0.025, 2 * count) / 2
    hi = stats.chi2.ppf(0.975, 2 * count + 2) / 2
    return lo / frames, hi / frames


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m radar.false_alarms",
                                     description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    m = sub.add_parser("measure", help="brute-force false alarms on noise-only full maps")
    m.add_argument("--frames", type=int, default=3000)
    m.add_argument("--seed", type=int, default=1)
    m.add_argument("--pfa", type=float, default=None)
    m.add_argument("--fidelity", choices=("fast", "cube"), default="fast")
    d = sub.add_parser("derive", help="the derived law of a false detection")
    d.add_argument("--draws", type=int, default=MODEL_DRAWS)
    d.add_argument("--pfa", type=float, default=None)
    args = parser.parse_args(argv)
    config = RadarConfig()
    if args.pfa is not None:
        config = dataclasses.replace(config, detection=dataclasses.replace(config.detection,
                                                                           pfa=args.pfa))
    det, wf = config.detection, config.waveform
    cells = (wf.n_range_bins - det.min_range_bin) * wf.chirps_per_frame
    design = det.pfa * cells
    if args.command == "measure":
        meas = measure_false_alarms(config, args.frames, np.random.default_rng(args.seed),
                                    fidelity=args.fidelity)
        print(f"{args.frames} noise-only {args.fidelity} frames, pfa {det.pfa:g}, {cells} "
              f"eligible cells: design pfa x cells = {design:.5f} per frame")
        print(f"{'threshold':>12} {'mask/frame':>11} {'95 % CI':>17} {'det/frame':>10} "
              f"{'95 % CI':>17} {'cell/design':>11} {'95 % CI':>13} {'dispersion':>10}")
        for t in meas.mask_counts:
            mc, dc = int(meas.mask_counts[t].sum()), int(meas.detection_counts[t].sum())
            ml, mh = _poisson_interval(mc, args.frames)
            dl, dh = _poisson_interval(dc, args.frames)
            counts = meas.detection_counts[t]
            disp = counts.var(ddof=1) / counts.mean() if counts.mean() > 0 else math.nan
            print(f"{t:>12} {mc / args.frames:11.5f} ({ml:.5f}-{mh:.5f}) "
                  f"{dc / args.frames:10.5f} ({dl:.5f}-{dh:.5f}) {mc / args.frames / design:11.3f}"
                  f" ({ml / design:.2f}-{mh / design:.2f}) {disp:10.3f}")
        return 0
    model = false_alarm_model(config, n_draws=args.draws)
    interior = int(model.row_class[wf.n_range_bins // 2])
    rec, cw = model.records[interior], model.cum_weights[interior]
    w = np.diff(np.concatenate([[0.0], cw]))
    order = np.argsort(rec[:, 0])
    cdf = np.cumsum(w[order]) / w.sum()
    q50, q95 = (float(rec[order[np.searchsorted(cdf, v)], 0]) for v in (0.5, 0.95))
    alpha = cfar_threshold(det, wf.n_range_bins, wf.chirps_per_frame, model.n_channels,
                           window=config.window, range_period=wf.samples_per_chirp)
    ess = w.sum() ** 2 / np.sum(w ** 2)
    print(f"{args.draws} draws, pfa {det.pfa:g}, N {model.n_channels}, window {config.window}")
    mid = wf.n_range_bins // 2
    print(f"per-cell crossing probability (interior, estimate of pfa): "
          f"{model.crossing_rate[mid]:.4g}")
    print(f"per-cell false-detection probability: interior {model.cell_rate[mid]:.4g}, "
          f"range bin {det.min_range_bin} {model.cell_rate[det.min_range_bin]:.4g}, "
          f"range bin {wf.n_range_bins - 1} {model.cell_rate[-1]:.4g}")
    print(f"P(3 x 3 maximum | crossing), interior: "
          f"{model.cell_rate[mid] / model.crossing_rate[mid]:.4f}")
    print(f"false detections per frame: {model.frame_rate(wf.chirps_per_frame):.5f} "
          f"+- {model.frame_rate_se(wf.chirps_per_frame):.5f} (1 sigma, Monte Carlo; "
          f"design pfa x cells {design:.5f})")
    print(f"X / sigma^2 given a false detection (interior): median {q50:.2f}, "
          f"95th percentile {q95:.2f}; threshold alpha N = "
          f"{alpha[mid] * model.n_channels:.2f} at the mean training power; "
          f"effective sample size {ess:.0f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
