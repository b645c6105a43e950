"""CA-CFAR, peak picking, interpolation, SNR and truth labels against theory."""

import math

import numpy as np
import pytest
from radar_helpers import POINT_RADAR, car_at, nearest, with_
from scipy import stats

from radar.config import DetectionConfig, RadarConfig, UniformLinearArray
from radar.detect import (
    ca_cfar,
    cfar_alpha,
    cfar_pfa,
    cfar_threshold,
    exact_alpha,
    find_peaks,
    interpolate_peaks,
    label_cells,
    training_cell_counts,
    training_eigenvalues,
)
from radar.false_alarms import noise_only_map
from radar.scene import cell_snr
from radar.sensor import RadarSensor

CFG = POINT_RADAR  # point-target physics (radar_helpers.point_scene)
WF = CFG.waveform
DR, DV = WF.range_resolution_m, WF.velocity_resolution_mps


def test_default_threshold_factor():
    # N = 4 channels, M = 21 * 13 - 5 * 5 = 248 training cells, pfa = 1e-6
    assert training_cell_counts(CFG.detection, WF.n_range_bins)[70] == 248
    alpha = float(cfar_alpha(1e-6, 4, 248))
    assert alpha == pytest.approx(stats.f.ppf(1 - 1e-6, 8, 8 * 248))
    assert 10 * math.log10(alpha) == pytest.approx(7.31, abs=0.01)


@pytest.mark.parametrize(("guard", "train"), [((2, 2), (8, 4)), ((1, 0), (3, 2)),
                                              ((0, 3), (1, 1))])
def test_training_mean_matches_brute_force(guard, train):
    cfg = DetectionConfig(guard_cells=guard, training_cells=train)
    rng = np.random.default_rng(0)
    rd = rng.standard_normal((30, 16, 2)) + 1j * rng.standard_normal((30, 16, 2))
    res = ca_cfar(rd, cfg)
    power = np.sum(np.abs(rd) ** 2, axis=2)
    counts = training_cell_counts(cfg, 30)
    (g_r, g_d), (t_r, t_d) = guard, train
    for p, q in [(0, 0), (1, 15), (15, 7), (29, 3), (28, 14)]:
        cells = [(pp, (q + dq) % 16)
                 for pp in range(p - g_r - t_r, p + g_r + t_r + 1) if 0 <= pp < 30
                 for dq in range(-g_d - t_d, g_d + t_d + 1)
                 if abs(pp - p) > g_r or abs(dq) > g_d]
        assert len(cells) == counts[p]
        assert res.training_mean[p, q] == pytest.approx(np.mean([power[c] for c in cells]))
        assert res.alpha[p] == pytest.approx(stats.f.ppf(1 - cfg.pfa, 4, 4 * counts[p]))


def test_exact_pfa_of_independent_cells_is_the_f_tail():
    for n, m, pfa in ((4, 248, 1e-6), (3, 128, 1e-3), (1, 20, 1e-2)):
        alpha = float(stats.f.ppf(1 - pfa, 2 * n, 2 * m * n))
        assert float(cfar_pfa(alpha, n, np.ones(m))) == pytest.approx(pfa, rel=1e-9)
        assert exact_alpha(pfa, n, np.ones(m)) == pytest.approx(alpha, rel=1e-9)


@pytest.mark.parametrize("window", ["hann", "hamming"])
@pytest.mark.parametrize(("pfa", "n"), [(1e-2, 4), (1e-6, 4), (1e-4, 3), (1e-3, 1)])
def test_exact_pfa_matches_characteristic_function_inversion(window, pfa, n):
    # an independent route to the same probability: D = X - alpha Z has the characteristic
    # function (1 - jt)^-N prod_i (1 + jt alpha mu_i)^-N, and P(D > 0) follows from the
    # Gil-Pelaez inversion 1/2 + (1/pi) int_0^inf Im(phi(t)) / t dt
    from scipy import integrate
    lam = training_eigenvalues(CFG.detection, 10, 10, window, 128, 256)
    assert lam.size == 248 and lam.sum() == pytest.approx(248.0)  # trace of a correlation
    mu = lam / lam.size
    alpha = float(cfar_alpha(pfa, n, 248))

    def integrand(t):
        log_phi = -n * np.log(1 - 1j * t) - n * np.sum(np.log1p(1j * t * alpha * mu))
        return np.imag(np.exp(log_phi)) / t

    value, _ = integrate.quad(integrand, 0, np.inf, limit=2000, epsabs=1e-13, epsrel=1e-12)
    p = float(cfar_pfa(alpha, n, lam))
    assert p == pytest.approx(0.5 + value / np.pi, rel=1e-6)
    assert p > pfa * 1.02  # the window's correlation matters at every one of these


def test_exact_threshold_rows_of_the_default_sensor():
    alpha = cfar_threshold(CFG.detection, 141, 128, 4, window="hann", range_period=256)
    assert alpha[70] == pytest.approx(5.5087, abs=1e-4)  # 7.41 dB against 7.31 dB for F
    assert np.all(alpha[:10] > alpha[10]) and np.all(np.diff(alpha[:11]) < 0)
    np.testing.assert_allclose(alpha[10:131], alpha[70], rtol=1e-12)
    np.testing.assert_allclose(alpha[::-1], alpha, rtol=1e-12)  # the two ends mirror
    independent = cfar_threshold(CFG.detection, 141, 128, 4, window="hann",
                                 range_period=256, threshold="independent")
    np.testing.assert_allclose(independent, cfar_alpha(1e-6, 4, training_cell_counts(
        CFG.detection, 141)))
    # rect: independent cells, the two coincide
    np.testing.assert_allclose(cfar_threshold(CFG.detection, 141, 128, 4, window="rect"),
                               independent, rtol=1e-9)
    lam = training_eigenvalues(CFG.detection, 10, 10, "hann", 128, 256)
    assert float(cfar_pfa(independent[70], 4, lam)) / 1e-6 == pytest.approx(1.4816, abs=1e-3)


@pytest.mark.parametrize("rows", [(10, 10), (3, 10)])  # a full and a truncated window
def test_threshold_does_not_depend_on_the_blas_thread_pool(rows):
    # LAPACK's eigensolver rounds the training cells' eigenvalues differently on two OpenBLAS
    # threads than on one (by ~1e-14 at 248 cells); the threshold, and the false-alarm model
    # derived from it, must be the command line's (one thread) in any process
    from threadpoolctl import threadpool_limits

    from radar.detect import _threshold_rows
    from radar.false_alarms import derive_false_alarm_model
    from radar.sparse import _model_key

    def fresh() -> None:  # the eigenvalues and thresholds are cached per process
        training_eigenvalues.cache_clear()
        _threshold_rows.cache_clear()

    uncached = training_eigenvalues.__wrapped__
    with threadpool_limits(limits=1):
        one = uncached(CFG.detection, *rows, "hann", 128, 256)
        fresh()
        model_one = derive_false_alarm_model(_model_key(RadarConfig()), n_draws=256)
    with threadpool_limits(limits=2):
        two = uncached(CFG.detection, *rows, "hann", 128, 256)
        fresh()
        model_two = derive_false_alarm_model(_model_key(RadarConfig()), n_draws=256)
    fresh()
    assert np.array_equal(one, two)
    assert all(np.array_equal(a, b) for a, b in zip(model_one.records, model_two.records,
                                                    strict=True))


def test_exact_threshold_refuses_guard_cells_the_window_correlates():
    with pytest.raises(ValueError, match="guard cells >= 2"):
        cfar_threshold(DetectionConfig(guard_cells=(1, 2)), 141, 128, 4, window="hann")
    from radar.errors import ConfigError
    with pytest.raises(ConfigError) as err:
        RadarSensor(with_(CFG, detection=DetectionConfig(guard_cells=(2, 1))))
    assert str(err.value).startswith("the 'guard_cells' parameter of DetectionConfig must be "
                                     "a pair of ints >= 2 with the 'hann' window")
    RadarSensor(with_(CFG, window="rect", detection=DetectionConfig(guard_cells=(0, 1))))


def _mask_counts(config, n_frames, seed, rows=slice(None), fidelity="fast"):
    """Per-frame CFAR-mask counts in ``rows`` of noise-only maps, both threshold models on the
    same maps: ({threshold: (frames,)}, cells per frame)."""
    rng = np.random.default_rng(seed)
    counts = {"exact": np.zeros(n_frames), "independent": np.zeros(n_frames)}
    wf = config.waveform
    cells = 0
    for f in range(n_frames):
        rd = noise_only_map(config, rng, fidelity)
        for t in counts:
            mask = ca_cfar(rd, config.detection, window=config.window,
                           range_period=wf.samples_per_chirp, threshold=t).mask[rows]
            counts[t][f] = mask.sum()
            cells = mask.size
    return counts, cells


def _check_rate(counts, expected, z=4.0):
    """|mean - expected| < z standard errors (the per-frame spread, which includes the
    clustering of neighbouring mask cells)."""
    se = counts.std(ddof=1) / math.sqrt(counts.size)
    return abs(counts.mean() - expected) < z * se, (counts.mean(), expected, se)


@pytest.mark.parametrize(("pfa", "n_antennas", "window", "rows", "n_frames", "fidelity"), [
    (1e-3, 4, "hann", slice(None), 200, "fast"),
    (1e-3, 3, "hann", slice(None), 200, "fast"),
    (1e-3, 4, "hamming", slice(None), 200, "fast"),
    (1e-2, 4, "hann", np.r_[0:10, 131:141], 60, "fast"),  # truncated training windows
    (1e-2, 4, "hann", slice(None), 25, "cube"),
], ids=["pfa1e-3", "pfa1e-3-n3", "hamming", "edges", "cube"])
def test_cfar_realised_false_alarm_rate_is_the_configured_pfa(pfa, n_antennas, window, rows,
                                                              n_frames, fidelity):
    config = with_(CFG, window=window, detection=DetectionConfig(pfa=pfa),
                   array=UniformLinearArray(n_antennas=n_antennas))
    counts, cells = _mask_counts(config, n_frames, seed=7, rows=rows, fidelity=fidelity)
    ok, info = _check_rate(counts["exact"], cells * pfa)
    assert ok, info
    # the F-distribution threshold's realised rate is the exact formula's prediction for it...
    wf = config.waveform
    per_row = np.array([cfar_pfa(a, n_antennas, training_eigenvalues(
        config.detection, min(p, 10), min(wf.n_range_bins - 1 - p, 10), window,
        wf.chirps_per_frame, wf.samples_per_chirp))
        for p, a in enumerate(cfar_alpha(pfa, n_antennas, training_cell_counts(
            config.detection, wf.n_range_bins)))])
    predicted = per_row[np.arange(wf.n_range_bins)[rows]].sum() * wf.chirps_per_frame
    ok, info = _check_rate(counts["independent"], predicted)
    assert ok, info
    # ...and, where the excess is large enough to see in these frames, not the design
    if fidelity == "fast" and pfa == 1e-3:
        ok, info = _check_rate(counts["independent"], cells * pfa)
        assert not ok, info


@pytest.mark.slow
def test_cfar_false_alarm_rate_at_the_default_pfa_tells_1_5x_from_1x():
    # 8000 noise-only frames of the default sensor: 143 mask cells expected at the design
    # rate, 212 with the old threshold (1.48 x); Poisson sigma 12
    counts, cells = _mask_counts(CFG, 8000, seed=8)
    ok, info = _check_rate(counts["exact"], cells * 1e-6)
    assert ok, info
    ok, info = _check_rate(counts["independent"], cells * 1e-6)
    assert not ok, info
    ok, info = _check_rate(counts["independent"], cells * 1e-6 * 1.4816)
    assert ok, info


@pytest.mark.slow
def test_cube_false_alarm_rate_is_the_configured_pfa():
    config = with_(CFG, fidelity="cube", detection=DetectionConfig(pfa=1e-3))
    counts, cells = _mask_counts(config, 300, seed=3, fidelity="cube")
    ok, info = _check_rate(counts["exact"], cells * 1e-3)
    assert ok, info
    ok, info = _check_rate(counts["independent"], cells * 1e-3)
    assert not ok, info


def test_plateau_gives_one_peak_and_doppler_wraps():
    power = np.ones((10, 8))
    power[4, 2] = power[4, 3] = 5.0  # equal plateau
    power[6, 7] = 9.0
    power[6, 0] = 8.0  # circular neighbour of (6, 7)
    mask = power > 2
    r, d = find_peaks(power, mask, min_range_bin=0)
    assert list(zip(r.tolist(), d.tolist(), strict=True)) == [(4, 2), (6, 7)]
    r, _ = find_peaks(power, mask, min_range_bin=5)
    assert r.tolist() == [6]


@pytest.mark.parametrize("offset", [-0.4, -0.13, 0.0, 0.27, 0.49])
def test_log_parabola_is_exact_on_a_gaussian(offset):
    x = np.arange(9)
    prof = np.exp(-0.5 * ((x - 4 - offset) / 1.1) ** 2)
    power = np.outer(prof, prof[::-1])  # peak at (4, 4) in both axes
    dr, dd = interpolate_peaks(power, np.array([4]), np.array([4]))
    assert dr[0] == pytest.approx(offset, abs=1e-12)
    assert dd[0] == pytest.approx(-offset, abs=1e-12)


@pytest.mark.parametrize("fidelity", ["fast", "cube"])
@pytest.mark.parametrize(("range_m", "rate_mps", "azimuth_deg"),
                         [(20.3, -13.37, 0.0), (61.05, 2.0, 9.0), (143.9, -31.3, -16.0),
                          (229.0, 17.71, 4.0)])
def test_single_target_range_and_rate_within_a_fraction_of_a_cell(fidelity, range_m, rate_mps,
                                                                  azimuth_deg):
    config = with_(CFG, fidelity=fidelity)
    frame = RadarSensor(config).observe([car_at(range_m, azimuth_deg, rate_mps, rcs_dbsm=20.0)],
                                        time_s=0.0,
                                        rng=np.random.default_rng(12))
    det = nearest(frame.detections, range_m)
    # 0.15 cell: about 4 sigma of the interpolation noise at the farthest point (22 dB)
    assert abs(det.range_m - range_m) < 0.15 * DR
    assert abs(det.range_rate_mps - rate_mps) < 0.15 * DV
    assert det.range_bin == round(range_m / DR)
    assert frame.truths[frame.detections.index(det)].object_ids == (1,)


@pytest.mark.parametrize(("fidelity", "range_bin"), [("fast", 28), ("fast", 56), ("fast", 112),
                                                     ("cube", 56)])
def test_measured_cell_snr_matches_the_link_budget(fidelity, range_bin):
    range_m = range_bin * DR  # on a bin centre: no scalloping loss
    config = with_(CFG, fidelity=fidelity)
    sensor = RadarSensor(config)
    rng = np.random.default_rng(range_bin)
    snr = []
    for _ in range(25):
        frame = sensor.observe([car_at(range_m, 3.0, 10 * DV)], time_s=0.0, rng=rng)
        snr.append(nearest(frame.detections, range_m).snr_linear)
    predicted_db = 10 * math.log10(cell_snr(range_m, 10.0, config))
    assert 10 * math.log10(np.mean(snr)) == pytest.approx(predicted_db, abs=1.0)


@pytest.mark.slow
@pytest.mark.parametrize("range_bin", [20, 90, 139])
def test_measured_cell_snr_monte_carlo_long(range_bin):
    range_m = range_bin * DR
    sensor = RadarSensor(CFG)
    rng = np.random.default_rng(100 + range_bin)
    snr = [nearest(sensor.observe([car_at(range_m, -5.0, -4 * DV)], time_s=0.0,
                                  rng=rng).detections, range_m).snr_linear
           for _ in range(300)]
    predicted_db = 10 * math.log10(cell_snr(range_m, 10.0, CFG))
    assert 10 * math.log10(np.mean(snr)) == pytest.approx(predicted_db, abs=0.3)


def _contrib(powers_db, n=4):
    """(1, O, N) contributions with per-object powers, one scatterer per object."""
    amp = np.sqrt(10 ** (np.asarray(powers_db) / 10))
    c = (amp[:, None] * np.ones(n)).astype(complex)[None]
    return c, np.abs(c[:, :, 0]) ** 2


@pytest.mark.parametrize(("powers_db", "ids", "overlap"), [
    ([50.0], (10,), False),
    ([50.0, 45.0], (10, 11), True),
    ([39.5, 50.0, 38.0], (11, 10, 12), False),  # 10.5 and 12 dB down: listed, no overlap
    ([50.0, 49.0, 10.0], (10, 11), True),  # third is 40 dB down: below the 30 dB floor
    ([-40.0], (), False),  # far below the noise: a false alarm has no object
])
def test_truth_labels_order_shares_floor_and_overlap(powers_db, ids, overlap):
    contrib, scat_power = _contrib(powers_db)
    o = len(powers_db)
    (label,) = label_cells(contrib, scat_power, np.arange(o), np.arange(10, 10 + o),
                           np.linspace(-0.1, 0.1, o), np.full(o, 50.0), 1.0, CFG.detection)
    assert label.object_ids == ids
    assert label.overlap is overlap
    if ids:
        assert sum(label.power_shares) == pytest.approx(1.0)
        assert list(label.power_shares) == sorted(label.power_shares, reverse=True)


def test_truth_azimuth_is_power_weighted_over_scatterers():
    # one object, two scatterers at 0.1 and 0.3 rad with cell powers 3 : 1
    contrib = np.ones((1, 1, 4), dtype=complex) * 2.0
    scat_power = np.array([[3.0, 1.0]])
    (label,) = label_cells(contrib, scat_power, np.array([0, 0]), np.array([5]),
                           np.array([0.1, 0.3]), np.array([40.0, 44.0]), 1.0, CFG.detection)
    assert label.azimuths_rad[0] == pytest.approx(0.15)
    assert label.ranges_m[0] == pytest.approx(41.0)


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"pfa": 0.5}, "the 'pfa' parameter of DetectionConfig must be a finite float in "
                   "(0.0, 0.1]; got 0.5"),
    ({"training_cells": (0, 4)}, "the 'training_cells' parameter of DetectionConfig must be a "
                                 "pair of ints >= 1; got (0, 4)"),
    ({"guard_cells": (2,)}, "the 'guard_cells' parameter of DetectionConfig must be a pair of "
                            "ints >= 0; got (2,)"),
])
def test_detection_config_errors(kwargs, message):
    from radar.errors import ConfigError
    with pytest.raises(ConfigError) as err:
        DetectionConfig(**kwargs)
    assert str(err.value) == message


def test_cfar_window_wider_than_the_doppler_axis_is_refused():
    from radar.config import FmcwWaveform
    from radar.errors import ConfigError
    with pytest.raises(ConfigError) as err:
        RadarConfig(waveform=FmcwWaveform(chirps_per_frame=8))
    assert str(err.value) == (
        "the 'detection' parameter of RadarConfig must be a config whose Doppler CFAR window "
        "2 (guard + training) + 1 is <= chirps_per_frame = 8; got 13")
    rd = np.ones((20, 8, 4), dtype=complex)
    with pytest.raises(ValueError, match="fewer than the CFAR window"):
        ca_cfar(rd, DetectionConfig(guard_cells=(1, 2), training_cells=(2, 2)))


def test_cfar_threshold_is_exact_on_independent_cells():
    """With independent cells X / mean(training) ~ F(2N, 2MN) exactly, so the false-alarm
    rate must match pfa tightly (5 sigma = 8 % here). A threshold from F(2N, 2M) (forgetting
    the N channels of the training cells) is 16 % off at pfa 1e-3 and fails this."""
    pfa = 1e-3
    config = with_(CFG, detection=DetectionConfig(pfa=pfa))
    rng = np.random.default_rng(11)
    hits = cells = 0
    for _ in range(200):
        shape = (config.waveform.n_range_bins, config.waveform.chirps_per_frame, 4)
        iid = (rng.standard_normal(shape) + 1j * rng.standard_normal(shape)) / math.sqrt(2)
        mask = ca_cfar(iid, config.detection).mask
        hits += int(mask.sum())
        cells += mask.size
    assert abs(hits - cells * pfa) < 5 * math.sqrt(cells * pfa), (hits, cells * pfa)
