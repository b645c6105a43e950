"""CA-CFAR detection on the range-Doppler map, peak picking, interpolation and truth labels.

CFAR (cell-averaging, 2-D)
--------------------------
The detector works on the non-coherent sum over channels X[p, q] = sum_k |x[p, q, k]|^2 of the
``(P, Q, N)`` map. Channels with any non-finite value (the NaN fault) are left out of the sum
for the whole frame and N counts the remaining channels; the NaN stays in the snapshot so that
the verifier can flag it. With no finite channel there are no detections.

Around each cell under test (CUT) a guard box of half-widths (G_r, G_d) (CUT included) sits
inside a training box of half-widths (G_r + T_r, G_d + T_d) (``DetectionConfig.guard_cells`` and
``training_cells``); the M training cells are the outer box minus the guard box. The Doppler
axis is circular (Doppler wraps); the range axis is truncated at its ends, so cells near range
bin 0 and P-1 have fewer training cells and their own threshold factor.

Threshold (``threshold="exact"``, the default): the realised false-alarm rate is ``pfa``
--------------------------------------------------------------------------------------------
``DetectionConfig.pfa`` is the false-alarm probability *per cell*: the probability that a
noise-only cell is in the CFAR mask (X > alpha Z). It is not the number of false detections
per frame: those are the mask cells that survive the 3 x 3 peak picking and ``min_range_bin``
(see :mod:`radar.false_alarms` for that figure, measured and derived).

With the CUT X independent of its training cells (the window correlates noise at lags <= 2
only, so guard cells >= 2 suffice), X / sigma^2 ~ Gamma(N) and

    P(X > alpha Z) = E[Q(N, alpha Z / sigma^2)],   Q(N, t) = e^-t sum_{k<N} t^k / k!

The training cells of one CUT are correlated with each other by the window (Hann: -2/3 at one
bin, +1/6 at two, per axis; :func:`radar.windows.bin_correlation`). Per channel their noise is
CN(0, sigma^2 C) with C_ij = rho_r(dp_ij) rho_d(dq_ij), so Z / sigma^2 = (1/M) sum_i lambda_i G_i
with lambda_i the eigenvalues of C and G_i ~ Gamma(N) iid, whose Laplace transform is
phi(s) = prod_i (1 + s lambda_i / M)^-N. Expanding Q gives the exact false-alarm probability

    Pfa(alpha) = sum_{k<N} alpha^k / k! (-1)^k phi^(k)(alpha)          (:func:`cfar_pfa`)

evaluated through the derivatives of log phi; alpha solves Pfa(alpha) = pfa per training-cell
geometry (every range bin near the truncated range ends has its own). For independent cells
(all lambda_i = 1, the rect window) this is exactly the F-distribution threshold
alpha = F^-1(1 - pfa; 2N, 2MN).

``threshold="independent"`` keeps the F-distribution threshold on windowed maps, which is what
this module did before: it ignores the correlation, so Z fluctuates more than assumed
(M = 248 training cells behave like M_eff = M^2 / sum_ij C_ij^2 = 72 for Hann) and the realised
per-cell rate is Pfa(alpha_F) = **1.48 x pfa** at pfa = 1e-6 (1.22 x at 1e-4, 1.13 x at 1e-3)
for the default sensor. The exact threshold is alpha = 5.509 (7.41 dB) against 5.387
(7.31 dB). Both are measured against Monte Carlo in ``tests/radar/test_detect.py`` and by
``python -m radar.false_alarms`` (figures in :mod:`radar.false_alarms`).

The Gaussian noise law is assumed: ADC clipping (``faults.saturation_level``, cube only)
changes it and is not accounted for.

Peaks, interpolation, snapshot
------------------------------
A CFAR cell is a detection when it is a 3 x 3 local maximum of X (Doppler circular, range
neighbours outside the map ignored; ties go to the first cell in (range, Doppler) order) and
its range bin is >= ``min_range_bin``. Range and Doppler are refined by a Gaussian
(log-parabolic) fit through the peak and its two neighbours on each axis,
delta = (ln X- - ln X+) / (2 (ln X- - 2 ln X0 + ln X+)), clipped to [-1/2, 1/2] (0 at a range
edge): range_m = (p + delta_r) dR and range_rate_mps = (q - M//2 + delta_d) dv.

The snapshot is the N complex values at the peak cell. ``noise_variance`` is the calibrated
per-channel cell noise variance sigma^2 = sum(w_r^2) sum(w_d^2) (a real sensor knows its noise
floor from calibration; the local CFAR mean is biased by the sidelobes of strong targets).
``snr_db`` is the per-channel SNR estimate 10 log10(max(mean_k |r_k|^2 / sigma^2 - 1, 1e-3))
over the finite channels (floored at -30 dB).

Truth labels
------------
For every detection, each object's noise-free complex contribution c_k at the cell (sum over
its scatterers, ideal channels) gives its power mean_k |c_k|^2. An object is listed when its
power is within ``contribution_floor_db`` of the strongest object's *and* within the same
margin of the noise variance (so that a noise false alarm far from every object gets an empty
label). Listed objects come strongest first, with power shares summing to 1, azimuths and
ranges power-weighted over their scatterers at that cell. ``overlap`` is True when at least two
listed objects are within ``overlap_margin_db`` of the strongest.

With road-side rails (:mod:`radar.roadside`) the same rules run over *sources* instead of
objects: each object's direct return, each ghost arrival (an object via a rail: the double
bounce, or one of the mixed path's two arrival directions) and each rail's posts. The floor,
the margin and ``overlap`` count every source alike; the labels then split the listed sources
by kind (:class:`radar.types.DetectionTruth`: objects, ghosts, the kind shares, the strongest
source's kind, and the object-ghost, object-own-ghost and object-rail overlaps).
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy import ndimage, optimize, stats
from threadpoolctl import threadpool_limits

from radar.config import DetectionConfig, FmcwWaveform
from radar.scene import SOURCE_CLUTTER, SOURCE_GHOST, SOURCE_OBJECT, Sources, group_sums
from radar.types import Detection, DetectionTruth
from radar.windows import WINDOW_COEFFICIENTS, bin_correlation

__all__ = [
    "SNR_FLOOR_LINEAR",
    "CfarResult",
    "Peaks",
    "channel_power",
    "training_cell_counts",
    "cfar_alpha",
    "THRESHOLD_MODELS",
    "training_offsets",
    "training_eigenvalues",
    "cfar_pfa",
    "exact_alpha",
    "cfar_threshold",
    "ca_cfar",
    "find_peaks",
    "interpolate_peaks",
    "make_detections",
    "detect",
    "label_cells",
]

SNR_FLOOR_LINEAR = 1e-3  # -30 dB floor of the per-channel SNR estimate


def channel_power(rd_map: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Non-coherent sum over finite channels.

    ``rd_map`` is complex ``(P, Q, N)``. Returns ``(power (P, Q), valid (N,))``; a channel is
    valid when all its cells are finite.
    """
    if rd_map.ndim != 3:
        raise ValueError(f"rd_map must have shape (P, Q, N); got {rd_map.shape}")
    valid = np.isfinite(rd_map).all(axis=(0, 1))
    sub = rd_map[:, :, valid]
    power = np.einsum("pqn,pqn->pq", sub.real, sub.real) + np.einsum("pqn,pqn->pq", sub.imag,
                                                                      sub.imag)
    return power, valid


def _halves(config: DetectionConfig) -> tuple[int, int, int, int]:
    (g_r, g_d), (t_r, t_d) = config.guard_cells, config.training_cells
    return g_r, g_d, g_r + t_r, g_d + t_d


def training_cell_counts(config: DetectionConfig, n_range_bins: int) -> np.ndarray:
    """Number of training cells M for each range bin, ``(P,)`` (range axis truncated)."""
    g_r, g_d, o_r, o_d = _halves(config)
    p = np.arange(n_range_bins)

    def rows(h: int) -> np.ndarray:
        return np.minimum(p + h, n_range_bins - 1) - np.maximum(p - h, 0) + 1

    return rows(o_r) * (2 * o_d + 1) - rows(g_r) * (2 * g_d + 1)


@lru_cache(maxsize=64)
def _alpha_table(pfa: float, n_channels: int, counts: tuple[int, ...]) -> np.ndarray:
    alpha = stats.f.ppf(1.0 - pfa, 2 * n_channels, 2 * np.asarray(counts) * n_channels)
    alpha.setflags(write=False)
    return alpha


def cfar_alpha(pfa: float, n_channels: int, n_training: np.ndarray | int) -> np.ndarray:
    """Independent-cell CA-CFAR threshold factor alpha = F^-1(1 - pfa; 2N, 2 M N), shape of
    ``n_training`` (exact for an iid map; see :func:`cfar_threshold` for windowed maps)."""
    counts = np.atleast_1d(np.asarray(n_training, dtype=np.int64))
    alpha = _alpha_table(float(pfa), int(n_channels), tuple(int(c) for c in counts))
    return alpha.reshape(np.shape(n_training))


def training_offsets(config: DetectionConfig, below: int, above: int) -> np.ndarray:
    """(range, Doppler) offsets of the training cells of a CUT with ``below`` range bins under
    it and ``above`` over it inside the map (each capped at G_r + T_r), ``(M, 2)`` int, in
    (range, Doppler) order."""
    g_r, g_d, o_r, o_d = _halves(config)
    dp, dq = np.meshgrid(np.arange(-min(below, o_r), min(above, o_r) + 1),
                         np.arange(-o_d, o_d + 1), indexing="ij")
    keep = (np.abs(dp) > g_r) | (np.abs(dq) > g_d)
    return np.stack([dp[keep], dq[keep]], axis=1)


def _circular_lag(lag: np.ndarray, period: int | None) -> np.ndarray:
    lag = np.abs(lag)
    if period is None:
        return lag
    lag = lag % period
    return np.minimum(lag, period - lag)


_ONE_BLAS_THREAD = threading.Lock()  # see training_eigenvalues


@lru_cache(maxsize=256)
def training_eigenvalues(config: DetectionConfig, below: int, above: int, window: str | None,
                         n_doppler_bins: int, range_period: int | None = None) -> np.ndarray:
    """Eigenvalues ``(M,)`` of the noise correlation matrix C of one CUT's training cells.

    C_ij = rho_r(dp_i - dp_j) rho_d(dq_i - dq_j) (:func:`radar.windows.bin_correlation`), the
    Doppler lag circular over ``n_doppler_bins`` and the range lag circular over
    ``range_period`` (the range DFT length, or None: linear). ``window=None``: independent
    cells, C = I.
    """
    off = training_offsets(config, below, above)
    if window is None:
        lam = np.ones(off.shape[0])
    else:
        lag_r = _circular_lag(off[:, None, 0] - off[None, :, 0], range_period)
        lag_d = _circular_lag(off[:, None, 1] - off[None, :, 1], n_doppler_bins)
        corr = bin_correlation(window, lag_r) * bin_correlation(window, lag_d)
        # one BLAS thread: LAPACK's eigensolver rounds these 100-250 eigenvalues differently
        # with the size of OpenBLAS's pool (by 1e-14 at 248 cells), and they set the CFAR
        # threshold and the false-alarm model derived from it, so a process with two threads
        # (a library user, a test) would detect otherwise than the command line, which runs on
        # one (harness.executors.single_blas_thread). The limit is process-wide while it
        # lasts: the lock keeps two threads of one process from interleaving set and restore
        # (other threads' BLAS calls run on one thread for those milliseconds)
        with _ONE_BLAS_THREAD, threadpool_limits(limits=1, user_api="blas"):
            lam = np.linalg.eigvalsh(corr)
        lam = np.clip(lam, 0.0, None)  # PSD; clip rounding below 0
    lam.setflags(write=False)
    return lam


def cfar_pfa(alpha: np.ndarray | float, n_channels: int,
             eigenvalues: np.ndarray) -> np.ndarray:
    """Exact per-cell false-alarm probability of the CA-CFAR test X > alpha Z on noise.

    ``eigenvalues`` ``(M,)`` of the training cells' correlation matrix (all ones: independent
    cells, where this is the F-distribution tail). Returns P(X > alpha Z), shape of ``alpha``:
    sum_{k<N} alpha^k / k! (-1)^k phi^(k)(alpha) with phi(s) = prod_i (1 + s mu_i)^-N,
    mu_i = lambda_i / M (see the module docstring), through psi_k = (-1)^k phi^(k) / phi,
    psi_0 = 1, psi_k = sum_{j=1..k} C(k-1, j-1) c_j psi_{k-j},
    c_j = (-1)^j (log phi)^(j) = N (j-1)! sum_i (mu_i / (1 + alpha mu_i))^j.
    """
    mu = np.asarray(eigenvalues, dtype=float) / np.size(eigenvalues)
    a = np.asarray(alpha, dtype=float)[..., None]
    x = mu / (1.0 + a * mu)
    n = int(n_channels)
    log_phi = -n * np.sum(np.log1p(a * mu), axis=-1)
    c = [None] + [n * math.factorial(j - 1) * np.sum(x ** j, axis=-1) for j in range(1, n)]
    psi = [np.ones_like(log_phi)]
    for k in range(1, n):
        psi.append(sum(math.comb(k - 1, j - 1) * c[j] * psi[k - j] for j in range(1, k + 1)))
    a = a[..., 0]
    series = sum(a ** k * psi[k] / math.factorial(k) for k in range(n))
    return np.exp(log_phi) * series


def exact_alpha(pfa: float, n_channels: int, eigenvalues: np.ndarray) -> float:
    """The alpha with :func:`cfar_pfa` (alpha) = ``pfa`` (Brent's method on log Pfa)."""
    m = np.size(eigenvalues)

    def f(alpha: float) -> float:
        return float(np.log(cfar_pfa(alpha, n_channels, eigenvalues)) - math.log(pfa))

    start = float(stats.f.ppf(1.0 - pfa, 2 * n_channels, 2 * m * n_channels))
    lo, hi = 0.5 * start, 2.0 * start
    while f(lo) < 0:
        lo *= 0.5
    while f(hi) > 0:
        hi *= 2.0
    return float(optimize.brentq(f, lo, hi, xtol=1e-13, rtol=1e-13))


THRESHOLD_MODELS = ("exact", "independent")


@lru_cache(maxsize=128)
def _threshold_rows(config: DetectionConfig, n_range_bins: int, n_doppler_bins: int,
                    n_channels: int, window: str | None, range_period: int | None,
                    threshold: str) -> np.ndarray:
    _, _, o_r, _ = _halves(config)
    rows = np.arange(n_range_bins)
    below = np.minimum(rows, o_r)
    above = np.minimum(n_range_bins - 1 - rows, o_r)
    if threshold == "independent" or window is None:
        alpha = np.array(cfar_alpha(config.pfa, n_channels,
                                    training_cell_counts(config, n_range_bins)), dtype=float)
    else:
        cache: dict[tuple[int, int], float] = {}
        alpha = np.empty(n_range_bins)
        for i, key in enumerate(zip(below.tolist(), above.tolist(), strict=True)):
            if key not in cache:
                lam = training_eigenvalues(config, key[0], key[1], window, n_doppler_bins,
                                           range_period)
                cache[key] = exact_alpha(config.pfa, n_channels, lam)
            alpha[i] = cache[key]
    alpha.setflags(write=False)
    return alpha


def cfar_threshold(config: DetectionConfig, n_range_bins: int, n_doppler_bins: int,
                   n_channels: int, *, window: str | None = None,
                   range_period: int | None = None, threshold: str = "exact") -> np.ndarray:
    """Threshold factor alpha of every range bin, ``(P,)`` read-only.

    ``window``: the processing window of the map (its noise correlation); None for a map of
    independent cells. ``range_period``: the range DFT length (``samples_per_chirp``), so
    that range lags are circular as in the FFT; None: linear. ``threshold``: ``"exact"``
    (realised per-cell false-alarm probability = ``config.pfa`` on the windowed map) or
    ``"independent"`` (the F-distribution threshold, exact only for independent cells).
    """
    if threshold not in THRESHOLD_MODELS:
        raise ValueError(f"unknown threshold {threshold!r}; expected one of "
                         + ", ".join(repr(t) for t in THRESHOLD_MODELS))
    if (threshold == "exact" and window is not None and WINDOW_COEFFICIENTS[window][1] != 0
            and min(config.guard_cells) < 2):
        raise ValueError(f"the exact CFAR threshold on a {window!r}-windowed map needs guard "
                         f"cells >= 2 on both axes (the window correlates cells up to 2 bins "
                         f"apart, and the cell under test must be independent of its training "
                         f"cells); got guard_cells={config.guard_cells}")
    return _threshold_rows(config, int(n_range_bins), int(n_doppler_bins), int(n_channels),
                           window, range_period, threshold)


@dataclass(frozen=True, kw_only=True)
class CfarResult:
    """CA-CFAR on one map. Arrays are ``(P, Q)`` unless stated."""

    power: np.ndarray  # X, non-coherent sum over the valid channels
    training_mean: np.ndarray  # Z, mean of the training cells (after the optional floor)
    alpha: np.ndarray  # (P,) threshold factor per range bin
    mask: np.ndarray  # bool, X > alpha Z
    valid_channels: np.ndarray  # (N,) bool

    @property
    def n_channels(self) -> int:
        return int(self.valid_channels.sum())


def ca_cfar(rd_map: np.ndarray, config: DetectionConfig, *,
            noise_floor: float | None = None, window: str | None = None,
            range_period: int | None = None, threshold: str = "exact") -> CfarResult:
    """2-D CA-CFAR on the channel sum of ``rd_map`` ``(P, Q, N)`` (see the module docstring).

    ``noise_floor`` (per-channel cell noise variance), when given, floors the training mean at
    N * noise_floor: used for noise-free maps, where the training cells hold only sidelobes.
    ``window``, ``range_period`` and ``threshold`` choose the threshold factor
    (:func:`cfar_threshold`); the radar's maps need ``window=config.window``.
    """
    power, valid = channel_power(rd_map)
    p, q = power.shape
    g_r, g_d, o_r, o_d = _halves(config)
    if q < 2 * o_d + 1:
        raise ValueError(f"the Doppler axis has {q} bins, fewer than the CFAR window "
                         f"2 * (guard + training) + 1 = {2 * o_d + 1}")
    n_valid = int(valid.sum())
    counts = training_cell_counts(config, p)
    if n_valid == 0:
        zeros = np.zeros((p, q))
        return CfarResult(power=zeros, training_mean=zeros, alpha=np.full(p, np.inf),
                          mask=np.zeros((p, q), dtype=bool), valid_channels=valid)
    modes = ["constant", "wrap"]  # range truncated (zeros do not count), Doppler circular
    outer = ndimage.uniform_filter(power, size=(2 * o_r + 1, 2 * o_d + 1), mode=modes)
    inner = ndimage.uniform_filter(power, size=(2 * g_r + 1, 2 * g_d + 1), mode=modes)
    train_sum = outer * ((2 * o_r + 1) * (2 * o_d + 1)) - inner * ((2 * g_r + 1) * (2 * g_d + 1))
    mean = np.maximum(train_sum, 0.0) / counts[:, None]
    if noise_floor is not None:
        mean = np.maximum(mean, n_valid * noise_floor)
    alpha = cfar_threshold(config, p, q, n_valid, window=window, range_period=range_period,
                           threshold=threshold)
    return CfarResult(power=power, training_mean=mean, alpha=alpha,
                      mask=power > alpha[:, None] * mean, valid_channels=valid)


@dataclass(frozen=True, kw_only=True)
class Peaks:
    """Detected cells: integer map indices and interpolation offsets, each ``(D,)``."""

    range_bin: np.ndarray  # p
    doppler_index: np.ndarray  # q, fftshifted index (signed bin = q - M//2)
    range_offset: np.ndarray  # delta_r in [-1/2, 1/2]
    doppler_offset: np.ndarray  # delta_d in [-1/2, 1/2]


def find_peaks(power: np.ndarray, mask: np.ndarray, min_range_bin: int
               ) -> tuple[np.ndarray, np.ndarray]:
    """CFAR cells that are 3 x 3 local maxima of ``power`` ``(P, Q)``; Doppler circular.

    Returns ``(range_bin, doppler_index)``, each ``(D,)``, sorted by range then Doppler. A tie
    with a neighbour earlier in (range, Doppler) order is not a peak, so a plateau of two equal
    cells gives one peak.
    """
    p, q = power.shape
    r, d = np.nonzero(mask)
    keep = r >= min_range_bin
    r, d = r[keep], d[keep]
    x = power[r, d]
    is_peak = np.ones(r.shape, dtype=bool)
    for dr in (-1, 0, 1):
        rr = r + dr
        inside = (rr >= 0) & (rr < p)
        rr_c = np.clip(rr, 0, p - 1)
        for dd in (-1, 0, 1):
            if dr == 0 and dd == 0:
                continue
            nb = np.where(inside, power[rr_c, (d + dd) % q], -np.inf)
            before = (dr, dd) < (0, 0)
            is_peak &= (x > nb) if before else (x >= nb)
    return r[is_peak], d[is_peak]


def log_parabola(lo: np.ndarray, mid: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Offset in [-0.5, 0.5] bins of the vertex of the parabola through the logs of three
    neighbouring powers (a Gaussian peak's exact position); 0 where they are not concave.
    Shared by the full map, the sparse path and the false-alarm model."""
    tiny = np.finfo(float).tiny
    a, b, c = (np.log(np.maximum(v, tiny)) for v in (lo, mid, hi))
    den = a - 2.0 * b + c
    with np.errstate(divide="ignore", invalid="ignore"):
        delta = np.where(den < 0, 0.5 * (a - c) / den, 0.0)
    return np.clip(np.nan_to_num(delta), -0.5, 0.5)


def interpolate_peaks(power: np.ndarray, range_bin: np.ndarray,
                      doppler_index: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Gaussian (log-parabolic) offsets (delta_r, delta_d), each ``(D,)``, of peaks of
    ``power`` ``(P, Q)``; delta_r = 0 at the first and last range bins."""
    p, q = power.shape
    at_edge = (range_bin == 0) | (range_bin == p - 1)
    lo = power[np.clip(range_bin - 1, 0, p - 1), doppler_index]
    hi = power[np.clip(range_bin + 1, 0, p - 1), doppler_index]
    mid = power[range_bin, doppler_index]
    delta_r = np.where(at_edge, 0.0, log_parabola(lo, mid, hi))
    delta_d = log_parabola(power[range_bin, (doppler_index - 1) % q], mid,
                            power[range_bin, (doppler_index + 1) % q])
    return delta_r, delta_d


def make_detections(range_bin: np.ndarray, doppler_index: np.ndarray, delta_r: np.ndarray,
                    delta_d: np.ndarray, snapshots: np.ndarray, valid_channels: np.ndarray,
                    noise_variance: float, waveform: FmcwWaveform) -> tuple[Detection, ...]:
    """:class:`Detection` records of D detected cells.

    ``range_bin``, ``doppler_index`` (fftshifted), ``delta_r``, ``delta_d`` are ``(D,)``,
    ``snapshots`` ``(D, N)`` complex, ``valid_channels`` ``(N,)`` bool (the channels the SNR
    estimate averages over).
    """
    m = waveform.chirps_per_frame
    dr_m, dv_mps = waveform.range_resolution_m, waveform.velocity_resolution_mps
    with np.errstate(invalid="ignore"):
        mean_pow = np.nanmean(np.abs(snapshots[:, valid_channels]) ** 2, axis=1) \
            if range_bin.size else np.zeros(0)
    snr = np.maximum(mean_pow / noise_variance - 1.0, SNR_FLOOR_LINEAR)
    detections = []
    for i in range(range_bin.size):
        snap = snapshots[i].copy()
        snap.setflags(write=False)
        detections.append(Detection(
            range_m=float((range_bin[i] + delta_r[i]) * dr_m),
            range_rate_mps=float((doppler_index[i] - m // 2 + delta_d[i]) * dv_mps),
            snapshot=snap, noise_variance=float(noise_variance),
            snr_db=float(10.0 * np.log10(snr[i])), range_bin=int(range_bin[i]),
            doppler_bin=int(doppler_index[i] - m // 2)))
    return tuple(detections)


def detect(rd_map: np.ndarray, config: DetectionConfig, waveform: FmcwWaveform,
           noise_variance: float, *, noise_floor: float | None = None,
           window: str | None = None, threshold: str = "exact"
           ) -> tuple[tuple[Detection, ...], Peaks]:
    """CFAR, peaks, interpolation and snapshots of one map ``(P, Q, N)``.

    ``noise_variance`` is the per-channel cell noise variance reported with every detection and
    used for its SNR estimate. ``noise_floor``, ``window`` and ``threshold`` are passed to
    :func:`ca_cfar` (with the waveform's range DFT length). Returns the detections (sorted by
    range bin, then Doppler index) and their cells.
    """
    cfar = ca_cfar(rd_map, config, noise_floor=noise_floor, window=window,
                   range_period=waveform.samples_per_chirp, threshold=threshold)
    r, d = find_peaks(cfar.power, cfar.mask, config.min_range_bin)
    delta_r, delta_d = interpolate_peaks(cfar.power, r, d)
    peaks = Peaks(range_bin=r, doppler_index=d, range_offset=delta_r, doppler_offset=delta_d)
    detections = make_detections(r, d, delta_r, delta_d, rd_map[r, d, :], cfar.valid_channels,
                                 noise_variance, waveform)
    return detections, peaks


def label_cells(object_contrib: np.ndarray, scatterer_power: np.ndarray, owner: np.ndarray,
                object_ids: np.ndarray, azimuth_rad: np.ndarray, range_m: np.ndarray,
                noise_variance: float, config: DetectionConfig, *,
                sources: Sources | None = None) -> tuple[DetectionTruth, ...]:
    """Truth labels of D detection cells (see the module docstring).

    ``object_contrib`` ``(D, O, N)`` complex per-object contributions, ``scatterer_power``
    ``(D, S)`` per-scatterer cell power, ``owner`` ``(S,)`` object index of each scatterer,
    ``object_ids`` ``(O,)``, ``azimuth_rad`` and ``range_m`` ``(S,)`` scatterer truth.

    With a roadside, ``sources`` (:class:`radar.scene.Sources`, G sources) makes the second
    axis of ``object_contrib`` and ``owner`` per source instead of per object: every source
    (direct return, ghost arrival, rail) is listed, shared and counted for overlaps alike, then
    the labels split them by kind (:class:`radar.types.DetectionTruth`).
    """
    n_det, n_src = object_contrib.shape[:2]
    obj_power = np.mean(np.abs(object_contrib) ** 2, axis=2) if n_src else np.zeros((n_det, 0))
    if sources is None:  # one source per object
        kind = np.full(n_src, SOURCE_OBJECT)
        src_obj, src_rail, src_path = np.arange(n_src), np.full(n_src, -1), np.zeros(n_src, int)
    else:
        kind, src_obj, src_rail, src_path = (sources.kind, sources.owner, sources.rail,
                                             sources.path)
    # power-weighted sums over each source's scatterers, (D, G) each, in one segment sum
    sums = group_sums(np.stack([scatterer_power, scatterer_power * azimuth_rad[None, :],
                                scatterer_power * range_m[None, :]], axis=2),
                      np.asarray(owner), n_src)
    w_sum = sums[:, :, 0]
    with np.errstate(invalid="ignore", divide="ignore"):
        az = sums[:, :, 1] / w_sum
        rg = sums[:, :, 2] / w_sum
    floor = 10.0 ** (-config.contribution_floor_db / 10.0)
    margin = 10.0 ** (-config.overlap_margin_db / 10.0)
    strongest = obj_power.max(axis=1) if n_src else np.zeros(n_det)
    listed = ((obj_power > 0) & (obj_power >= strongest[:, None] * floor)
              & (obj_power >= noise_variance * floor))
    labels = []
    # plain Python values for the per-detection bookkeeping (element access on numpy arrays
    # costs a microsecond each); the sums stay numpy's (its pairwise order)
    kind_l, src_obj_l = np.asarray(kind).tolist(), np.asarray(src_obj).tolist()
    src_rail_l, src_path_l = np.asarray(src_rail).tolist(), np.asarray(src_path).tolist()
    ids_l = np.asarray(object_ids).tolist()
    strongest_l = strongest.tolist()
    for i in range(n_det):
        pw = obj_power[i]
        pw_l = pw.tolist()
        az_l, rg_l = az[i].tolist(), rg[i].tolist()
        cand = np.flatnonzero(listed[i]).tolist()  # ascending index: the stable order of ties
        order = sorted(cand, key=lambda j: -pw_l[j])  # stable, as argsort(kind="stable")
        objs = [j for j in order if kind_l[j] == SOURCE_OBJECT]
        ghosts = [j for j in order if kind_l[j] == SOURCE_GHOST]
        total = float(pw[order].sum()) if order else 0.0
        obj_total = float(pw[objs].sum()) if objs else 0.0
        ghost_total = float(pw[ghosts].sum()) if ghosts else 0.0
        close = [j for j in order if pw_l[j] >= strongest_l[i] * margin]
        close_obj = {src_obj_l[j] for j in close if kind_l[j] == SOURCE_OBJECT}
        close_ghost = {src_obj_l[j] for j in close if kind_l[j] == SOURCE_GHOST}
        close_clutter = any(kind_l[j] == SOURCE_CLUTTER for j in close)
        labels.append(DetectionTruth(
            object_ids=tuple(ids_l[src_obj_l[j]] for j in objs),
            power_shares=tuple(pw_l[j] / obj_total for j in objs),
            azimuths_rad=tuple(az_l[j] for j in objs),
            ranges_m=tuple(rg_l[j] for j in objs),
            overlap=len(close) >= 2,
            ghost_ids=tuple(ids_l[src_obj_l[j]] for j in ghosts),
            ghost_rails=tuple(src_rail_l[j] for j in ghosts),
            ghost_paths=tuple(("direct", "double", "mixed")[src_path_l[j]] for j in ghosts),
            ghost_power_shares=tuple(pw_l[j] / ghost_total for j in ghosts),
            ghost_azimuths_rad=tuple(az_l[j] for j in ghosts),
            ghost_ranges_m=tuple(rg_l[j] for j in ghosts),
            object_share=obj_total / total if order else 0.0,
            ghost_share=ghost_total / total if order else 0.0,
            clutter_share=(total - obj_total - ghost_total) / total if order else 0.0,
            source=("object", "ghost", "clutter")[int(kind[order[0]])] if order else "noise",
            ghost_overlap=bool(close_obj and close_ghost),
            self_ghost_overlap=bool(close_obj & close_ghost),
            clutter_overlap=bool(close_obj and close_clutter)))
    return tuple(labels)
