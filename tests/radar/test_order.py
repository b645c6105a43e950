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
    cross_range_separation_m,
    outline_cross_extent_m,
    weaker_share,
)
from radar.pipeline import AngleProcessor
from radar.resolve import AngleHypothesis, Resolution, TwoSourceResolver
from radar.types import Detection, DetectionTruth, RadarFrame
from tracker.config import DEFAULT_CLUSTER_MAX_LENGTH_M, DEFAULT_CLUSTER_MAX_WIDTH_M

ARRAY = UniformLinearArray()
WAVEFORM = FmcwWaveform()
RANGE_M = 40.0  # [m]


def hyp(y_m: float, power: float, range_m: float = RANGE_M) -> AngleHypothesis:
    """A source ``y_m`` across the boresight at ``range_m`` with fitted power ``power``."""
    return AngleHypothesis(math.asin(y_m / range_m), 1e-6, complex(math.sqrt(power)))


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


def test_cross_range_separation_is_the_lateral_offset_difference():
    a, b = math.asin(1.5 / RANGE_M), math.asin(-2.5 / RANGE_M)
    assert cross_range_separation_m(RANGE_M, a, b) == pytest.approx(4.0, rel=1e-12)
    assert weaker_share(hyp(0, 3.0), hyp(1, 1.0)) == pytest.approx(0.25)
    assert weaker_share(hyp(0, 0.0), hyp(1, 0.0)) == 0.0


@pytest.mark.parametrize(("y1", "y2", "p2", "two"), [
    (-2.0, 2.0, 1.0, True),  # two cars a lane apart, equal power
    (-2.0, 2.0, 0.03, True),  # a lane apart, the weaker with 3 % of the power
    (-2.0, 2.0, 0.01, False),  # a lane apart but the second source has 1 %: one vehicle
    (-1.0, 1.0, 1.0, False),  # 2 m apart: the two rear corners of one car
    (-1.2, 1.2, 1.0, True),  # 2.4 m apart, wider than the 2.2 m outline seen from behind
])
def test_the_rule(y1, y2, p2, two):
    order = VehicleModelOrder()
    assert order.two_vehicles((hyp(y1, 1.0), hyp(y2, p2)), RANGE_M) is two


def test_anything_but_two_finite_hypotheses_is_not_two_vehicles():
    order = VehicleModelOrder()
    assert not order.two_vehicles((hyp(0, 1.0),), RANGE_M)
    assert not order.two_vehicles((hyp(-2, 1.0), hyp(2, 1.0)), math.nan)
    assert not order.two_vehicles((AngleHypothesis(math.nan, 1.0, 1j), hyp(2, 1.0)), RANGE_M)


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"max_width_m": 0.0},
     "the 'max_width_m' parameter of VehicleOrderConfig must be a finite float > 0.0; got 0.0"),
    ({"max_length_m": math.inf},
     "the 'max_length_m' parameter of VehicleOrderConfig must be a finite float > 0.0; got inf"),
    ({"min_weaker_share": 0.5},
     "the 'min_weaker_share' parameter of VehicleOrderConfig must be a finite float in "
     "[0.0, 0.5); got 0.5"),
])
def test_config_errors_are_one_line(kwargs, message):
    with pytest.raises(ConfigError) as info:
        VehicleOrderConfig(**kwargs)
    assert str(info.value) == message


def test_model_order_takes_only_its_config():
    with pytest.raises(ConfigError, match="must be a VehicleOrderConfig; got 3"):
        VehicleModelOrder(3)


# --- in the angle chain ------------------------------------------------------------------


def snapshot_of(points: list[tuple[float, complex]], rng: np.random.Generator) -> np.ndarray:
    """Sum of sources (y [m] across at RANGE_M, complex amplitude) plus unit complex noise."""
    r = sum(a * ARRAY.steering(math.asin(y / RANGE_M)) for y, a in points)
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
    vehicle = chain(VehicleModelOrder()).process(frame)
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


def test_two_cars_in_the_lanes_either_side_stay_split():
    """The twin-adjacent geometry: cars 4 m either side at 40 m (0.4 beamwidth apart), both
    resolved to their places and kept as two."""
    rng = np.random.default_rng(4)
    pair = [(-4.0, 80 + 0j), (4.0, 0 + 70j)]
    frame = frame_of([snapshot_of(pair, rng) for _ in range(20)])
    out = chain(VehicleModelOrder()).process(frame)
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
                          resolver=OneSourceResolver(), order=VehicleModelOrder())
    out = proc.process(frame)
    assert out.splits_merged == 0 and out.reports[0].angles[0].variance_rad2 == 1e-4
    with pytest.raises(ValueError, match="a model order"):
        AngleProcessor(array=ARRAY, waveform=WAVEFORM, estimator=MlAngleEstimator(ARRAY),
                       order=VehicleModelOrder())
