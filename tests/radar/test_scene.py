"""Scene model: scatterer geometry, radar equation, occlusion, Swerling, validation.

The physical vehicle model's statistics are tested in test_vehicle_model.py."""

import math

import numpy as np
import pytest
from radar_helpers import POINT_RADAR, car_at, point_scene, with_

from radar.config import (
    BOLTZMANN_J_PER_K,
    SPEED_OF_LIGHT_MPS,
    FmcwWaveform,
    LinkBudget,
    RadarConfig,
)
from radar.errors import ConfigError
from radar.scene import (
    CENTRES,
    apparent_rcs_dbsm,
    build_scene,
    cell_snr,
    per_sample_snr,
    reference_snr_db,
)
from radar.types import ObjectState

CFG = POINT_RADAR  # point-target physics (radar_helpers.point_scene)
EXTENDED = RadarConfig()  # the default: the physical extended vehicle


def obj(x, y, heading=0.0, vx=0.0, vy=0.0, oid=1, **kw):
    return ObjectState(object_id=oid, x_m=x, y_m=y, vx_mps=vx, vy_mps=vy, heading_rad=heading,
                       **kw)


def test_reference_snr_from_first_principles():
    # 10 dBsm at 100 m, every factor of the radar equation written out again here
    lam = SPEED_OF_LIGHT_MPS / 76.5e9
    pt, g, sigma, r = 0.01, 10 ** 4.0, 10.0, 100.0
    noise = BOLTZMANN_J_PER_K * 290.0 * 10 ** 1.2 * (256 / 19e-6)
    snr1 = pt * g * lam**2 * sigma / ((4 * math.pi) ** 3 * r**4 * noise * 10 ** 0.5)
    expected = 10 * math.log10(snr1 * 256 * 128 * (2 / 3) ** 2)  # periodic Hann: eta = 2/3
    assert reference_snr_db() == pytest.approx(expected, abs=1e-9)
    assert reference_snr_db() == pytest.approx(26.2, abs=0.05)


@pytest.mark.parametrize(("r1", "r2", "s1", "s2", "delta_db"),
                         [(50, 100, 10, 10, 40 * math.log10(2)), (100, 1000, 0, 0, 40.0),
                          (80, 80, 10, 20, -10.0)])
def test_radar_equation_scales_with_r4_and_rcs(r1, r2, s1, s2, delta_db):
    a = per_sample_snr(r1, s1, CFG.link, CFG.waveform)
    b = per_sample_snr(r2, s2, CFG.link, CFG.waveform)
    assert 10 * math.log10(a / b) == pytest.approx(delta_db, abs=1e-9)


@pytest.mark.parametrize(("window", "eta_db"), [("hann", -1.761), ("hamming", -1.344),
                                                ("rect", 0.0)])
def test_cell_snr_includes_integration_and_window_gains(window, eta_db):
    cfg = with_(CFG, window=window)
    gain_db = 10 * math.log10(cell_snr(100, 10, cfg) / per_sample_snr(100, 10, cfg.link,
                                                                       cfg.waveform))
    assert gain_db == pytest.approx(10 * math.log10(256 * 128) + 2 * eta_db, abs=2e-3)


def test_link_budget_fields_move_the_reference():
    louder = with_(CFG, link=LinkBudget(tx_power_dbm=13.0))
    assert reference_snr_db(louder) - reference_snr_db(CFG) == pytest.approx(3.0)


@pytest.mark.parametrize(("state", "expected_xy"), [
    (obj(50.0, 0.0), (47.5, 0.0)),  # ahead: rear face
    (obj(50.0, 3.5), (47.5, 3.5)),  # next lane: rear face still the widest seen
    (obj(50.0, 0.0, heading=math.pi), (47.5, 0.0)),  # oncoming: its front face
    (obj(1.0, 6.0), (1.0, 5.0)),  # abreast on the left: right side
    (obj(1.0, -6.0), (1.0, -5.0)),  # abreast on the right: left side
    (obj(50.0, 0.0, heading=math.pi / 2), (49.0, 0.0)),  # crossing: its side
])
def test_face_model_picks_the_widest_visible_face(state, expected_xy):
    scene = build_scene([state], CFG)
    assert scene.n_scatterers == 1
    assert (scene.x_m[0], scene.y_m[0]) == pytest.approx(expected_xy)
    assert scene.power_weight[0] == 1.0


def test_extended_model_centres_on_the_outline():
    # a car ahead in the next lane (aspect 4 deg from behind, radar on its right): the rear
    # centre and both rear corners, plus the right-hand wheel houses and corner seen along the
    # right side; every point lies on the box outline within the half-wavelength phase offsets
    scene = build_scene([obj(50.0, 3.5)], EXTENDED)
    names = CENTRES["car"].names
    # geometry only: positions before the radial phase offset (at most lambda/2 = 2 mm)
    expected = {"rear_centre": (47.5, 3.5), "rear_corner_left": (47.5, 4.5),
                "rear_corner_right": (47.5, 2.5), "wheel_rear_right": (48.5, 2.5),
                "wheel_front_right": (51.5, 2.5), "front_corner_right": (52.5, 2.5)}
    got = np.stack([scene.x_m, scene.y_m], axis=1)
    assert scene.n_scatterers == len(expected)
    lam = CFG.waveform.wavelength_m
    for (x, y), name in zip(got, [n for n in names if n in expected], strict=True):
        assert math.dist((x, y), expected[name]) < 0.5 * lam + 1e-12
    # mean RCS shares: the rear centre and corners carry almost all of it at this aspect
    assert scene.power_weight[:3].sum() / scene.power_weight.sum() > 0.8


def test_extended_power_weights_are_the_mean_rcs_pattern():
    from radar.scene import mean_rcs_pattern
    # 4 km (a 10x coarser range bin keeps it unambiguous): every centre within 0.04 deg of
    # the far-field direction of mean_rcs_pattern
    far = with_(EXTENDED, waveform=FmcwWaveform(bandwidth_hz=8.4e6))
    for heading_deg in (0.0, 20.0, 50.0, 120.0):
        scene = build_scene([obj(4000.0, 0.0, heading=math.radians(heading_deg))], far)
        aspect = math.radians(heading_deg)  # radar behind-right of a car turned left
        assert scene.power_weight.sum() == pytest.approx(
            float(mean_rcs_pattern("car", aspect)), rel=1e-3)


def test_polar_kinematics_of_a_scatterer():
    scene = build_scene([obj(42.5, 10.0, vx=-5.0, vy=1.5)], CFG)
    x, y = 40.0, 10.0
    assert scene.range_m[0] == pytest.approx(math.hypot(x, y))
    assert scene.azimuth_rad[0] == pytest.approx(math.atan2(y, x))
    assert scene.range_rate_mps[0] == pytest.approx((x * -5.0 + y * 1.5) / math.hypot(x, y))


@pytest.mark.parametrize(("others", "n_occ"), [
    ([], 0),
    ([obj(40.0, 0.0, oid=2)], 1),  # a car in between
    ([obj(40.0, 0.0, oid=2), obj(60.0, 0.1, oid=3)], 2),  # two cars in between
    ([obj(40.0, 3.5, oid=2)], 0),  # in the next lane: clear line of sight
    ([obj(40.0, 0.0, heading=math.pi / 2, oid=2, width_m=0.2, length_m=0.2)], 1),
    ([obj(120.0, 0.0, oid=2)], 0),  # behind the target
])
def test_occlusion_counts_and_loss(others, n_occ):
    target = obj(80.0, 0.0, oid=1)
    scene = build_scene([target, *others], CFG)
    i = int(np.flatnonzero(scene.object_ids[scene.owner] == 1)[0])
    assert scene.n_occluders[i] == n_occ
    alone = build_scene([target], CFG).snr_per_sample[0]
    loss_db = 10 * math.log10(alone / scene.snr_per_sample[i])
    assert loss_db == pytest.approx(15.0 * n_occ)


def test_touching_a_box_edge_is_not_occlusion():
    # line of sight to (80, 0) runs along y = 0; a box whose edge lies on y = 0
    scene = build_scene([obj(82.5, 0.0, oid=1), obj(40.0, 1.0, oid=2, width_m=2.0)], CFG)
    assert scene.n_occluders[0] == 0


def test_occlusion_loss_is_configurable():
    cfg = with_(CFG, scene=point_scene(occlusion_loss_db=6.0))
    a = build_scene([obj(80.0, 0.0), obj(40.0, 0.0, oid=2)], cfg)
    b = build_scene([obj(80.0, 0.0)], cfg)
    assert 10 * math.log10(b.snr_per_sample[0] / a.snr_per_sample[0]) == pytest.approx(6.0)


def test_scatterers_behind_the_radar_or_too_close_are_dropped():
    scene = build_scene([obj(-30.0, 0.0, oid=1), obj(2.8, 0.0, oid=2), obj(20.0, 0.0, oid=3)],
                        with_(CFG, scene=point_scene(min_range_m=0.5)))
    assert scene.n_objects == 3
    assert set(scene.object_ids[scene.owner]) == {3}  # rear face of 2 is at 0.3 m
    assert scene.n_scatterers == 1


def test_scatterers_beyond_the_unambiguous_range_are_filtered():
    far = CFG.waveform.unambiguous_range_m
    scene = build_scene([obj(far - 1.0, 0.0, oid=1), obj(far + 3.5, 0.0, oid=2)], CFG)
    assert scene.object_ids[scene.owner].tolist() == [1]


def test_rcs_default_and_override():
    a = build_scene([obj(50.0, 0.0)], CFG)
    b = build_scene([obj(50.0, 0.0, rcs_dbsm=20.0)], CFG)
    assert 10 * math.log10(b.snr_per_sample[0] / a.snr_per_sample[0]) == pytest.approx(10.0)


def test_swerling1_is_exponential_per_object_and_frame():
    cfg = with_(CFG, scene=point_scene(swerling="swerling1"))
    objects = [car_at(60.0, 0.0, object_id=1), car_at(60.0, 10.0, object_id=2)]
    mean = build_scene(objects, cfg).snr_per_sample  # no rng: mean RCS
    rng = np.random.default_rng(3)
    ratios = np.array([build_scene(objects, cfg, rng=rng).snr_per_sample / mean
                       for _ in range(1000)])
    # exponential with mean 1: mean 1, variance 1, objects independent
    assert ratios.mean(axis=0) == pytest.approx([1.0, 1.0], abs=0.13)  # 4 sigma
    assert ratios.var(axis=0) == pytest.approx([1.0, 1.0], abs=0.36)
    assert abs(np.corrcoef(ratios.T)[0, 1]) < 0.13
    again = build_scene(objects, cfg, rng=np.random.default_rng(3)).snr_per_sample
    assert again == pytest.approx(ratios[0] * mean)


def test_scene_arrays_are_read_only():
    scene = build_scene([obj(50.0, 0.0)], CFG)
    with pytest.raises(ValueError):
        scene.range_m[0] = 1.0


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"length_m": 0.0}, "the 'length_m' parameter of ObjectState (object_id=1) must be a finite "
                        "float > 0; got 0.0"),
    ({"x_m": math.nan}, "the 'x_m' parameter of ObjectState (object_id=1) must be a finite "
                        "float; got nan"),
    ({"rcs_dbsm": math.inf}, "the 'rcs_dbsm' parameter of ObjectState (object_id=1) must be "
                             "None or a finite float; got inf"),
    ({"vehicle_class": "bus"}, "the 'vehicle_class' parameter of ObjectState (object_id=1) "
                               "must be one of 'car', 'truck'; got 'bus'"),
])
def test_bad_object_states_name_the_field(kwargs, message):
    base = {"object_id": 1, "x_m": 50.0, "y_m": 0.0, "vx_mps": 0.0, "vy_mps": 0.0}
    with pytest.raises(ConfigError) as err:
        build_scene([ObjectState(**{**base, **kwargs})], CFG)
    assert str(err.value) == message


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"scatterers": "dense"}, "the 'scatterers' parameter of SceneModel must be one of 'face', "
                              "'extended'; got 'dense'"),
    ({"swerling": "swerling3"}, "the 'swerling' parameter of SceneModel must be one of 'none', "
                                "'swerling1'; got 'swerling3'"),
    ({"scatterers": "extended", "swerling": "swerling1"},
     "the 'swerling' parameter of SceneModel must be 'none' with scatterers='extended' (its "
     "fluctuation is physical); got 'swerling1'"),
    ({"body_motion_rms_mm": -0.1}, "the 'body_motion_rms_mm' parameter of SceneModel must be a "
                                   "finite float in [0.0, 50.0]; got -0.1"),
    ({"rcs_truck_dbsm": math.nan}, "the 'rcs_truck_dbsm' parameter of SceneModel must be a "
                                   "finite float in [-30.0, 60.0]; got nan"),
    ({"occlusion_loss_db": -1.0}, "the 'occlusion_loss_db' parameter of SceneModel must be a "
                                  "finite float in [0.0, 200.0]; got -1.0"),
])
def test_scene_model_errors(kwargs, message):
    with pytest.raises(ConfigError) as err:
        point_scene(**kwargs)
    assert str(err.value) == message


@pytest.mark.parametrize(("azimuth_deg", "expected_db"), [
    (0.0, 0.0),
    (19.0, -2 * 3.0 * (19.0 / 24.0) ** 8),  # FOV edge: under 1 dB two way
    (24.0, -6.0),  # the one-way 3 dB point
    (60.0, -60.0),  # beside the ego: the two-way sidelobe floor
])
def test_antenna_pattern_two_way_gain(azimuth_deg, expected_db):
    from radar.config import antenna_power_gain
    got = antenna_power_gain(np.radians(azimuth_deg), point_scene())
    assert 10 * np.log10(got) == pytest.approx(expected_db, abs=1e-9)
    assert antenna_power_gain(np.radians(azimuth_deg), point_scene(beam_3db_deg=0.0)) == 1.0


def test_car_beside_the_ego_is_attenuated_by_the_pattern():
    from radar.scene import build_scene
    from radar.types import ObjectState
    beside = [ObjectState(object_id=1, x_m=4.0, y_m=4.0, vx_mps=0.0, vy_mps=0.0)]
    with_pattern = build_scene(beside, POINT_RADAR)
    flat = build_scene(beside, RadarConfig(scene=point_scene(beam_3db_deg=0.0)))
    ratio_db = 10 * np.log10(with_pattern.snr_per_sample / flat.snr_per_sample)
    az = np.degrees(with_pattern.azimuth_rad)
    expected = 2 * np.maximum(-3.0 * (np.abs(az) / 24.0) ** 8, -30.0)
    np.testing.assert_allclose(ratio_db, expected, atol=1e-9)
    assert np.all(ratio_db < -20.0)


@pytest.mark.parametrize("seed", range(4))
def test_compiled_occlusion_counts_equal_the_numpy_slab_test(seed):
    """Random boxes around the radar (some containing it, some axis-aligned, so that the
    segment runs parallel to a slab: d == 0), scatterers on them, and points touching edges."""
    from radar.scene import occluder_counts
    rng = np.random.default_rng(seed)
    o = 40
    x = rng.uniform(-20, 60, o)
    y = rng.uniform(-12, 12, o)
    heading = np.where(rng.random(o) < 0.3, 0.0, rng.normal(0, 0.4, o))
    length = rng.uniform(3, 12, o)
    width = rng.uniform(1.6, 2.6, o)
    x[0], y[0] = 0.5, 0.2  # the radar inside box 0
    owner = np.r_[rng.integers(0, o, 200), -np.ones(20, dtype=np.int64)]
    sx = x[np.maximum(owner, 0)] + rng.normal(0, 3, owner.size)
    sy = y[np.maximum(owner, 0)] + rng.normal(0, 1, owner.size)
    sy[:10] = y[1] + width[1] / 2  # along box 1's edge line
    heading[1] = 0.0
    args = (sx, sy, owner, x, y, heading, length, width)
    counts = occluder_counts(*args)
    np.testing.assert_array_equal(counts, occluder_counts(*args, compiled=False))
    assert counts.max() >= 2 and np.unique(counts).size >= 3  # a test that can see errors


def test_the_one_pass_validation_gives_the_field_by_field_arrays():
    """Plain-float objects take the one-pass path, the same objects with numpy scalars the
    field-by-field one: the same arrays; a non-finite value still raises the named error."""
    from radar.scene import _object_arrays, _plain_rows
    objs = [ObjectState(object_id=i, x_m=10.0 + 7 * i, y_m=0.5 * i, vx_mps=-3.0, vy_mps=0.1,
                        heading_rad=0.02 * i, vehicle_class=("car", "truck")[i % 2],
                        rcs_dbsm=None if i % 3 else 7.5) for i in range(6)]
    slow = [ObjectState(object_id=o.object_id, x_m=np.float64(o.x_m), y_m=o.y_m,
                        vx_mps=o.vx_mps, vy_mps=o.vy_mps, heading_rad=o.heading_rad,
                        vehicle_class=o.vehicle_class, rcs_dbsm=o.rcs_dbsm) for o in objs]
    model = CFG.scene
    assert _plain_rows(objs, model) is not None and _plain_rows(slow, model) is None
    a, b = _object_arrays(objs, model), _object_arrays(slow, model)
    assert a.keys() == b.keys()
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])
    bad = [*objs[:2], ObjectState(object_id=9, x_m=math.inf, y_m=0.0, vx_mps=0.0, vy_mps=0.0)]
    with pytest.raises(ConfigError, match="'x_m' parameter of ObjectState"):
        _object_arrays(bad, model)


@pytest.mark.parametrize("range_m", [5.0, 40.0, 150.0])
@pytest.mark.parametrize("rcs_dbsm", [-10.0, 1.0, 12.5])
def test_apparent_rcs_inverts_the_cell_snr(range_m, rcs_dbsm):
    """Closed form against the direct computation: the SNR that cell_snr predicts for a
    scatterer of RCS sigma gives back sigma."""
    snr_db = 10.0 * math.log10(float(cell_snr(range_m, rcs_dbsm, EXTENDED)))
    assert float(apparent_rcs_dbsm(range_m, snr_db, EXTENDED)) == pytest.approx(rcs_dbsm,
                                                                               abs=1e-9)


@pytest.mark.parametrize("range_m", [30.0, 80.0])
def test_a_point_target_comes_out_at_its_rcs(range_m):
    """End to end: a steady 10 dBsm point on boresight at 40 positions across a fraction of a
    range and a Doppler bin, 40 noise draws: the detections' mean apparent RCS is the true
    RCS less the straddle loss averaged over those positions (under 1.5 dB for two Hann
    windows, whose worst case is 1.42 dB each), within the SNR estimate's noise (0.5 dB).
    Measured: 9.80 dBsm at 30 m and at 80 m."""
    from radar.sensor import RadarSensor

    sensor = RadarSensor(CFG)
    rng = np.random.default_rng(5)
    values = []
    for k in range(40):
        frame = sensor.observe([car_at(range_m + 0.013 * k, 0.0, -3.0 - 0.011 * k,
                                       rcs_dbsm=10.0)],
                               time_s=0.0, rng=rng)
        det = min(frame.detections, key=lambda d: abs(d.range_m - range_m))
        values.append(float(apparent_rcs_dbsm(det.range_m, det.snr_db, CFG)))
    mean = float(np.mean(values))
    assert 10.0 - 1.5 <= mean <= 10.0 + 0.5
