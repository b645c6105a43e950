"""The recompute path (two-source ML), drop and inflate, against the issue's goals and the CRB."""

import math

import numpy as np
import pytest

from radar.bounds import deterministic_crb
from radar.config import UniformLinearArray
from radar.errors import ConfigError
from radar.resolve import (
    DropResolver,
    InflateResolver,
    ResolverConfig,
    TwoSourceResolver,
    make_resolver,
    two_source_ml,
)


def two_source_trials(rng, array, thetas, snr_db, trials, power_ratio_db=0.0):
    n = array.n_antennas
    amp = math.sqrt(10 ** (snr_db / 10))
    amps = amp * np.array([1.0, 10 ** (power_ratio_db / 20)])
    phases = np.exp(1j * rng.uniform(0, 2 * np.pi, (trials, 2)))
    steer = array.steering(np.asarray(thetas))  # (2, N)
    clean = (phases * amps) @ steer
    noise = (rng.standard_normal((trials, n)) + 1j * rng.standard_normal((trials, n)))
    return clean + noise / math.sqrt(2)


def run(resolver, snapshots):
    return [resolver.resolve(r, ml_azimuth_rad=0.0, noise_variance=1.0) for r in snapshots]


def resolved_fraction(results, thetas):
    sep = abs(thetas[1] - thetas[0])
    ok = 0
    for res in results:
        if res.n_sources == 2:
            est = np.array([a.azimuth_rad for a in res.angles])
            ok += bool(np.all(np.abs(est - np.sort(thetas)) < sep / 2))
    return ok / len(results)


@pytest.mark.parametrize(("n", "snr_db", "sep_bw", "goal"), [
    (4, 25.0, 0.5, 0.90),  # the goals for N = 4
    (4, 35.0, 0.3, 0.90),
    (3, 25.0, 0.5, 0.90),  # N = 3, exactly determined model: measured ~0.98
])
def test_resolution_rate(n, snr_db, sep_bw, goal):
    array = UniformLinearArray(n_antennas=n)
    sep = sep_bw * array.beamwidth_rad
    thetas = np.array([-sep / 2, sep / 2]) + math.radians(1.0)
    rng = np.random.default_rng(7)
    results = run(TwoSourceResolver(array), two_source_trials(rng, array, thetas, snr_db, 250))
    assert resolved_fraction(results, thetas) >= goal


def test_rmse_near_two_source_crb_at_one_beamwidth():
    array = UniformLinearArray(n_antennas=4)
    bw = array.beamwidth_rad
    thetas = np.array([-bw / 2, bw / 2])
    rng = np.random.default_rng(11)
    snr_db = 25.0
    results = run(TwoSourceResolver(array), two_source_trials(rng, array, thetas, snr_db, 600))
    est = np.array([[a.azimuth_rad for a in r.angles] for r in results if r.n_sources == 2])
    assert len(est) == len(results)
    rmse = np.sqrt(np.mean((est - thetas) ** 2, axis=0))
    amp = math.sqrt(10 ** (snr_db / 10))
    # The deterministic CRB depends on the relative phase; average the bound over it.
    crb = np.mean([np.diag(deterministic_crb(thetas, amp * np.array([1, np.exp(1j * p)]), 1.0,
                                             n_antennas=4, spacing_wavelengths=0.5))
                   for p in np.linspace(0, 2 * np.pi, 64, endpoint=False)], axis=0)
    ratio = rmse / np.sqrt(crb)
    assert np.all(ratio < 1.3), ratio
    assert np.all(ratio > 0.8), ratio  # far below the bound would mean a broken test


@pytest.mark.parametrize("snr_db", [15.0, 25.0])
def test_single_source_keeps_one_angle(snr_db):
    array = UniformLinearArray(n_antennas=4)
    rng = np.random.default_rng(3)
    thetas = np.array([math.radians(5.0), math.radians(-10.0)])
    snaps = two_source_trials(rng, array, thetas, snr_db, 300, power_ratio_db=-400.0)
    results = run(TwoSourceResolver(array), snaps)
    two = sum(r.n_sources == 2 for r in results)
    assert two / len(results) <= 0.02  # GLRT nominal false alarm 1e-3; headroom for the max
    errs = [r.angles[0].azimuth_rad - thetas[0] for r in results if r.n_sources == 1]
    sigma = [math.sqrt(r.angles[0].variance_rad2) for r in results if r.n_sources == 1]
    assert np.sqrt(np.mean(np.square(errs))) == pytest.approx(np.mean(sigma), rel=0.2)


def test_noise_free_pair_is_recovered_exactly():
    array = UniformLinearArray(n_antennas=4)
    thetas = np.radians([-7.0, 6.0])
    r = array.steering(thetas).T @ np.array([3.0, 2.0 * np.exp(1j)])
    fit = two_source_ml(r, array=array)
    np.testing.assert_allclose(fit.azimuths_rad, thetas, atol=1e-7)
    np.testing.assert_allclose(fit.amplitudes, [3.0, 2.0 * np.exp(1j)], atol=1e-5)
    assert fit.projection_power == pytest.approx(np.vdot(r, r).real, rel=1e-12)


def test_n3_fits_two_sources_with_zero_residual():
    array = UniformLinearArray(n_antennas=3)
    rng = np.random.default_rng(5)
    thetas = np.radians([-8.0, 8.0])
    r = two_source_trials(rng, array, thetas, 30.0, 1)[0]
    fit = two_source_ml(r, array=array)
    # Exactly determined: six real data, six real unknowns.
    assert fit.projection_power == pytest.approx(np.vdot(r, r).real, rel=1e-6)


def test_drop_returns_no_angle_and_inflate_widens_the_variance():
    array = UniformLinearArray(n_antennas=4)
    r = 10 * array.steering(0.05)
    drop = DropResolver(array).resolve(r, ml_azimuth_rad=0.05, noise_variance=1.0)
    assert drop.angles == () and drop.reaction == "drop"
    infl = InflateResolver(array).resolve(r, ml_azimuth_rad=0.05, noise_variance=1.0)
    assert infl.angles[0].azimuth_rad == 0.05
    # sqrt(crb + bw^2/12) >= bw / sqrt(12) = 8.66 deg for N = 4
    assert math.degrees(math.sqrt(infl.angles[0].variance_rad2)) == pytest.approx(8.66, abs=0.05)


@pytest.mark.parametrize("reaction", ["recompute", "drop", "inflate"])
def test_make_resolver_and_call_records(reaction):
    array = UniformLinearArray(n_antennas=4)
    res = make_resolver(array, ResolverConfig(reaction=reaction))
    out = res.resolve(5 * array.steering(0.1), ml_azimuth_rad=0.1, noise_variance=1.0)
    assert out.reaction == reaction and out.elapsed_s >= 0.0


def test_nan_snapshot_gives_no_angle_instead_of_raising():
    array = UniformLinearArray(n_antennas=4)
    r = np.array([1, np.nan, 1, 1], complex)
    out = TwoSourceResolver(array).resolve(r, ml_azimuth_rad=math.nan, noise_variance=1.0)
    assert out.angles == () and out.n_sources == 0


def test_bad_calls_and_configs():
    array = UniformLinearArray(n_antennas=4)
    with pytest.raises(ValueError) as info:
        TwoSourceResolver(array).resolve(np.ones(3, complex), ml_azimuth_rad=0.0,
                                         noise_variance=1.0)
    assert str(info.value) == "snapshot must have shape (4,); got (3,)"
    with pytest.raises(ValueError) as info:
        DropResolver(array).resolve(np.ones(4, complex), ml_azimuth_rad=0.0, noise_variance=0.0)
    assert str(info.value) == "noise_variance must be a finite float > 0; got 0.0"
    with pytest.raises(ConfigError) as info:
        ResolverConfig(reaction="recalculate")
    assert str(info.value) == ("the 'reaction' parameter of ResolverConfig must be one of "
                               "'recompute', 'drop', 'inflate'; got 'recalculate'")
