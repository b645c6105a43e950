"""Bad input is rejected with exact messages; configs validate every field."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from tracker import (
    ConfigError,
    EgoMotion,
    Measurement,
    MultiTargetTracker,
    Track,
    TrackerConfig,
    TrackStatus,
)
from tracker.metrics import MetricsConfig, evaluate_tracks, gospa

GOOD = {"range_m": 30.0, "azimuth_rad": 0.1, "range_rate_mps": -1.0,
        "covariance": np.diag([0.04, 4e-4, 0.01]), "time_s": 0.0}


def _m(**changes) -> Measurement:
    return Measurement(**{**GOOD, **changes})


@pytest.mark.parametrize(
    "changes,message",
    [
        ({"range_m": math.nan}, "measurement 1: 'range_m' must be finite; got nan"),
        ({"range_m": -3.0}, "measurement 1: 'range_m' must be > 0; got -3.0"),
        ({"range_m": 0.0}, "measurement 1: 'range_m' must be > 0; got 0.0"),
        ({"azimuth_rad": math.inf}, "measurement 1: 'azimuth_rad' must be finite; got inf"),
        ({"range_rate_mps": -math.inf},
         "measurement 1: 'range_rate_mps' must be finite; got -inf"),
        ({"time_s": math.nan}, "measurement 1: 'time_s' must be finite; got nan"),
        ({"time_s": 0.5}, "measurement 1: 'time_s' must equal the frame time 0.0; got 0.5"),
        ({"rcs_dbsm": math.nan}, "measurement 1: 'rcs_dbsm' must be finite; got nan"),
        ({"covariance": np.diag([0.04, math.nan, 0.01])},
         "measurement 1: 'covariance' must be finite; got nan at [1, 1]"),
        ({"covariance": np.array([[0.04, 0.0, 0.0], [0.0, 4e-4, 0.0], [0.001, 0.0, 0.01]])},
         "measurement 1: 'covariance' must be symmetric; got C[0, 2] = 0.0 and "
         "C[2, 0] = 0.001"),
        ({"covariance": np.diag([0.04, -4e-4, 0.01])},
         "measurement 1: 'covariance' must be positive definite; got smallest eigenvalue "
         "-0.0004"),
        ({"azimuth_rad": None, "covariance": np.diag([0.04, 0.0])},
         "measurement 1: 'covariance' must be positive definite; got smallest eigenvalue 0.0"),
        ({"azimuth_rad": None, "covariance": np.diag([math.inf, 0.01])},
         "measurement 1: 'covariance' must be finite; got inf at [0, 0]"),
    ],
)
def test_bad_measurement_raises_value_error_naming_the_field(changes, message):
    trk = MultiTargetTracker()
    with pytest.raises(ValueError, match=f"^{re.escape(message)}$"):
        trk.step([_m(), _m(**changes)], 0.0, EgoMotion())
    # the tracker is untouched by a rejected frame: the same time is still accepted
    res = trk.step([_m()], 0.0, EgoMotion())
    assert len(res.tracks) == 1 and res.load.frame_index == 0


@pytest.mark.parametrize(
    "changes,message",
    [
        ({"covariance": np.eye(2)},
         "Measurement: 'covariance' must have shape (3, 3) for [range, azimuth, range_rate] "
         "when azimuth_rad is given; got (2, 2)"),
        ({"azimuth_rad": None},
         "Measurement: 'covariance' must have shape (2, 2) for [range, range_rate] when "
         "azimuth_rad is None; got (3, 3)"),
        # the filterpy pitfall in disguise: a 3-vector is not a covariance
        ({"covariance": np.ones(3)},
         "Measurement: 'covariance' must have shape (3, 3) for [range, azimuth, range_rate] "
         "when azimuth_rad is given; got (3,)"),
    ],
)
def test_measurement_shape_is_checked_on_construction(changes, message):
    with pytest.raises(ValueError, match=f"^{re.escape(message)}$"):
        _m(**changes)


def test_measurement_and_track_are_immutable_values():
    cov = np.diag([0.04, 4e-4, 0.01])
    m = _m(covariance=cov)
    cov[0, 0] = 99.0  # the caller's array is copied
    assert m.covariance[0, 0] == 0.04
    with pytest.raises(ValueError):
        m.covariance[0, 0] = 1.0
    with pytest.raises(AttributeError):
        m.range_m = 1.0  # type: ignore[misc]
    assert m == _m() and hash(m) == hash(_m())
    t = Track(id=1, status=TrackStatus.CONFIRMED, state=np.zeros(4), covariance=np.eye(4),
              age=1, hits=1, misses=0, time_s=0.0)
    with pytest.raises(ValueError):
        t.state[0] = 1.0
    with pytest.raises(ValueError, match=re.escape("Track: 'state' must have shape (4,); "
                                                   "got (4, 1)")):
        Track(id=1, status=TrackStatus.CONFIRMED, state=np.zeros((4, 1)),
              covariance=np.eye(4), age=1, hits=1, misses=0, time_s=0.0)


def test_published_track_arrays_are_read_only():
    res = MultiTargetTracker().step([_m()], 0.0, EgoMotion())
    (t,) = res.tracks
    assert t.state.shape == (4,) and t.covariance.shape == (4, 4)
    with pytest.raises(ValueError):
        t.covariance[0, 0] = 0.0


@pytest.mark.parametrize(
    "call,exc,message",
    [
        (lambda trk: trk.step([], math.nan, EgoMotion()), ValueError,
         "'time_s' must be finite; got nan"),
        (lambda trk: (trk.step([], 1.0, EgoMotion()), trk.step([], 1.0, EgoMotion())),
         ValueError, "'time_s' must be greater than the previous frame time 1.0; got 1.0"),
        (lambda trk: trk.step([], 0.0, None), TypeError,
         "'ego_motion' must be an EgoMotion; got NoneType"),
        (lambda trk: trk.step([{"range_m": 1.0}], 0.0, EgoMotion()), TypeError,
         "measurement 0: expected a Measurement; got dict"),
        (lambda trk: EgoMotion(speed_mps=math.nan), ValueError,
         "EgoMotion: 'speed_mps' must be a finite float; got nan"),
        (lambda trk: EgoMotion(yaw_rate_radps=math.inf), ValueError,
         "EgoMotion: 'yaw_rate_radps' must be a finite float; got inf"),
    ],
)
def test_bad_frame_arguments(call, exc, message):
    with pytest.raises(exc, match=f"^{re.escape(message)}$"):
        call(MultiTargetTracker())


@pytest.mark.parametrize(
    "field,value,message",
    [
        ("gate_probability", 1.5,
         "the 'gate_probability' parameter of TrackerConfig must be a float in (0, 1); got 1.5"),
        ("gate_probability", 0.0,
         "the 'gate_probability' parameter of TrackerConfig must be a float in (0, 1); got 0.0"),
        ("gate_probability", math.nan,
         "the 'gate_probability' parameter of TrackerConfig must be a float in (0, 1); got nan"),
        ("accel_psd_m2ps3", -1.0,
         "the 'accel_psd_m2ps3' parameter of TrackerConfig must be a float > 0; got -1.0"),
        ("accel_psd_m2ps3", "2",
         "the 'accel_psd_m2ps3' parameter of TrackerConfig must be a float > 0; got '2'"),
        ("confirm_window", 0,
         "the 'confirm_window' parameter of TrackerConfig must be an int >= 1; got 0"),
        ("confirm_window", 4.0,
         "the 'confirm_window' parameter of TrackerConfig must be an int >= 1; got 4.0"),
        ("confirm_hits", 5,
         "the 'confirm_hits' parameter of TrackerConfig must be an int in "
         "[1, confirm_window=4]; got 5"),
        ("confirm_hits", True,
         "the 'confirm_hits' parameter of TrackerConfig must be an int in "
         "[1, confirm_window=4]; got True"),
        ("delete_misses", 0,
         "the 'delete_misses' parameter of TrackerConfig must be an int >= 1; got 0"),
        ("max_position_std_m", 0.0,
         "the 'max_position_std_m' parameter of TrackerConfig must be a float > 0; got 0.0"),
        ("init_tangential_velocity_std_mps", math.inf,
         "the 'init_tangential_velocity_std_mps' parameter of TrackerConfig must be a "
         "float > 0; got inf"),
        ("ego_speed_std_mps", -0.1,
         "the 'ego_speed_std_mps' parameter of TrackerConfig must be a float >= 0; got -0.1"),
        ("ego_yaw_rate_std_radps", -0.1,
         "the 'ego_yaw_rate_std_radps' parameter of TrackerConfig must be a float >= 0; "
         "got -0.1"),
        ("stationary_clutter_max_rcs_dbsm", 61.0,
         "the 'stationary_clutter_max_rcs_dbsm' parameter of TrackerConfig must be a float in "
         "[-60, 60] or None; got 61.0"),
        ("stationary_clutter_max_rcs_dbsm", "1",
         "the 'stationary_clutter_max_rcs_dbsm' parameter of TrackerConfig must be a float in "
         "[-60, 60] or None; got '1'"),
        ("stationary_range_rate_tol_mps", -0.5,
         "the 'stationary_range_rate_tol_mps' parameter of TrackerConfig must be a float >= 0; "
         "got -0.5"),
    ],
)
def test_tracker_config_errors(field, value, message):
    with pytest.raises(ConfigError, match=f"^{re.escape(message)}$"):
        TrackerConfig(**{field: value})


def test_config_is_frozen_keyword_only_and_config_error_is_value_error():
    assert issubclass(ConfigError, ValueError)
    cfg = TrackerConfig(gate_probability=0.99)
    with pytest.raises(AttributeError):
        cfg.gate_probability = 0.5  # type: ignore[misc]
    with pytest.raises(TypeError):
        TrackerConfig(2.0)  # type: ignore[misc]
    assert TrackerConfig(confirm_hits=2).confirm_hits == 2


@pytest.mark.parametrize(
    "kwargs,message",
    [
        ({"cutoff_m": 0.0}, "the 'cutoff_m' parameter of MetricsConfig must be a float > 0; "
                            "got 0.0"),
        ({"order_p": 0.5}, "the 'order_p' parameter of MetricsConfig must be a float >= 1; "
                           "got 0.5"),
        ({"false_track_unmatched_fraction": 1.0},
         "the 'false_track_unmatched_fraction' parameter of MetricsConfig must be a float in "
         "[0, 1); got 1.0"),
    ],
)
def test_metrics_config_errors(kwargs, message):
    with pytest.raises(ConfigError, match=f"^{re.escape(message)}$"):
        MetricsConfig(**kwargs)


def test_metrics_input_errors():
    with pytest.raises(ValueError, match=re.escape("truth object 'a': position must be finite; "
                                                   "got (nan, 0.0)")):
        gospa({"a": (math.nan, 0.0)}, {})
    with pytest.raises(ValueError, match=re.escape("'truth_frames' and 'estimate_frames' must "
                                                   "have the same length; got 2 and 1")):
        evaluate_tracks([{}, {}], [{}])


def test_a_bad_measurement_behind_clutter_is_named_by_the_callers_index():
    """Validation comes before the stationary-clutter rule: a bad measurement listed after
    weak stationary returns is named by its index in the caller's list, and a bad covariance
    on a would-be clutter return is not silently dropped."""
    ego = EgoMotion(speed_mps=20.0)
    post = {**GOOD, "azimuth_rad": 0.0, "range_rate_mps": -20.0, "rcs_dbsm": -10.0}
    with pytest.raises(ValueError, match=r"^measurement 2: 'range_rate_mps' must be finite; "
                                         r"got nan$"):
        MultiTargetTracker().step([Measurement(**post), Measurement(**post),
                                   _m(range_rate_mps=math.nan)], 0.0, ego)
    with pytest.raises(ValueError, match=r"^measurement 1: 'covariance' must be positive "
                                         r"definite"):
        MultiTargetTracker().step([Measurement(**post), Measurement(
            **{**post, "covariance": np.diag([0.04, -4e-4, 0.01])})], 0.0, ego)
