"""Tracker benchmark: step time versus number of targets, and a side-by-side run against
Stone Soup's GNN tracker on the same detection stream.

Scenario (one per target count N, same seed): the ego drives straight at 25 m/s; N cars in
five lanes (y = -7 ... 7 m) spread from 10 to 150 m ahead, each at the ego speed plus a lane
offset of up to +-2 m/s, so that the relative motion is constant velocity (which lets Stone
Soup's fixed-sensor model see the same problem). 20 Hz radar, P_D = 0.9, noise
0.2 m / 1 deg / 0.1 m/s, and Poisson clutter (default 20 per frame) uniform in range
[5, 160] m, azimuth +-45 deg, range rate [-40, 10] m/s.

Both trackers get the same detections: our ``MultiTargetTracker`` with its defaults, Stone
Soup 1.9 with EKF predictor/updater (``CartesianToBearingRangeRate2D``, made reversible for
its initiator), ``DistanceHypothesiser`` (Mahalanobis, missed distance at the same
chi-square gate), ``GNNWith2DAssignment``, ``MultiMeasurementInitiator`` (3 points,
holding tracks dropped after 2 missed steps) and ``UpdateTimeStepsDeleter`` (6 steps), the
same CWNA process noise. GOSPA (c = 5 m, p = 2) over the confirmed tracks of every frame.

Run from the repository root, with Stone Soup in a separate venv (the ``bench`` extra)::

    python3.11 -m venv /tmp/ssvenv
    /tmp/ssvenv/bin/pip install -c constraints.txt -e '.[bench]'
    /tmp/ssvenv/bin/python benchmarks/tracker_bench.py

Without Stone Soup installed (e.g. ``.venv/bin/python benchmarks/tracker_bench.py``) only our
tracker is measured. Wall times vary with machine load: our tracker's figure is the best
median of ``--repeats`` runs.
"""

from __future__ import annotations

import argparse
import datetime as dt
import math
import statistics
import sys
import time
from dataclasses import dataclass

import numpy as np

from tracker import EgoMotion, Measurement, MultiTargetTracker, TrackerConfig
from tracker.metrics import (
    MetricsConfig,
    estimates_from_tracks,
    evaluate_tracks,
)

DT_S = 0.05  # 20 Hz
EGO_SPEED_MPS = 25.0
RANGE_STD_M = 0.2
AZIMUTH_STD_RAD = math.radians(1.0)
RANGE_RATE_STD_MPS = 0.1
P_DETECT = 0.9
LANES_M = (-7.0, -3.5, 0.0, 3.5, 7.0)
CLUTTER_RANGE_M = (5.0, 160.0)
CLUTTER_AZIMUTH_RAD = math.radians(45.0)
CLUTTER_RANGE_RATE_MPS = (-40.0, 10.0)
METRICS = MetricsConfig(cutoff_m=5.0, order_p=2.0)


@dataclass(frozen=True)
class Stream:
    """Precomputed scenario: per frame the true ego-frame positions and the detections."""

    truth: list[dict[int, tuple[float, float]]]
    detections: list[list[tuple[float, float, float]]]  # (range_m, azimuth_rad, rr_mps)


def make_stream(n_targets: int, n_frames: int, clutter_rate: float, seed: int) -> Stream:
    rng = np.random.default_rng(seed)
    per_lane = math.ceil(n_targets / len(LANES_M))
    lane_offset = rng.uniform(-2.0, 2.0, len(LANES_M))
    objs = []
    spacing_m = 140.0 / per_lane
    for lane, y in enumerate(LANES_M):
        # evenly spread along the lane, staggered between lanes, with jitter: at least
        # ~20 m between cars of a lane at N = 30, ~10 m at N = 60
        xs = 10.0 + spacing_m * (np.arange(per_lane) + lane / len(LANES_M))
        xs = xs + rng.uniform(-1.0, 1.0, per_lane)
        for x in xs:
            objs.append((x, y + rng.uniform(-0.3, 0.3),
                         lane_offset[lane] + rng.uniform(-0.2, 0.2), rng.uniform(-0.05, 0.05)))
    objs = np.array(objs[:n_targets])  # relative state: x, y, vx_rel, vy_rel
    truth, dets = [], []
    sig = np.array([RANGE_STD_M, AZIMUTH_STD_RAD, RANGE_RATE_STD_MPS])
    for k in range(n_frames):
        t = k * DT_S
        pos = objs[:, :2] + t * objs[:, 2:]
        truth.append({i: (float(p[0]), float(p[1])) for i, p in enumerate(pos)})
        r = np.hypot(pos[:, 0], pos[:, 1])
        z = np.column_stack([
            r, np.arctan2(pos[:, 1], pos[:, 0]),
            (pos[:, 0] * objs[:, 2] + pos[:, 1] * objs[:, 3]) / r,
        ])
        z = z[rng.random(len(z)) < P_DETECT]
        z = z + rng.normal(size=z.shape) * sig
        n_clutter = rng.poisson(clutter_rate)
        clutter = np.column_stack([
            rng.uniform(*CLUTTER_RANGE_M, n_clutter),
            rng.uniform(-CLUTTER_AZIMUTH_RAD, CLUTTER_AZIMUTH_RAD, n_clutter),
            rng.uniform(*CLUTTER_RANGE_RATE_MPS, n_clutter),
        ])
        allz = np.concatenate([z, clutter])
        allz = allz[rng.permutation(len(allz))]
        dets.append([tuple(map(float, row)) for row in allz])
    return Stream(truth=truth, detections=dets)


# GOSPA is also reported from this frame on (1 s), after every target had time to confirm.
WARMUP_FRAMES = 20


@dataclass(frozen=True)
class RunResult:
    frame_ms: list[float]
    gospa_steady_m: float
    gospa_m: float
    localisation: float
    missed: float
    false: float
    id_switches: int
    n_false_tracks: int
    mean_tracks: float
    mean_association_size: float
    mean_gated_pairs: float


def run_ours(stream: Stream, config: TrackerConfig) -> RunResult:
    frames = [
        [Measurement.with_std(range_m=r, azimuth_rad=a, range_rate_mps=rr,
                              range_std_m=RANGE_STD_M, azimuth_std_rad=AZIMUTH_STD_RAD,
                              range_rate_std_mps=RANGE_RATE_STD_MPS, time_s=k * DT_S)
         for r, a, rr in dets]
        for k, dets in enumerate(stream.detections)
    ]
    trk = MultiTargetTracker(config)
    ego = EgoMotion(speed_mps=EGO_SPEED_MPS)
    times, est, n_tracks, sizes, gated = [], [], [], [], []
    for k, ms in enumerate(frames):
        t0 = time.perf_counter()
        res = trk.step(ms, k * DT_S, ego)
        times.append((time.perf_counter() - t0) * 1e3)
        est.append(estimates_from_tracks(res.tracks))
        n_tracks.append(len(res.tracks))
        sizes.append(res.load.association_size)
        gated.append(res.load.gated_pairs)
    return _result(stream, est, times, n_tracks, float(np.mean(sizes)), float(np.mean(gated)))


def _result(stream: Stream, est: list, times: list[float], n_tracks: list[int],
            mean_size: float, mean_gated: float) -> RunResult:
    m = evaluate_tracks(stream.truth, est, METRICS)
    steady = evaluate_tracks(stream.truth[WARMUP_FRAMES:], est[WARMUP_FRAMES:], METRICS)
    return RunResult(times, steady.mean_gospa_m, m.mean_gospa_m, m.mean_localisation,
                     m.mean_missed, m.mean_false, m.id_switches, len(m.false_tracks),
                     float(np.mean(n_tracks)), mean_size, mean_gated)


def run_stonesoup(stream: Stream, config: TrackerConfig) -> RunResult:
    from scipy.stats import chi2
    from stonesoup.dataassociator.neighbour import GNNWith2DAssignment
    from stonesoup.deleter.time import UpdateTimeStepsDeleter
    from stonesoup.hypothesiser.distance import DistanceHypothesiser
    from stonesoup.initiator.simple import MultiMeasurementInitiator
    from stonesoup.measures import Mahalanobis
    from stonesoup.models.base import ReversibleModel
    from stonesoup.models.measurement.nonlinear import CartesianToBearingRangeRate2D
    from stonesoup.models.transition.linear import (
        CombinedLinearGaussianTransitionModel,
        ConstantVelocity,
    )
    from stonesoup.predictor.kalman import ExtendedKalmanPredictor
    from stonesoup.tracker.simple import MultiTargetTracker as SSMultiTargetTracker
    from stonesoup.types.angle import Bearing
    from stonesoup.types.array import StateVector
    from stonesoup.types.detection import Detection
    from stonesoup.types.state import GaussianState
    from stonesoup.updater.kalman import ExtendedKalmanUpdater

    class ReversibleBearingRangeRate(CartesianToBearingRangeRate2D, ReversibleModel):
        """Adds the inverse needed by Stone Soup's initiator: position from (bearing,
        range), velocity = range rate along the line of sight."""

        def inverse_function(self, detection, **kwargs):
            phi, rho, rr = (float(v) for v in detection.state_vector[:, 0])
            c, s = math.cos(phi), math.sin(phi)
            return StateVector([[rho * c], [rr * c], [rho * s], [rr * s]])

    q = config.accel_psd_m2ps3
    transition = CombinedLinearGaussianTransitionModel([ConstantVelocity(q),
                                                        ConstantVelocity(q)])
    model = ReversibleBearingRangeRate(
        ndim_state=4, mapping=(0, 2), velocity_mapping=(1, 3),
        noise_covar=np.diag([AZIMUTH_STD_RAD**2, RANGE_STD_M**2, RANGE_RATE_STD_MPS**2]))
    predictor = ExtendedKalmanPredictor(transition)
    updater = ExtendedKalmanUpdater(model)
    gate = math.sqrt(chi2.ppf(config.gate_probability, 3))
    hypothesiser = DistanceHypothesiser(predictor, updater, measure=Mahalanobis(),
                                        missed_distance=gate)
    associator = GNNWith2DAssignment(hypothesiser)
    v_std = config.init_tangential_velocity_std_mps
    prior = GaussianState(StateVector([[0.0], [0.0], [0.0], [0.0]]),
                          np.diag([0.0, v_std**2, 0.0, v_std**2]))
    initiator = MultiMeasurementInitiator(
        prior_state=prior, measurement_model=model,
        deleter=UpdateTimeStepsDeleter(time_steps_since_update=2),
        data_associator=associator, updater=updater, min_points=config.confirm_hits)
    start = dt.datetime(2024, 1, 1)
    feed = []
    for k, dets in enumerate(stream.detections):
        stamp = start + dt.timedelta(seconds=k * DT_S)
        feed.append((stamp, {
            Detection(StateVector([[Bearing(a)], [r], [rr]]), timestamp=stamp,
                      measurement_model=model)
            for r, a, rr in dets
        }))
    tracker = SSMultiTargetTracker(
        initiator=initiator, deleter=UpdateTimeStepsDeleter(config.delete_misses),
        detector=feed, data_associator=associator, updater=updater)
    it = iter(tracker)
    times, est, n_tracks = [], [], []
    for _ in range(len(feed)):
        t0 = time.perf_counter()
        _, tracks = next(it)
        times.append((time.perf_counter() - t0) * 1e3)
        # relative state [x, vx, y, vy]: positions in the ego frame
        est.append({id(tr): (float(tr.state_vector[0, 0]), float(tr.state_vector[2, 0]))
                    for tr in tracks})
        n_tracks.append(len(tracks) + len(initiator.holding_tracks))
    return _result(stream, est, times, n_tracks, math.nan, math.nan)


def _gospa_cells(r: RunResult) -> str:
    return (f"{r.gospa_m:>6.3f} {r.gospa_steady_m:>5.3f} {r.localisation:>5.2f} "
            f"{r.missed:>5.2f} {r.false:>5.2f} {r.id_switches:>4} {r.n_false_tracks:>3}")


def _slope(xs: list[float], ys: list[float]) -> float:
    """Least-squares slope of log(y) against log(x): the growth exponent."""
    return float(np.polyfit(np.log(xs), np.log(ys), 1)[0])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--targets", type=int, nargs="+", default=[10, 30, 60])
    ap.add_argument("--frames", type=int, default=100)
    ap.add_argument("--clutter-rate", type=float, default=20.0, help="false alarms per frame")
    ap.add_argument("--seed", type=int, default=2024)
    ap.add_argument("--repeats", type=int, default=3,
                    help="runs of our tracker per N; the fastest median is reported")
    ap.add_argument("--no-stonesoup", action="store_true")
    args = ap.parse_args(argv)

    try:
        import stonesoup
        ss_version = stonesoup.__version__
    except ImportError:
        ss_version = None
    use_ss = ss_version is not None and not args.no_stonesoup
    config = TrackerConfig()
    print(f"tracker benchmark: {args.frames} frames at 20 Hz, clutter {args.clutter_rate:g}"
          f"/frame, P_D {P_DETECT}, seed {args.seed}, python {sys.version.split()[0]}, "
          f"numpy {np.__version__}, stonesoup {ss_version or 'not installed'}")
    rows = []
    for n in args.targets:
        stream = make_stream(n, args.frames, args.clutter_rate, args.seed)
        ours = min((run_ours(stream, config) for _ in range(args.repeats)),
                   key=lambda r: statistics.median(r.frame_ms))
        ss = run_stonesoup(stream, config) if use_ss else None
        n_meas = float(np.mean([len(d) for d in stream.detections]))
        rows.append((n, n_meas, ours, ss))

    gospa_cols = (f"{'GOSPA':>6} {'>=1s':>5} {'loc':>5} {'miss':>5} {'false':>5} "
                  f"{'IDsw':>4} {'FT':>3}")
    head = (f"{'N':>3} {'meas':>5} | {'ours ms':>7} {'p95':>5} {'tracks':>6} "
            f"{'T x M':>6} {'gated':>5} | " + gospa_cols)
    if use_ss:
        head += f" || {'SS ms':>6} {'ratio':>6} | " + gospa_cols
    print(head)
    print("-" * len(head))
    for n, n_meas, o, s in rows:
        med = statistics.median(o.frame_ms)
        line = (f"{n:>3} {n_meas:>5.1f} | {med:>7.3f} {np.percentile(o.frame_ms, 95):>5.2f} "
                f"{o.mean_tracks:>6.1f} {o.mean_association_size:>6.0f} "
                f"{o.mean_gated_pairs:>5.1f} | " + _gospa_cells(o))
        if s is not None:
            smed = statistics.median(s.frame_ms)
            line += f" || {smed:>6.1f} {smed / med:>5.1f}x | " + _gospa_cells(s)
        print(line)
    if len(rows) >= 2:
        ns = [float(r[0]) for r in rows]
        ours_exp = _slope(ns, [statistics.median(r[2].frame_ms) for r in rows])
        msg = f"growth exponent (log-log fit of median ms/frame vs N): ours {ours_exp:.2f}"
        if use_ss:
            ss_exp = _slope(ns, [statistics.median(r[3].frame_ms) for r in rows])
            msg += f", Stone Soup {ss_exp:.2f}"
        print(msg)
        size_exp = _slope([r[2].mean_association_size for r in rows],
                          [statistics.median(r[2].frame_ms) for r in rows])
        print(f"ours against the association size T x M (clutter tracks included): exponent "
              f"{size_exp:.2f}")
    print("columns: meas = detections per frame (targets + clutter); ours ms / SS ms = median "
          "step time per frame, p95 its 95th percentile; tracks = live tracks incl. tentative; "
          "T x M = association problem size; gated = gated pairs; GOSPA = mean over all "
          "frames [m] (c = 5 m, p = 2), >=1s = mean from frame 20 on, loc/miss/false = mean "
          "parts over all frames [m^2]; IDsw = ID switches; FT = false tracks; ratio = Stone "
          "Soup time / ours")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
