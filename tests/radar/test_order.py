"""The vehicle model order of a split: closed forms, the rule, and its place in the chain."""

import math

import numpy as np
import pytest

from radar.config import FmcwWaveform, UniformLinearArray
from radar.errors import ConfigError
from radar.estimate import MlAngleEstimator
from radar.order import (
    VehicleModelOrder,
    VehicleOrderConfig,
    across_los_separation_m,
    added_power_shares,
    outline_cross_extent_m,
)
from radar.pipeline import AngleProcessor
from radar.resolve import AngleHypothesis, Resolution, TwoSourceResolver
from radar.types import Detection, DetectionTruth, RadarFrame
from tracker.config import DEFAULT_CLUSTER_MAX_LENGTH_M, DEFAULT_CLUSTER_MAX_WIDTH_M

ARRAY = UniformLinearArray()
WAVEFORM = FmcwWaveform()
RANGE_M = 40.0  # [m]


def azimuth(y_m: float, range_m: float = RANGE_M) -> float:
    """Azimuth [rad] of a point ``y_m`` across the boresight at ``range_m``."""
    return math.asin(y_m / range_m)


def noise_free(points: list[tuple[float, complex]]) -> np.ndarray:
    """Snapshot (N,) of sources (y [m] across at RANGE_M, complex amplitude), no noise."""
    return sum(a * ARRAY.steering(azimuth(y)) for y, a in points)


def two_vehicles(points: list[tuple[float, complex]], **config) -> bool:
    """The rule on a noise-free snapshot, its two hypotheses at the true azimuths."""
    hyps = tuple(AngleHypothesis(azimuth(y), 1e-6) for y, _ in points)
    order = VehicleModelOrder(ARRAY, VehicleOrderConfig(**config))
    return order.two_vehicles(hyps, RANGE_M, noise_free(points))


def test_the_outline_is_the_trackers():
    cfg = VehicleOrderConfig()
    assert (cfg.max_length_m, cfg.max_width_m) == (DEFAULT_CLUSTER_MAX_LENGTH_M,
                                                   DEFAULT_CLUSTER_MAX_WIDTH_M)


@pytest.mark.parametrize(("bearing_deg", "expected_m"), [
    (0.0, 2.2),  # seen from behind: its width
    (90.0, 5.5),  # seen from the side: its length
    (30.0, 2.2 * math.cos(math.radians(30)) + 5.5 * 0.5),
    (-30.0, 2.2 * math.cos(math.radians(30)) + 5.5 * 0.5),
])
def test_outline_cross_extent_closed_form(bearing_deg, expected_m):
    got = outline_cross_extent_m(math.radians(bearing_deg), 5.5, 2.2)
    assert got == pytest.approx(expected_m, rel=1e-12)


def test_separation_is_the_chord_across_the_line_of_sight():
    a, b = math.radians(10.0), math.radians(16.0)
    chord = math.dist((RANGE_M * math.cos(a), RANGE_M * math.sin(a)),
                      (RANGE_M * math.cos(b), RANGE_M * math.sin(b)))
    assert across_los_separation_m(RANGE_M, a, b) == pytest.approx(chord, rel=1e-12)
    assert across_los_separation_m(RANGE_M, b, a) == pytest.approx(chord, rel=1e-12)


def test_added_power_shares_against_the_direct_projection():
    """The closed form against least squares with numpy: ||P_2 r||^2 from lstsq, each
    source's added power = ||P_2 r||^2 - ||P_j r||^2; and two orthogonal steering vectors
    (spatial frequencies 2 pi / N apart) give each source its own power share."""
    rng = np.random.default_rng(0)
    for _ in range(20):
        t = rng.uniform(-0.3, 0.3, size=2)
        r = rng.standard_normal(4) + 1j * rng.standard_normal(4)
        a = ARRAY.steering(t).T  # (N, 2)
        fit = a @ np.linalg.lstsq(a, r, rcond=None)[0]
        p2 = np.vdot(fit, fit).real
        alone = [abs(np.vdot(a[:, j], r)) ** 2 / 4 for j in (0, 1)]
        expected = ((p2 - alone[1]) / p2, (p2 - alone[0]) / p2)
        assert added_power_shares(ARRAY, r, *t) == pytest.approx(expected, rel=1e-9)
    t1, t2 = 0.0, math.asin(0.5)  # omega 0 and pi/2: orthogonal at N = 4
    r = 3.0 * ARRAY.steering(t1) + 1.0j * ARRAY.steering(t2)
    assert added_power_shares(ARRAY, r, t1, t2) == pytest.approx((0.9, 0.1), rel=1e-12)
    assert added_power_shares(ARRAY, r, t1, t1) == (0.0, 0.0)


@pytest.mark.parametrize(("points", "two"), [
    ([(-4.0, 1.0), (4.0, 0.7j)], True),  # the twin pair, a lane either side
    ([(-2.0, 1.0), (2.0, 1.0j)], True),  # two cars a lane apart
    ([(-2.0, 1.0), (2.0, 0.05)], False),  # a lane apart, the second adds 0.03 %: one vehicle
    ([(-1.0, 1.0), (1.0, 1.0j)], False),  # 2 m apart: the two rear corners of one car
    # off the boresight (mean bearing 17 deg: the outline spans 3.71 m across): 2.7 m apart
    # is one vehicle, though wider than a car's width
    ([(10.4, 1.0), (13.0, 1.0)], False),
    ([(8.0, 1.0), (12.5, 1.0)], True),  # mean bearing 14.9 deg, extent 3.54 m, 4.66 m apart
])
def test_the_rule(points, two):
    assert two_vehicles(points) is two


def test_the_share_threshold_decides_a_weak_second_source():
    """Two cars a lane apart in phase: at 0.2 beamwidth the weaker adds 3.2 % of the fit."""
    points = [(-2.0, 1.0), (2.0, 1.0)]
    assert added_power_shares(ARRAY, noise_free(points), azimuth(-2), azimuth(2)) \
        == pytest.approx((0.032, 0.032), abs=5e-4)
    assert two_vehicles(points, min_added_share=0.03)
    assert not two_vehicles(points, min_added_share=0.035)


def test_anything_but_two_finite_hypotheses_is_not_two_vehicles():
    order = VehicleModelOrder(ARRAY)
    r = noise_free([(-2.0, 1.0), (2.0, 1.0j)])
    two = (AngleHypothesis(azimuth(-2), 1e-6), AngleHypothesis(azimuth(2), 1e-6))
    assert order.two_vehicles(two, RANGE_M, r)
    assert not order.two_vehicles(two[:1], RANGE_M, r)
    assert not order.two_vehicles(two, math.nan, r)
    assert not order.two_vehicles((AngleHypothesis(math.nan, 1.0), two[1]), RANGE_M, r)


def largest_pull_deg(share: float, separation_deg: float) -> float:
    """The largest shift [deg] of the single-source ML angle away from a strong source at
    broadside by a second source ``separation_deg`` away with ``share`` of the power, over
    180 relative phases, noise-free, N = 4."""
    from radar.estimate import ml_angles

    ratio = math.sqrt(share / (1 - share))
    phases = np.linspace(0.0, 2 * np.pi, 180, endpoint=False)
    snaps = ARRAY.steering(0.0)[None, :] + ratio * np.exp(1j * phases)[:, None] \
        * ARRAY.steering(math.radians(separation_deg))[None, :]
    return float(np.max(np.abs(np.degrees(ml_angles(snaps, spacing_wavelengths=0.5,
                                                    fov_deg=ARRAY.fov_deg)))))


@pytest.mark.parametrize(("share", "separation_deg", "pull_deg"), [
    (0.02, 2.0, 0.33), (0.02, 5.0, 0.80), (0.02, 10.0, 1.42), (0.02, 20.0, 1.84),
    (0.05, 20.0, 2.92),
])
def test_the_pull_a_weak_source_leaves_on_the_ml_angle(share, separation_deg, pull_deg):
    """The figures of radar.order's docstring."""
    assert largest_pull_deg(share, separation_deg) == pytest.approx(pull_deg, abs=0.02)


def test_the_pull_at_two_percent_stays_below_1_85_deg_within_one_beamwidth():
    worst = max(largest_pull_deg(0.02, sep) for sep in range(1, 31))
    assert 1.8 < worst < 1.85


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"max_width_m": 0.0},
     "the 'max_width_m' parameter of VehicleOrderConfig must be a finite float > 0.0; got 0.0"),
    ({"max_length_m": math.inf},
     "the 'max_length_m' parameter of VehicleOrderConfig must be a finite float > 0.0; got inf"),
    ({"min_added_share": 0.5},
     "the 'min_added_share' parameter of VehicleOrderConfig must be a finite float in "
     "[0.0, 0.5); got 0.5"),
    ({"merge": "strongest"},
     "the 'merge' parameter of VehicleOrderConfig must be one of 'ml', 'dominant'; got "
     "'strongest'"),
])
def test_config_errors_are_one_line(kwargs, message):
    with pytest.raises(ConfigError) as info:
        VehicleOrderConfig(**kwargs)
    assert str(info.value) == message


def test_model_order_takes_only_an_array_and_its_config():
    with pytest.raises(ConfigError, match="'array' parameter of VehicleModelOrder must be a "
                                          "UniformLinearArray; got 4"):
        VehicleModelOrder(4)
    with pytest.raises(ConfigError, match="must be a VehicleOrderConfig; got 3"):
        VehicleModelOrder(ARRAY, 3)


# --- in the angle chain ------------------------------------------------------------------


def snapshot_of(points: list[tuple[float, complex]], rng: np.random.Generator) -> np.ndarray:
    """Sum of sources (y [m] across at RANGE_M, complex amplitude) plus unit complex noise."""
    r = noise_free(points)
    noise = (rng.standard_normal(ARRAY.n_antennas)
             + 1j * rng.standard_normal(ARRAY.n_antennas)) / math.sqrt(2)
    return r + noise


def frame_of(snapshots: list[np.ndarray]) -> RadarFrame:
    dets = tuple(Detection(range_m=RANGE_M, range_rate_mps=-1.0, snapshot=s, noise_variance=1.0,
                           snr_db=float(10 * np.log10(np.sum(np.abs(s) ** 2) / ARRAY.n_antennas)),
                           range_bin=22, doppler_bin=-1) for s in snapshots)
    truth = DetectionTruth(object_ids=(1,), power_shares=(1.0,), azimuths_rad=(0.0,),
                           ranges_m=(RANGE_M,), overlap=False)
    return RadarFrame(time_s=0.0, detections=dets, truths=(truth,) * len(dets))


def chain(order: VehicleModelOrder | None) -> AngleProcessor:
    return AngleProcessor(array=ARRAY, waveform=WAVEFORM, estimator=MlAngleEstimator(ARRAY),
                          resolver=TwoSourceResolver(ARRAY), order=order)


def test_a_lone_car_split_by_the_glrt_is_handed_on_as_one_vehicle():
    """Four scatterers across a 1.8 m rear face at 40 m, about 40 dB, 200 noise draws: the
    GLRT against white noise calls a third of them two sources; the vehicle order hands most
    of those on as one (the rest put a source beyond the outline with real power, as in
    traffic: ``benchmarks/resolver_model_order.py``), each as the ML angle with its CRB,
    exactly what the chain without a resolver hands on."""
    rng = np.random.default_rng(3)
    face = [(-0.9, 60 + 20j), (-0.3, -35 + 40j), (0.4, 50 - 10j), (0.9, 30 + 45j)]
    frame = frame_of([snapshot_of(face, rng) for _ in range(200)])
    glrt = chain(None).process(frame)
    vehicle = chain(VehicleModelOrder(ARRAY)).process(frame)
    plain = AngleProcessor(array=ARRAY, waveform=WAVEFORM,
                           estimator=MlAngleEstimator(ARRAY)).process(frame)
    split = [len(r.angles) == 2 for r in glrt.reports]
    merged = [len(g.angles) == 2 and len(v.angles) == 1
              for g, v in zip(glrt.reports, vehicle.reports, strict=True)]
    assert sum(split) >= 50  # 69 of 200 with this seed
    assert sum(merged) >= 0.8 * sum(split)  # 60 of 69
    assert vehicle.splits_merged == sum(merged) and glrt.splits_merged == 0
    assert vehicle.resolver_calls == 200  # the call is still made and counted
    for g, v, p, m in zip(glrt.reports, vehicle.reports, plain.reports, merged, strict=True):
        # merged: bit for bit the reliable detection's hypothesis; otherwise the resolver's
        assert v.angles == (p.angles if m else g.angles)


def test_merge_dominant_hands_on_the_splits_stronger_source_with_its_own_variance():
    """Angle glint: two scatterers at either end of a 1.8 m face, nearly in antiphase (50 and
    42 in amplitude). The single-source ML angle of their sum lies 6-7 m off the car; the GLRT
    splits every snapshot, the vehicle order merges about half of the splits (narrower than
    the outline). Merged, ``merge="dominant"`` hands on the stronger fitted source, on the
    car, with its two-source variance; the splits kept as two are the same under both
    rules. (With three scatterers the stronger source of a near-cancelling fit can lie far
    off too: docs/angles.md, "What a merge hands on".)"""
    rng = np.random.default_rng(5)
    face = [(-0.9, 50 + 0j), (0.9, -42 + 4j)]
    frame = frame_of([snapshot_of(face, rng) for _ in range(100)])
    glrt = chain(None).process(frame)
    ml = chain(VehicleModelOrder(ARRAY)).process(frame)
    dominant = chain(VehicleModelOrder(ARRAY, VehicleOrderConfig(merge="dominant"))).process(
        frame)
    assert dominant.splits_merged == ml.splits_merged >= 30  # 53 of 100 with this seed
    lateral = {"ml": [], "dominant": []}
    for g, m, d in zip(glrt.reports, ml.reports, dominant.reports, strict=True):
        if len(g.angles) == 2 and len(m.angles) == 1:  # merged
            strong = max(g.angles, key=lambda h: abs(h.amplitude))
            assert d.angles == (strong,)
            lateral["ml"].append(RANGE_M * math.sin(m.angles[0].azimuth_rad))
            lateral["dominant"].append(RANGE_M * math.sin(strong.azimuth_rad))
        else:
            assert d.angles == m.angles
    assert np.median(np.abs(lateral["ml"])) > 5.0  # glint: metres off the 1.8 m face
    assert np.median(np.abs(lateral["dominant"])) < 1.2  # on the face (ends at +-0.9 m)


def test_the_dominant_of_a_split_is_the_larger_amplitude_first_on_a_tie():
    a = AngleHypothesis(0.01, 1e-4, 3 + 0j)
    b = AngleHypothesis(-0.02, 2e-4, 0 + 4j)
    assert VehicleModelOrder.dominant((a, b)) is b and VehicleModelOrder.dominant((b, a)) is b
    tie = AngleHypothesis(0.03, 1e-4, 0 - 3j)
    assert VehicleModelOrder.dominant((a, tie)) is a
    with pytest.raises(ValueError, match="must be two hypotheses; got 1"):
        VehicleModelOrder.dominant((a,))


def test_two_cars_in_the_lanes_either_side_stay_split():
    """The twin-adjacent geometry: cars 4 m either side at 40 m (0.4 beamwidth apart), both
    resolved to their places and kept as two."""
    rng = np.random.default_rng(4)
    pair = [(-4.0, 80 + 0j), (4.0, 0 + 70j)]
    frame = frame_of([snapshot_of(pair, rng) for _ in range(20)])
    out = chain(VehicleModelOrder(ARRAY)).process(frame)
    assert out.splits_merged == 0
    assert all(len(r.angles) == 2 for r in out.reports)
    for r in out.reports:
        ys = sorted(RANGE_M * math.sin(h.azimuth_rad) for h in r.angles)
        assert ys == pytest.approx([-4.0, 4.0], abs=1.0)  # each on its car, a lane apart


class OneSourceResolver:
    def resolve(self, snapshot, *, ml_azimuth_rad, noise_variance):
        return Resolution("recompute", (AngleHypothesis(ml_azimuth_rad, 1e-4),), 1, 0.0, 0.0)


def test_order_leaves_single_source_results_alone_and_needs_a_resolver():
    rng = np.random.default_rng(5)
    frame = frame_of([snapshot_of([(0.0, 50)], rng)])
    proc = AngleProcessor(array=ARRAY, waveform=WAVEFORM, estimator=MlAngleEstimator(ARRAY),
                          resolver=OneSourceResolver(), order=VehicleModelOrder(ARRAY))
    out = proc.process(frame)
    assert out.splits_merged == 0 and out.reports[0].angles[0].variance_rad2 == 1e-4
    with pytest.raises(ValueError, match="a model order"):
        AngleProcessor(array=ARRAY, waveform=WAVEFORM, estimator=MlAngleEstimator(ARRAY),
                       order=VehicleModelOrder(ARRAY))
