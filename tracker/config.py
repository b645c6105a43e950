"""Tracker configuration: one frozen, keyword-only, validated dataclass.

Defaults are for a 77 GHz front radar at 20 Hz on a highway; every default is a named
constant with its unit so that it can be cited.
"""

from __future__ import annotations

from dataclasses import dataclass

from tracker._validate import check_float, check_int
from tracker.errors import config_error

__all__ = [
    "DEFAULT_ACCEL_PSD_M2PS3",
    "DEFAULT_CLUSTER_EXTENDED",
    "DEFAULT_CLUSTER_EXTENT_ACROSS_STD_M",
    "DEFAULT_CLUSTER_EXTENT_ALONG_STD_M",
    "DEFAULT_CLUSTER_GATE_SIGMAS",
    "DEFAULT_CLUSTER_MAX_LENGTH_M",
    "DEFAULT_CLUSTER_MAX_WIDTH_M",
    "DEFAULT_CLUSTER_RANGE_RATE_SPREAD_MPS",
    "DEFAULT_CONFIRM_HITS",
    "DEFAULT_CONFIRM_WINDOW",
    "DEFAULT_DELETE_MISSES",
    "DEFAULT_GATE_PROBABILITY",
    "DEFAULT_INIT_TANGENTIAL_VELOCITY_STD_MPS",
    "DEFAULT_MAX_POSITION_STD_M",
    "DEFAULT_STATIONARY_CLUTTER_MAX_RCS_DBSM",
    "DEFAULT_STATIONARY_RANGE_RATE_TOL_MPS",
    "MERGED_ANGLE_SPEED_FRACTION",
    "TrackerConfig",
]

# Spectral density q of the continuous white-noise acceleration, per axis. sqrt(q * 1 s)
# = 1.4 m/s: the velocity random walk accumulated in one second, enough for the gentle
# accelerations and lane changes of highway traffic; hard braking is outside this
# constant-velocity model's comfort zone (a CA or IMM option would cover it).
DEFAULT_ACCEL_PSD_M2PS3 = 2.0  # m^2/s^3
# Probability that the true measurement falls inside the chi-square gate.
DEFAULT_GATE_PROBABILITY = 0.999
# M-of-N confirmation: M hits within the first N frames of a track (birth frame included).
# At 20 Hz, 3 of 4 confirms a real object after 100 ms at the earliest and tolerates one
# missed detection on the way; a clutter track needs two more gated false alarms.
DEFAULT_CONFIRM_HITS = 3  # hits (M)
DEFAULT_CONFIRM_WINDOW = 4  # frames (N)
# A confirmed track is deleted after this many consecutive missed frames (0.3 s at 20 Hz).
DEFAULT_DELETE_MISSES = 6  # frames
# Any track is deleted when the standard deviation of its position along its worst axis
# (sqrt of the largest eigenvalue of the 2x2 position covariance) exceeds this.
DEFAULT_MAX_POSITION_STD_M = 20.0  # m
# Extended-object partitioning (tracker.partition), on by default: the radar's default
# vehicle model becomes the physical extended one (scene.scatterers = "extended"), which
# gives several detections per car. Measured closed loop (docs/tracker.md; `.venv/bin/python
# benchmarks/extended_tracking.py --workers 2 --rows 1,3,5,7 --twin-seeds 6 --dense-seeds 3`,
# means over seeds 0..n-1, policies off / verify / always), extended model, off -> on:
# dense-highway-v1 (3 seeds x 300 frames) false tracks 32.7 / 48.7 / 67.7 -> 1.0 / 3.0 / 10.7,
# ID switches 55.3 / 82.3 / 99.3 -> 8.7 / 13.7 / 18.3, GOSPA 12.9 / 13.0 / 13.9 -> 11.2 /
# 11.1 / 11.2 m; twin-adjacent-v1 (6 seeds) false tracks 1.0 / 5.2 / 4.8 -> 1.2 / 1.2 / 0.2,
# ID switches 2.0 / 11.8 / 8.2 -> 33.8 / 1.8 / 0.0. The exception is twin-adjacent under
# policy off (no angle gate): ID switches 2.0 -> 33.8 and phantom brakes 0 -> 2.7. Inspected
# frame by frame (docs/tracker.md): the pair shares nearly every cell, its merged ML angle
# jumps by degrees per frame, the extent noise below admits that as one car's spread and
# holds a track on the centroid, in the empty ego lane; the ACC follows it and keeps the pair
# in view for the whole run (600 frames, against 127 with clustering off, where the point
# gate refuses the jumps and hardly any track confirms). Not the partition; the refused
# births are few (9 per run, 2 of them single-car cells).
# On the point model it is never worse: equal on twin-adjacent, dense-highway false tracks
# 2.3 / 1.7 / 5.0 -> 0.7 / 0.3 / 0.0 and ID switches 21.0 / 22.7 / 19.7 -> 7.7 / 6.0 / 6.0.
# cluster_extended=False is the point-target tracker (measurement noise as given).
DEFAULT_CLUSTER_EXTENDED = True
# The outline one cluster may cover: a large passenger car (full-size saloons and SUVs are
# 5.0-5.5 m long and 1.9-2.1 m wide without mirrors). Larger vehicles (vans, trucks) are
# split into several clusters. The along-range extent is measured from the nearest detection
# backwards, the cross-range extent either side of it (the nearest may be a corner).
DEFAULT_CLUSTER_MAX_LENGTH_M = 5.5  # m
DEFAULT_CLUSTER_MAX_WIDTH_M = 2.2  # m
# Spread of radial speed over one rigid vehicle: tangential relative speed times the angle
# it subtends, e.g. 5 m/s x 5 m / 50 m = 0.5 m/s.
DEFAULT_CLUSTER_RANGE_RATE_SPREAD_MPS = 0.5  # m/s
# Measurement-noise allowance on each of the three cluster tests, in standard deviations of
# the difference of two measurements (3 sigma: 99.7 % one-dimensional Gaussian coverage).
DEFAULT_CLUSTER_GATE_SIGMAS = 3.0
# Extent noise of a cluster's measurement (partitioning on): the measured point can lie
# anywhere on the vehicle's outline, so the tracker treats it as a point measurement of the
# vehicle with the extent added to its noise (the measurement model of Feldmann, Fraenken
# and Koch, "Tracking of extended objects and group targets using random matrices", IEEE
# Trans. Signal Processing 59(4), 2011, Sec. II: covariance z X + R, with the extent X
# known instead of estimated). Uniform over the outline of the cluster tests, L x W: the
# variances L^2 / 12 along the line of sight and W^2 / 12 across it. Checked against the
# radar model's single-car detections by benchmarks/gate_on_extended.py (docs/tracker.md).
DEFAULT_CLUSTER_EXTENT_ALONG_STD_M = DEFAULT_CLUSTER_MAX_LENGTH_M / 12**0.5  # m (1.59)
DEFAULT_CLUSTER_EXTENT_ACROSS_STD_M = DEFAULT_CLUSTER_MAX_WIDTH_M / 12**0.5  # m (0.64)
# Stationary road-side clutter (guardrail posts): a measurement whose range rate is a
# stationary point's and whose apparent RCS (Measurement.rcs_dbsm) is below this never
# reaches association or births; stopped vehicles are far stronger. A radar tells its
# stationary detections by comparing the range rate with -u cos(az) (the relation behind
# Doppler ego-motion estimation, Kellner et al., "Instantaneous ego-motion estimation using
# Doppler radar", IEEE ITSC 2013). Chosen on cell statistics of the development seeds 100-103
# (`.venv/bin/python benchmarks/stationary_clutter.py cells`; docs/tracker.md "Stationary
# road-side clutter"): apparent RCS median -6.6 dBsm for the posts of one W-beam rail, -5.0
# dBsm with rails on both sides (several posts share a cell at long range), 8.0-8.4 dBsm for
# stopped cars; at +1 dBsm 99.99 % (one rail) and 99.6 % (two rails) of the clutter
# detections are kept out, and 10 % of a stopped car's detections (its weakest scattering
# centres; the strong ones keep its track). It rests on the default post RCS (-10 dBsm).
# None: no clutter rule (every measurement is tracked).
DEFAULT_STATIONARY_CLUTTER_MAX_RCS_DBSM = 1.0  # dBsm
# Range-rate tolerance of "stationary" at low speed; at speed the tolerance
# MERGED_ANGLE_SPEED_FRACTION u takes over, which covers the merged cells of two rails (the
# cells statistics print the clutter's residual quantiles).
DEFAULT_STATIONARY_RANGE_RATE_TOL_MPS = 0.5  # m/s
# 1 - cos(19.5 deg), rounded up: the largest range-rate error, as a fraction of the ego speed,
# of a stationary return whose cell merges the rails at +-theta into one ML angle near 0 deg
# (-u cos(theta) read at the wrong azimuth) inside the +-19 deg field of view. The lead
# selector's "moved" rule uses the same bound for the over-ground speed such a track shows.
MERGED_ANGLE_SPEED_FRACTION = 0.06

# At birth one measurement gives the radial velocity only; the tangential (cross-range)
# relative velocity gets a zero-mean prior with this standard deviation.
DEFAULT_INIT_TANGENTIAL_VELOCITY_STD_MPS = 10.0  # m/s


@dataclass(frozen=True, kw_only=True, slots=True)
class TrackerConfig:
    """Configuration of :class:`tracker.MultiTargetTracker`.

    Attributes:
        accel_psd_m2ps3: spectral density q [m²/s³] of the continuous white-noise
            acceleration (CWNA) process noise, per axis, > 0.
        gate_probability: probability P_G in (0, 1) that the true measurement lies inside the
            gate; the gate is chi-square with as many degrees of freedom as the measurement
            has components (3 with azimuth, 2 without).
        confirm_hits: M of the M-of-N confirmation, int in [1, confirm_window].
        confirm_window: N of the M-of-N confirmation [frames], int >= 1.
        delete_misses: consecutive missed frames after which a confirmed track is deleted,
            int >= 1.
        max_position_std_m: position standard deviation [m] (worst axis) above which any
            track is deleted and no track is started, > 0.
        init_tangential_velocity_std_mps: prior standard deviation [m/s] of the tangential
            relative velocity of a new track, > 0.
        ego_speed_std_mps: standard deviation [m/s] of the ego speed error, >= 0; propagated
            into the prediction covariance (0 when the ego motion is exact, as in
            simulation).
        ego_yaw_rate_std_radps: standard deviation [rad/s] of the ego yaw-rate error, >= 0;
            propagated like ``ego_speed_std_mps``. Its effect grows with range.
        cluster_extended: partition each frame's measurements into vehicle clusters before
            association, one measurement per cluster (:mod:`tracker.partition`), for a
            radar that reports several detections per vehicle. Default on (see
            ``DEFAULT_CLUSTER_EXTENDED``); off: the point-target tracker.
        cluster_max_length_m: largest vehicle length L [m] a cluster may span along the
            line of sight behind its nearest detection, > 0.
        cluster_max_width_m: largest vehicle width W [m] a cluster may span across the line
            of sight either side of its nearest detection, > 0.
        cluster_range_rate_spread_mps: largest range-rate spread [m/s] over one vehicle,
            >= 0.
        cluster_gate_sigmas: noise allowance [standard deviations] added to each of the
            three cluster tests, >= 0.
        cluster_extent_along_std_m: standard deviation [m] of where on the vehicle the
            measured point lies along the line of sight, added to the range variance of
            every measurement the association sees when partitioning is on, >= 0.
        cluster_extent_across_std_m: the same across the line of sight [m], added to the
            azimuth variance as (std / range)^2, >= 0.
        stationary_clutter_max_rcs_dbsm: apparent RCS [dBsm] in [-60, 60] below which a
            measurement with an azimuth, an RCS and a stationary point's range rate is
            road-side clutter, kept out of the step (counted in
            ``TrackerLoad.stationary_clutter``); ``None``: no such rule. Measurements without
            ``rcs_dbsm`` are never clutter.
        stationary_range_rate_tol_mps: range-rate tolerance [m/s] of "a stationary point's",
            >= 0; the tolerance used is the larger of this and
            ``MERGED_ANGLE_SPEED_FRACTION`` times the ego speed.
    """

    accel_psd_m2ps3: float = DEFAULT_ACCEL_PSD_M2PS3
    gate_probability: float = DEFAULT_GATE_PROBABILITY
    confirm_hits: int = DEFAULT_CONFIRM_HITS
    confirm_window: int = DEFAULT_CONFIRM_WINDOW
    delete_misses: int = DEFAULT_DELETE_MISSES
    max_position_std_m: float = DEFAULT_MAX_POSITION_STD_M
    init_tangential_velocity_std_mps: float = DEFAULT_INIT_TANGENTIAL_VELOCITY_STD_MPS
    ego_speed_std_mps: float = 0.0
    ego_yaw_rate_std_radps: float = 0.0
    cluster_extended: bool = DEFAULT_CLUSTER_EXTENDED
    cluster_max_length_m: float = DEFAULT_CLUSTER_MAX_LENGTH_M
    cluster_max_width_m: float = DEFAULT_CLUSTER_MAX_WIDTH_M
    cluster_range_rate_spread_mps: float = DEFAULT_CLUSTER_RANGE_RATE_SPREAD_MPS
    cluster_gate_sigmas: float = DEFAULT_CLUSTER_GATE_SIGMAS
    cluster_extent_along_std_m: float = DEFAULT_CLUSTER_EXTENT_ALONG_STD_M
    cluster_extent_across_std_m: float = DEFAULT_CLUSTER_EXTENT_ACROSS_STD_M
    stationary_clutter_max_rcs_dbsm: float | None = DEFAULT_STATIONARY_CLUTTER_MAX_RCS_DBSM
    stationary_range_rate_tol_mps: float = DEFAULT_STATIONARY_RANGE_RATE_TOL_MPS

    def __post_init__(self) -> None:
        name = type(self).__name__

        def fset(field: str, value: object) -> None:
            object.__setattr__(self, field, value)

        fset("accel_psd_m2ps3", check_float(name, "accel_psd_m2ps3", self.accel_psd_m2ps3, low=0))
        fset(
            "gate_probability",
            check_float(name, "gate_probability", self.gate_probability, low=0, high=1),
        )
        window = check_int(name, "confirm_window", self.confirm_window, low=1)
        fset("confirm_window", window)
        fset(
            "confirm_hits",
            check_int(
                name, "confirm_hits", self.confirm_hits, low=1, high=window,
                high_name="confirm_window",
            ),
        )
        fset("delete_misses", check_int(name, "delete_misses", self.delete_misses, low=1))
        fset(
            "max_position_std_m",
            check_float(name, "max_position_std_m", self.max_position_std_m, low=0),
        )
        fset(
            "init_tangential_velocity_std_mps",
            check_float(
                name,
                "init_tangential_velocity_std_mps",
                self.init_tangential_velocity_std_mps,
                low=0,
            ),
        )
        fset(
            "ego_speed_std_mps",
            check_float(name, "ego_speed_std_mps", self.ego_speed_std_mps, low=0, low_open=False),
        )
        fset(
            "ego_yaw_rate_std_radps",
            check_float(
                name, "ego_yaw_rate_std_radps", self.ego_yaw_rate_std_radps, low=0, low_open=False
            ),
        )
        if not isinstance(self.cluster_extended, bool):
            raise config_error(name, "cluster_extended", "a bool", self.cluster_extended)
        for field_name in ("cluster_max_length_m", "cluster_max_width_m"):
            fset(field_name, check_float(name, field_name, getattr(self, field_name), low=0))
        for field_name in ("cluster_range_rate_spread_mps", "cluster_gate_sigmas",
                           "cluster_extent_along_std_m", "cluster_extent_across_std_m"):
            fset(
                field_name,
                check_float(name, field_name, getattr(self, field_name), low=0, low_open=False),
            )
        rcs_max = self.stationary_clutter_max_rcs_dbsm
        if rcs_max is not None:
            try:
                rcs_max = check_float(name, "stationary_clutter_max_rcs_dbsm", rcs_max,
                                      low=-60.0, high=60.0, low_open=False, high_open=False)
            except ValueError:  # the same template, naming the None that is allowed too
                raise config_error(name, "stationary_clutter_max_rcs_dbsm",
                                   "a float in [-60, 60] or None", rcs_max) from None
            fset("stationary_clutter_max_rcs_dbsm", rcs_max)
        fset(
            "stationary_range_rate_tol_mps",
            check_float(name, "stationary_range_rate_tol_mps",
                        self.stationary_range_rate_tol_mps, low=0, low_open=False),
        )
