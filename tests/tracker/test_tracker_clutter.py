"""Stationary road-side clutter: weak returns at a stationary point's range rate never become
tracks; stopped vehicles, moving targets and measurements without an RCS are tracked as
before (TrackerConfig.stationary_clutter_max_rcs_dbsm, TrackerLoad.stationary_clutter)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tracker import EgoMotion, Measurement, MultiTargetTracker, TrackerConfig
from tracker.config import DEFAULT_STATIONARY_CLUTTER_MAX_RCS_DBSM, MERGED_ANGLE_SPEED_FRACTION

DT_S = 0.05  # [s] 20 Hz frames
EGO_SPEED_MPS = 25.0  # [m/s]
COV = np.diag([0.1**2, math.radians(0.5) ** 2, 0.1**2])
WEAK_DBSM = DEFAULT_STATIONARY_CLUTTER_MAX_RCS_DBSM - 6.0  # a guardrail post
STRONG_DBSM = DEFAULT_STATIONARY_CLUTTER_MAX_RCS_DBSM + 8.0  # a stopped car's rear


def _post_line(t_s: float, rcs_dbsm: float | None) -> list[Measurement]:
    """Posts every 4 m along a rail 4 m to the left, 20-80 m ahead at t = 0, as the ego
    drives towards them: each at a stationary point's range rate -u cos(az)."""
    out = []
    for x0 in np.arange(20.0, 84.0, 4.0):
        x, y = x0 - EGO_SPEED_MPS * t_s, 4.0
        if x < 5.0:
            continue
        r, az = math.hypot(x, y), math.atan2(y, x)
        out.append(Measurement(range_m=r, azimuth_rad=az,
                               range_rate_mps=-EGO_SPEED_MPS * math.cos(az), covariance=COV,
                               time_s=t_s, rcs_dbsm=rcs_dbsm))
    return out


def _run(frames: list[list[Measurement]], config: TrackerConfig, speed: float = EGO_SPEED_MPS):
    trk = MultiTargetTracker(config)
    results = [trk.step(ms, i * DT_S, EgoMotion(speed_mps=speed)) for i, ms in enumerate(frames)]
    return trk, results


@pytest.mark.parametrize("threshold,expect_tracks", [
    (DEFAULT_STATIONARY_CLUTTER_MAX_RCS_DBSM, False),
    (None, True),  # the rule off: the posts become tracks, as before the rule
])
def test_weak_stationary_posts_never_become_tracks(threshold, expect_tracks):
    frames = [_post_line(i * DT_S, WEAK_DBSM) for i in range(20)]
    _, results = _run(frames, TrackerConfig(stationary_clutter_max_rcs_dbsm=threshold))
    confirmed = sum(1 for tk in results[-1].tracks if tk.is_confirmed)
    kept_out = sum(r.load.stationary_clutter for r in results)
    if expect_tracks:
        assert confirmed >= 4 and kept_out == 0  # posts one car length apart cluster
    else:
        assert confirmed == 0 and not results[-1].tracks
        assert kept_out == sum(len(f) for f in frames)
        assert all(r.load.n_measurements == 0 for r in results)


def test_a_stopped_car_is_tracked_and_its_weak_scatterers_are_kept_out():
    """A stopped car 60 m ahead: a strong rear return and a weak wheel-house return at the
    same stationary range rate. The car gets one confirmed track; the weak return alone is
    kept out (one per frame)."""
    frames = []
    for i in range(12):
        t = i * DT_S
        x = 60.0 - EGO_SPEED_MPS * t
        rr = -EGO_SPEED_MPS
        frames.append([
            Measurement(range_m=x, azimuth_rad=0.0, range_rate_mps=rr, covariance=COV,
                        time_s=t, rcs_dbsm=STRONG_DBSM),
            Measurement(range_m=x + 1.0, azimuth_rad=0.015, range_rate_mps=rr,
                        covariance=COV, time_s=t, rcs_dbsm=WEAK_DBSM),
        ])
    _, results = _run(frames, TrackerConfig())
    confirmed = [tk for tk in results[-1].tracks if tk.is_confirmed]
    assert len(confirmed) == 1
    assert abs(confirmed[0].state[2]) < 1.0  # over-ground speed ~ 0: a stopped object
    assert [r.load.stationary_clutter for r in results] == [1] * 12


@pytest.mark.parametrize("relative_speed_mps", [-3.0, 3.0, 12.0])
def test_weak_moving_targets_are_not_clutter(relative_speed_mps):
    """A weak return that moves over ground (range rate away from -u cos az by more than the
    tolerance) is tracked whatever its RCS."""
    frames = []
    for i in range(10):
        t = i * DT_S
        x = 50.0 + relative_speed_mps * t
        frames.append([Measurement(range_m=x, azimuth_rad=0.0, range_rate_mps=relative_speed_mps,
                                   covariance=COV, time_s=t, rcs_dbsm=WEAK_DBSM)])
    _, results = _run(frames, TrackerConfig())
    assert sum(r.load.stationary_clutter for r in results) == 0
    assert sum(1 for tk in results[-1].tracks if tk.is_confirmed) == 1


@pytest.mark.parametrize("error_fraction,is_clutter", [
    (0.0, True),
    (0.9 * MERGED_ANGLE_SPEED_FRACTION, True),  # the rails' merged angle (config comment)
    (1.1 * MERGED_ANGLE_SPEED_FRACTION, False),
    (-1.1 * MERGED_ANGLE_SPEED_FRACTION, False),
])
def test_stationary_tolerance_is_the_merged_angle_bound_at_speed(error_fraction, is_clutter):
    rr = -EGO_SPEED_MPS * math.cos(0.1) + error_fraction * EGO_SPEED_MPS
    m = Measurement(range_m=40.0, azimuth_rad=0.1, range_rate_mps=rr, covariance=COV,
                    time_s=0.0, rcs_dbsm=WEAK_DBSM)
    res = MultiTargetTracker().step([m], 0.0, EgoMotion(speed_mps=EGO_SPEED_MPS))
    assert res.load.stationary_clutter == int(is_clutter)


@pytest.mark.parametrize("speed_mps", [EGO_SPEED_MPS, -EGO_SPEED_MPS])
def test_the_tolerance_and_the_threshold_are_inclusive_and_exclusive(speed_mps):
    """At the tolerance exactly the return is stationary (|residual| <= tolerance); at the
    threshold exactly it is not weak (RCS < threshold). Reversing: the tolerance uses |u|."""
    config = TrackerConfig()
    tolerance = MERGED_ANGLE_SPEED_FRACTION * abs(speed_mps)
    rr = -speed_mps + tolerance  # azimuth 0: the residual rr + u cos 0 is the tolerance
    assert rr + speed_mps == tolerance  # exactly, in floating point
    frame = [Measurement(range_m=40.0, azimuth_rad=0.0, range_rate_mps=rr, covariance=COV,
                         time_s=0.0, rcs_dbsm=rcs)
             for rcs in (config.stationary_clutter_max_rcs_dbsm - 1e-9,
                         config.stationary_clutter_max_rcs_dbsm)]
    res = MultiTargetTracker(config).step(frame, 0.0, EgoMotion(speed_mps=speed_mps))
    assert res.load.stationary_clutter == 1


def test_at_a_standstill_the_fixed_tolerance_applies():
    config = TrackerConfig()
    m = [Measurement(range_m=20.0, azimuth_rad=0.0, range_rate_mps=rr, covariance=COV,
                     time_s=0.0, rcs_dbsm=WEAK_DBSM)
         for rr in (0.9 * config.stationary_range_rate_tol_mps,
                    1.1 * config.stationary_range_rate_tol_mps)]
    res = MultiTargetTracker(config).step(m, 0.0, EgoMotion(speed_mps=0.0))
    assert res.load.stationary_clutter == 1


def test_measurements_without_rcs_or_azimuth_are_never_clutter():
    frames = [_post_line(i * DT_S, None) for i in range(6)]
    no_angle = Measurement(range_m=30.0, azimuth_rad=None, range_rate_mps=-EGO_SPEED_MPS,
                           covariance=np.diag([0.01, 0.01]), time_s=0.0, rcs_dbsm=WEAK_DBSM)
    frames[0] = [*frames[0], no_angle]
    _, results = _run(frames, TrackerConfig())
    assert sum(r.load.stationary_clutter for r in results) == 0
    assert results[0].load.n_measurements == len(frames[0])


def test_indices_refer_to_the_callers_list_when_clutter_is_removed():
    """Births and assignments name the caller's measurement index, not the index among the
    measurements left after the clutter: two cars listed far one first, between posts (the
    canonical order sorts them by range, so a mapping that forgets it is caught)."""
    frames = []
    for i in range(5):
        t = i * DT_S
        near, far = (Measurement(range_m=r + 2.0 * t, azimuth_rad=az, range_rate_mps=2.0,
                                 covariance=COV, time_s=t, rcs_dbsm=STRONG_DBSM)
                     for r, az in ((30.0, -0.05), (50.0, 0.08)))
        posts = _post_line(t, WEAK_DBSM)
        frames.append([posts[0], far, *posts[1:3], near, *posts[3:]])
    _, results = _run(frames, TrackerConfig())
    far_index, near_index = 1, 4
    born = dict(results[0].births)  # track id -> caller index
    assert sorted(born.values()) == [far_index, near_index]
    near_id = next(tid for tid, m in born.items() if m == near_index)
    far_id = next(tid for tid, m in born.items() if m == far_index)
    for r in results[1:]:
        assert sorted(r.assignments) == sorted([(near_id, near_index), (far_id, far_index)])
    tracks = {tk.id: tk for tk in results[-1].tracks}
    assert tracks[near_id].state[0] < 35.0 < tracks[far_id].state[0]


def test_preview_assignments_leave_the_clutter_out_too():
    """The verdict memory asks preview_assignments which track a detection would join: a weak
    stationary return next to a stopped car's track is not previewed to it."""
    trk = MultiTargetTracker()
    for i in range(4):  # a stopped car 40 m ahead, confirmed
        t = i * DT_S
        trk.step([Measurement(range_m=40.0 - EGO_SPEED_MPS * t, azimuth_rad=0.0,
                              range_rate_mps=-EGO_SPEED_MPS, covariance=COV, time_s=t,
                              rcs_dbsm=STRONG_DBSM)], t, EgoMotion(speed_mps=EGO_SPEED_MPS))
    t = 4 * DT_S
    x = 40.0 - EGO_SPEED_MPS * t
    frame = [Measurement(range_m=x, azimuth_rad=0.0, range_rate_mps=-EGO_SPEED_MPS,
                         covariance=COV, time_s=t, rcs_dbsm=rcs)
             for rcs in (WEAK_DBSM, STRONG_DBSM)]
    preview = trk.preview_assignments(frame, t, EgoMotion(speed_mps=EGO_SPEED_MPS))
    assert [m for _, m in preview] == [1]


def test_without_clutter_the_rule_changes_nothing():
    """A frame sequence with no stationary weak return: the same tracks bit for bit with
    the rule on and off."""
    frames = []
    for i in range(15):
        t = i * DT_S
        frames.append([Measurement(range_m=40.0 - 3.0 * t, azimuth_rad=0.02 * k,
                                   range_rate_mps=-3.0, covariance=COV, time_s=t,
                                   rcs_dbsm=WEAK_DBSM + 3.0 * k) for k in range(3)])
    _, on = _run(frames, TrackerConfig())
    _, off = _run(frames, TrackerConfig(stationary_clutter_max_rcs_dbsm=None))
    for a, b in zip(on, off, strict=True):
        assert [t.id for t in a.tracks] == [t.id for t in b.tracks]
        for ta, tb in zip(a.tracks, b.tracks, strict=True):
            assert np.array_equal(ta.state, tb.state) and np.array_equal(ta.covariance,
                                                                         tb.covariance)
