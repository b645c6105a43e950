"""The closed loop: world -> radar -> angle chain -> tracker -> lead selection -> ACC -> world.

Truth flows beside the data, never through it: the tracker and the ACC see only radar
measurements; ground truth is read only to write the per-frame log that metrics consume (and
by the ``oracle`` policy, which is the reference controller, not a perception policy).

Seeding: the run's seed is split with ``SeedSequence.spawn`` into one child for the world
(traffic and [sample] draws, through ``World.reset(seed=)``) and one for the radar noise, so
every policy of a seed sees the same traffic and the same initial noise stream.

Open loop: with ``ego_accels_mps2`` given, the world is driven by that recorded acceleration
sequence (the oracle run's, see :func:`run_open_loop`) while the policy's ACC command is only
logged, so all policies are measured on identical geometry.

Observing a run: ``run_episode(..., frame_hook=f)`` calls ``f(world, state, overlay)`` once per
frame, after the policy has decided and before the world steps, with what the frame's
perception saw (:class:`FrameOverlay`, ego-frame values). The hook only reads: the run's
records are bit-identical with and without one (the video renderer, :mod:`harness.video`, is
such a hook). With a hook the world is built with ``render_mode="rgb_array"``, which costs
nothing until something renders.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from harness.acc import AccConfig, ConstantTimeGapAcc, LeadCandidate, LeadSelector
from harness.overrides import apply_radar_overrides
from harness.policies import POLICIES, VERIFIERS, build_angle_processor
from radar.config import RadarConfig
from radar.pipeline import ProcessedFrame
from radar.sensor import RadarSensor
from radar.types import ObjectState
from radar.verify import VerifierConfig
from scenarios.schema import Scenario
from scenarios.types import TruthObject, WorldState
from scenarios.world import World, WorldConfig
from tracker.config import TrackerConfig
from tracker.multitarget import MultiTargetTracker
from tracker.types import EgoMotion, Measurement, Track

__all__ = ["RunSpec", "FrameRecord", "EpisodeLog", "run_episode", "run_open_loop",
           "to_measurements", "truth_reference_point", "LEAD_RELEVANT_RANGE_M",
           "DetectionMark", "TrackMark", "FrameOverlay", "FrameHook"]

LEAD_RELEVANT_RANGE_M = 150.0  # [m] a true in-path lead farther than this is not "missed"
TRACK_TO_TRUTH_GATE_M = 4.0  # [m] a track within this of a true reflection point is that object


@dataclass(frozen=True, kw_only=True)
class RunSpec:
    """Everything that defines one run besides the scenario."""

    policy: str
    seed: int
    radar: RadarConfig = field(default_factory=RadarConfig)
    tracker: TrackerConfig = field(default_factory=TrackerConfig)
    verifier: VerifierConfig | None = None  # None: the shipped default thresholds
    detector: str = "patent"  # the gate of the verify policies: one of VERIFIERS
    time_gap_s: float | None = None  # None: the scenario's
    max_frames: int | None = None  # truncate the run (tests, CI)

    def __post_init__(self) -> None:
        if self.policy not in POLICIES:
            raise ValueError(f"the 'policy' parameter of RunSpec must be one of "
                             f"{', '.join(POLICIES)}; got {self.policy!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ValueError(f"the 'seed' parameter of RunSpec must be an int >= 0; "
                             f"got {self.seed!r}")
        if self.detector not in VERIFIERS:
            raise ValueError(f"the 'detector' parameter of RunSpec must be one of "
                             f"{', '.join(VERIFIERS)}; got {self.detector!r}")


@dataclass(frozen=True, kw_only=True)
class FrameRecord:
    """One frame of a run: what happened, plain numbers only (one JSON Lines row)."""

    frame: int
    time_s: float
    ego_speed_mps: float
    ego_accel_mps2: float  # applied by the world in this step
    acc_cmd_mps2: float  # what the policy's ACC commanded
    acc_demand_mps2: float
    oracle_cmd_mps2: float  # the oracle's demand on the same state, inside the ISO limits
    takeover_request: bool
    selected_lead: int | None  # track id (object id for the oracle)
    selected_lead_truth: int | None  # the true object the selected track sits on
    true_lead: int | None  # nearest vehicle ahead in the ego lane within range
    true_gap_m: float  # NaN without a true lead
    true_lead_speed_mps: float
    est_gap_m: float  # gap the ACC used; NaN without a lead
    collisions: tuple[int, ...]
    detections: int
    overlap_detections: int
    single_detections: int  # cells with objects but no overlap (false alarms excluded)
    flagged: int
    flagged_overlap: int
    flagged_single: int
    resolver_calls: int
    measurements: int
    angle_sq_err_deg2: float  # sum over hypotheses of the squared error to the nearest truth
    angle_errors: int
    tentative_tracks: int
    confirmed_tracks: int
    births: int
    deaths: int
    association_size: int
    gated_pairs: int


@dataclass(frozen=True)
class EpisodeLog:
    """A finished run. ``truth_points`` and ``track_points`` feed GOSPA; ``timing`` holds
    wall-clock seconds per stage and is never compared bit for bit."""

    scenario: str
    sampled: tuple[tuple[str, float], ...]
    spec: RunSpec
    dt_s: float
    frames: tuple[FrameRecord, ...]
    truth_points: tuple[dict[int, tuple[float, float]], ...]
    track_points: tuple[dict[int, tuple[float, float]], ...]
    confirmed_track_ids: tuple[tuple[int, ...], ...]
    timing: dict[str, float]
    ego_accels_mps2: tuple[float, ...]  # applied sequence, for open-loop replays


@dataclass(frozen=True, kw_only=True)
class DetectionMark:
    """One detection after the angle chain, for drawing (ego frame, origin at the radar)."""

    range_m: float
    azimuths_rad: tuple[float, ...]  # the angles handed to the tracker: none, one or two
    ml_azimuth_rad: float  # the single-target ML angle (NaN for a broken snapshot)
    reliable: bool | None  # the verifier's verdict; None when not verified
    overlap: bool  # truth: two or more objects share the cell
    truth_points: tuple[tuple[float, float], ...]  # truth: (x [m], y [m]) of the cell's objects
    k_db: float = math.nan  # the verifier's K [dB]; NaN when not verified
    angle_std_deg: float = math.nan  # the verifier's pair-angle std [deg]; NaN when not verified

    @property
    def flagged(self) -> bool:
        return self.reliable is False

    @property
    def points(self) -> tuple[tuple[float, float], ...]:
        """(x [m], y [m]) of each angle handed to the tracker."""
        return tuple((self.range_m * math.cos(a), self.range_m * math.sin(a))
                     for a in self.azimuths_rad)


@dataclass(frozen=True, kw_only=True)
class TrackMark:
    """One live track after the tracker step (ego frame)."""

    track_id: int
    x_m: float
    y_m: float
    confirmed: bool  # confirmed or coasting; False: tentative


@dataclass(frozen=True, kw_only=True)
class FrameOverlay:
    """What one frame's perception and ACC produced, handed to a frame hook for drawing."""

    frame: int
    time_s: float
    policy: str
    ego_speed_mps: float
    acc_cmd_mps2: float
    takeover_request: bool
    detections: tuple[DetectionMark, ...]
    tracks: tuple[TrackMark, ...]
    lead_id: int | None  # track id (object id for the oracle)
    lead_xy: tuple[float, float] | None  # (x [m], y [m]) of the selected lead
    true_lead: int | None


FrameHook = Callable[[World, WorldState, FrameOverlay], None]


def truth_reference_point(obj: TruthObject) -> tuple[float, float]:
    """The point of a true vehicle a radar track converges to: the centre of its face turned
    to the radar (the rear face for a car ahead), in the ego frame."""
    c, s = math.cos(obj.heading_rad), math.sin(obj.heading_rad)
    half = obj.length_m / 2 if obj.x_m * c + obj.y_m * s > 0 else -obj.length_m / 2
    return (obj.x_m - half * c, obj.y_m - half * s)


def _radar_objects(state: WorldState) -> tuple[ObjectState, ...]:
    return tuple(ObjectState(object_id=o.object_id, x_m=o.x_m, y_m=o.y_m, vx_mps=o.vx_mps,
                             vy_mps=o.vy_mps, heading_rad=o.heading_rad, length_m=o.length_m,
                             width_m=o.width_m) for o in state.objects)


def _true_lead(state: WorldState) -> TruthObject | None:
    lead = state.lead()
    return lead if lead is not None and lead.gap_m <= LEAD_RELEVANT_RANGE_M else None


def _oracle_candidate(lead: TruthObject | None) -> LeadCandidate | None:
    if lead is None:
        return None
    return LeadCandidate(target_id=lead.object_id, x_m=max(lead.gap_m, 0.0), y_m=0.0,
                         speed_mps=lead.speed_mps * math.cos(lead.heading_rad))


def _in_coverage(obj: TruthObject, radar: RadarConfig) -> bool:
    x, y = truth_reference_point(obj)
    return (x > 0 and math.hypot(x, y) <= radar.waveform.max_range_m
            and abs(math.atan2(y, x)) <= math.radians(radar.array.fov_deg))


def _track_truth(track: Track, points: dict[int, tuple[float, float]]) -> int | None:
    best, best_d = None, TRACK_TO_TRUTH_GATE_M
    tx, ty = float(track.state[0]), float(track.state[1])
    for oid, (x, y) in points.items():
        d = math.hypot(tx - x, ty - y)
        if d < best_d:
            best, best_d = oid, d
    return best


def to_measurements(processed: ProcessedFrame, time_s: float) -> list[Measurement]:
    """Tracker measurements from the angle chain: one per angle hypothesis (a split detection
    gives two that compete in association), or one without azimuth when the angle was
    dropped. Standard deviations: range and range rate from the SNR, azimuth from the
    hypothesis (CRB, two-source CRB, or the inflated variance)."""
    out = []
    for rep in processed.reports:
        hyps = rep.angles if rep.angles else (None,)
        for h in hyps:
            out.append(Measurement.with_std(
                range_m=rep.range_m, range_rate_mps=rep.range_rate_mps,
                azimuth_rad=None if h is None else h.azimuth_rad,
                azimuth_std_rad=None if h is None else math.sqrt(h.variance_rad2),
                range_std_m=rep.range_sigma_m, range_rate_std_mps=rep.range_rate_sigma_mps,
                time_s=time_s))
    return out


def run_episode(scenario: Scenario, spec: RunSpec, *,
                ego_accels_mps2: Sequence[float] | None = None,
                world_config: WorldConfig | None = None,
                frame_hook: FrameHook | None = None) -> EpisodeLog:
    """Run one scenario under one policy. Closed loop unless ``ego_accels_mps2`` is given.
    ``frame_hook``: called once per frame, see the module docstring."""
    radar_cfg = apply_radar_overrides(spec.radar, scenario.radar)
    world_ss, radar_ss = np.random.SeedSequence(spec.seed).spawn(2)
    radar_rng = np.random.default_rng(radar_ss)
    world = World(scenario, world_config,
                  render_mode=None if frame_hook is None else "rgb_array")
    state = world.reset(int(world_ss.generate_state(1)[0]))
    episode = world.episode
    acc_cfg = AccConfig(set_speed_mps=episode.ego.set_speed_mps,
                        time_gap_s=spec.time_gap_s or episode.ego.time_gap_s, dt_s=world.dt_s)
    acc = ConstantTimeGapAcc(acc_cfg)
    oracle = ConstantTimeGapAcc(acc_cfg)
    selector = LeadSelector()
    processor = build_angle_processor(spec.policy, radar_cfg, spec.verifier, spec.detector)
    sensor = RadarSensor(radar_cfg) if processor is not None else None
    tracker = MultiTargetTracker(spec.tracker) if processor is not None else None

    frames, truth_pts, track_pts, confirmed_ids, applied = [], [], [], [], []
    timing = dict(world_s=0.0, radar_s=0.0, estimator_s=0.0, verifier_s=0.0, resolver_s=0.0,
                  tracker_s=0.0, acc_s=0.0)
    prev_accel = 0.0
    n_frames = 0
    limit = spec.max_frames
    if ego_accels_mps2 is not None:
        limit = min(len(ego_accels_mps2), limit or len(ego_accels_mps2))
    while not state.done and (limit is None or n_frames < limit):
        t = state.time_s
        points = {o.object_id: truth_reference_point(o) for o in state.objects
                  if _in_coverage(o, radar_cfg)}
        lead_true = _true_lead(state)
        rec = dict(detections=0, overlap_detections=0, single_detections=0, flagged=0,
                   flagged_overlap=0, flagged_single=0,
                   resolver_calls=0, measurements=0, angle_sq_err_deg2=0.0, angle_errors=0,
                   tentative_tracks=0, confirmed_tracks=0, births=0, deaths=0,
                   association_size=0, gated_pairs=0)
        tracks_now: dict[int, tuple[float, float]] = {}
        conf_ids: tuple[int, ...] = ()
        lead_truth_id = None
        marks: tuple[DetectionMark, ...] = ()
        track_marks: tuple[TrackMark, ...] = ()
        t0 = time.perf_counter()
        if processor is None:
            lead = _oracle_candidate(lead_true)
            lead_truth_id = None if lead is None else lead.target_id
        else:
            frame = sensor.observe(_radar_objects(state), time_s=t, rng=radar_rng)
            t1 = time.perf_counter()
            processed = processor.process(frame)
            timing["radar_s"] += t1 - t0
            timing["estimator_s"] += processed.estimator_time_s
            timing["verifier_s"] += processed.verifier_time_s
            timing["resolver_s"] += processed.resolver_time_s
            meas = to_measurements(processed, t)
            t2 = time.perf_counter()
            step = tracker.step(meas, t, EgoMotion(speed_mps=state.ego.speed_mps,
                                                   yaw_rate_rps=state.ego.yaw_rate_radps))
            timing["tracker_s"] += time.perf_counter() - t2
            truths = [frame.truths[rep.detection_index] for rep in processed.reports]
            overlap = [tr.overlap for tr in truths]
            single = [not tr.overlap and bool(tr.object_ids) for tr in truths]
            for rep, tr in zip(processed.reports, truths, strict=True):
                for h in rep.angles:
                    if tr.azimuths_rad:
                        err = min(abs(h.azimuth_rad - a) for a in tr.azimuths_rad)
                        rec["angle_sq_err_deg2"] += math.degrees(err) ** 2
                        rec["angle_errors"] += 1
            load = step.load
            rec.update(detections=len(processed.reports), overlap_detections=sum(overlap),
                       flagged=processed.flagged,
                       single_detections=sum(single),
                       flagged_overlap=sum(1 for rep, ov in zip(processed.reports, overlap,
                                                                strict=True)
                                           if ov and rep.reliable is False),
                       flagged_single=sum(1 for rep, sg in zip(processed.reports, single,
                                                               strict=True)
                                          if sg and rep.reliable is False),
                       resolver_calls=processed.resolver_calls, measurements=len(meas),
                       tentative_tracks=load.n_tentative, confirmed_tracks=load.n_confirmed,
                       births=load.births, deaths=load.deaths,
                       association_size=load.association_size, gated_pairs=load.gated_pairs)
            if frame_hook is not None:
                marks = tuple(DetectionMark(
                    range_m=rep.range_m, azimuths_rad=tuple(h.azimuth_rad for h in rep.angles),
                    ml_azimuth_rad=rep.ml_azimuth_rad, reliable=rep.reliable,
                    overlap=tr.overlap, k_db=rep.k_db, angle_std_deg=rep.angle_std_deg,
                    truth_points=tuple((r * math.cos(a), r * math.sin(a))
                                       for r, a in zip(tr.ranges_m, tr.azimuths_rad,
                                                       strict=True)))
                    for rep, tr in zip(processed.reports, truths, strict=True))
                track_marks = tuple(TrackMark(track_id=tk.id, x_m=float(tk.state[0]),
                                              y_m=float(tk.state[1]),
                                              confirmed=tk.is_confirmed)
                                    for tk in step.tracks)
            confirmed = [tk for tk in step.tracks if tk.is_confirmed]
            tracks_now = {tk.id: (float(tk.state[0]), float(tk.state[1])) for tk in confirmed}
            conf_ids = tuple(tk.id for tk in confirmed)
            cands = tuple(LeadCandidate(target_id=tk.id, x_m=float(tk.state[0]),
                                        y_m=float(tk.state[1]), speed_mps=float(tk.state[2]))
                          for tk in confirmed)
            t3 = time.perf_counter()
            lead = selector.select(cands, speed_mps=state.ego.speed_mps,
                                   yaw_rate_rps=state.ego.yaw_rate_radps)
            timing["acc_s"] += time.perf_counter() - t3
            if lead is not None:
                track = next(tk for tk in confirmed if tk.id == lead.target_id)
                lead_truth_id = _track_truth(track, points)
        t4 = time.perf_counter()
        cmd = acc.command(speed_mps=state.ego.speed_mps, previous_accel_mps2=prev_accel,
                          lead=lead)
        oracle_cmd = oracle.command(speed_mps=state.ego.speed_mps,
                                    previous_accel_mps2=prev_accel,
                                    lead=_oracle_candidate(lead_true))
        timing["acc_s"] += time.perf_counter() - t4
        if frame_hook is not None:
            if processor is None:
                lead_xy = None if lead_true is None else truth_reference_point(lead_true)
            else:
                lead_xy = None if lead is None else (lead.x_m, lead.y_m)
            frame_hook(world, state, FrameOverlay(
                frame=state.frame, time_s=t, policy=spec.policy,
                ego_speed_mps=state.ego.speed_mps, acc_cmd_mps2=cmd.accel_mps2,
                takeover_request=cmd.takeover_request, detections=marks, tracks=track_marks,
                lead_id=cmd.lead_id, lead_xy=lead_xy,
                true_lead=None if lead_true is None else lead_true.object_id))
        action = cmd.accel_mps2 if ego_accels_mps2 is None else ego_accels_mps2[n_frames]
        t5 = time.perf_counter()
        next_state = world.step(action)
        timing["world_s"] += time.perf_counter() - t5
        prev_accel = next_state.ego.accel_mps2
        applied.append(prev_accel)
        frames.append(FrameRecord(
            frame=state.frame, time_s=t, ego_speed_mps=state.ego.speed_mps,
            ego_accel_mps2=prev_accel, acc_cmd_mps2=cmd.accel_mps2,
            acc_demand_mps2=cmd.demand_mps2, oracle_cmd_mps2=oracle_cmd.bounded_demand_mps2,
            takeover_request=cmd.takeover_request, selected_lead=cmd.lead_id,
            selected_lead_truth=lead_truth_id,
            true_lead=None if lead_true is None else lead_true.object_id,
            true_gap_m=math.nan if lead_true is None else lead_true.gap_m,
            true_lead_speed_mps=math.nan if lead_true is None else lead_true.speed_mps,
            est_gap_m=cmd.gap_m, collisions=next_state.collisions, **rec))
        truth_pts.append(points)
        track_pts.append(tracks_now)
        confirmed_ids.append(conf_ids)
        state = next_state
        n_frames += 1
    world.close()
    return EpisodeLog(scenario=scenario.name, sampled=episode.sampled, spec=spec,
                      dt_s=world.dt_s, frames=tuple(frames), truth_points=tuple(truth_pts),
                      track_points=tuple(track_pts), confirmed_track_ids=tuple(confirmed_ids),
                      timing=timing, ego_accels_mps2=tuple(applied))


def run_open_loop(scenario: Scenario, spec: RunSpec, *,
                  world_config: WorldConfig | None = None) -> EpisodeLog:
    """Replay the oracle's traffic (same seed) through ``spec.policy``: the world is driven by
    the oracle run's applied accelerations; the policy's commands are only logged."""
    ref = run_episode(scenario, RunSpec(policy="oracle", seed=spec.seed, radar=spec.radar,
                                        tracker=spec.tracker, time_gap_s=spec.time_gap_s,
                                        max_frames=spec.max_frames), world_config=world_config)
    return run_episode(scenario, spec, ego_accels_mps2=ref.ego_accels_mps2,
                       world_config=world_config)
