"""Perception: one world state in, what the ACC may follow out, with the frame's accounting.

One small interface (:class:`Perception`), two implementations, one builder:

- :class:`RadarPerception`: radar sensor -> angle chain (the policy's ML / verify / resolve)
  -> multi-target tracker -> lead selection in the predicted ego path. It owns these stages
  and the radar's random stream, built from the scenario (its ``[radar]`` overrides applied)
  and the run's spec, so the closed loop, the open loop, ``load`` and the gym env all perceive
  through the same object.
- :class:`OraclePerception`: the reference controller's view: the true lead, no radar.
- :func:`build_perception`: the one for a spec's policy.

The verdict memory (policy key ``memory=on``, :class:`VerdictMemory`): a track fed by a
detection the verifier flagged keeps the detections it will be assigned treated as
unreliable (sent to the policy's reaction, counted as resolver calls) until the verifier has
called the detections assigned to it reliable ``clear`` times in a row. Per frame:

1. before the angle chain, the frame's detections as range / range-rate measurements (no
   azimuth: a merged cell's ML angle is biased by up to half a beamwidth, which would keep it
   out of the very track it belongs to) go to
   :meth:`tracker.multitarget.MultiTargetTracker.preview_assignments`; a detection previewed
   to a track under memory is forced to the reaction
   (``AngleProcessor.process(force_resolve=...)``);
2. after the tracker step, every track that was assigned or started from a measurement gets
   the evidence of those measurements' detections (:func:`memory_evidence`): one detection
   that says "overlap" (re)sets its count to ``clear``, a frame of detections that say
   "clean" counts one down; a frame without a detection, or without evidence either way,
   leaves it as it is; a deleted track is forgotten.

What says "overlap" is the spec's ``trigger``: ``flag``, the gate flagged the detection;
``split``, the two-source resolver (called on a flagged or a forced detection) split it into
two sources by the chain's model order (the resolver's GLRT, and with ``order=vehicle`` the
vehicle test of :mod:`radar.order`: a split it hands on as one vehicle is no split). Under
``split`` a detection the gate flagged but the resolver called one source is no evidence
either way, and a forced detection the gate calls
reliable and the resolver one source says "clean".

The tracker never learns the truth, nor the verdicts: only the perception keeps them, per
track id, from what the verifier said of the detections the tracker associated.

Truth flows beside the data: :class:`FrameTruth` (the objects inside the radar's coverage and
the true lead) is handed to :meth:`Perception.perceive` only so that the percept can carry
truth-labelled counts and the identity of the object under the selected lead, for the metrics.
The tracker and the lead selector of :class:`RadarPerception` never see it.

Seeding: :func:`split_run_seed` splits a run's seed with ``SeedSequence.spawn`` into the
world's seed (traffic and ``[sample]`` draws) and the radar's noise stream, so every policy of a
seed sees the same traffic.
"""

from __future__ import annotations

import math
import time
from collections.abc import Collection, Mapping, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from harness.loop.acc import LeadCandidate, LeadSelector
from harness.loop.overrides import apply_radar_overrides
from harness.loop.policies import build_angle_processor, parse_policy
from harness.loop.records import (
    LEAD_RELEVANT_RANGE_M,
    TRACK_TO_TRUTH_GATE_M,
    DetectionMark,
    FrameCounts,
    RunSpec,
    TrackMark,
)
from radar.config import RadarConfig
from radar.pipeline import AngleProcessor, ProcessedFrame, measurement_sigmas
from radar.scene import apparent_rcs_dbsm
from radar.sensor import RadarSensor
from radar.types import Guardrail, ObjectState, RadarFrame, RadarMotion
from scenarios.schema import Scenario
from scenarios.types import TruthObject, WorldState
from tracker.multitarget import MultiTargetTracker
from tracker.types import EgoMotion, Measurement, Track

__all__ = ["Perception", "Percept", "StageTimes", "FrameTruth", "RadarPerception",
           "OraclePerception", "build_perception", "split_run_seed", "run_radar_config",
           "to_measurements", "detection_rcs_dbsm", "truth_reference_point", "radar_objects",
           "VerdictMemory", "memory_evidence",
           "LEAD_RELEVANT_RANGE_M", "TRACK_TO_TRUTH_GATE_M"]



def truth_reference_point(obj: TruthObject) -> tuple[float, float]:
    """The point of a true vehicle a radar track converges to: the centre of its face turned
    to the radar (the rear face for a car ahead), in the ego frame [m]."""
    c, s = math.cos(obj.heading_rad), math.sin(obj.heading_rad)
    half = obj.length_m / 2 if obj.x_m * c + obj.y_m * s > 0 else -obj.length_m / 2
    return (obj.x_m - half * c, obj.y_m - half * s)


def radar_objects(state: WorldState) -> tuple[ObjectState, ...]:
    """The world's vehicles as the radar's input (plain ego-frame values)."""
    return tuple(ObjectState(object_id=o.object_id, x_m=o.x_m, y_m=o.y_m, vx_mps=o.vx_mps,
                             vy_mps=o.vy_mps, heading_rad=o.heading_rad, length_m=o.length_m,
                             width_m=o.width_m, vehicle_class=o.vehicle_class)
                 for o in state.objects)


def radar_roadside(state: WorldState) -> tuple[tuple[Guardrail, ...], RadarMotion | None]:
    """The world's road-side rails near the radar this frame as the radar's input, and the
    radar's own over-ground motion (needed for the rails' Doppler); ``((), None)`` on a road
    without rails."""
    if not state.roadside:
        return (), None
    rails = tuple(Guardrail(**view.guardrail_kwargs()) for view in state.roadside)
    return rails, RadarMotion(vx_mps=state.ego.origin_vx_mps, vy_mps=state.ego.origin_vy_mps)


def split_run_seed(seed: int) -> tuple[int, np.random.SeedSequence]:
    """(the world's reset seed, the radar noise's SeedSequence) of a run's seed."""
    world_ss, radar_ss = np.random.SeedSequence(seed).spawn(2)
    return int(world_ss.generate_state(1)[0]), radar_ss


def run_radar_config(scenario: Scenario, spec: RunSpec) -> RadarConfig:
    """The radar of a run: the spec's config with the scenario's ``[radar]`` overrides."""
    return apply_radar_overrides(spec.radar, scenario.radar)


@dataclass(frozen=True)
class FrameTruth:
    """Ground truth of one frame, for labels and metrics only.

    ``points``: reference point (x [m], y [m], :func:`truth_reference_point`) of every object
    inside the radar's coverage (ahead, within the instrumented range and the field of view),
    by object id; ``lead``: the nearest vehicle ahead in the ego lane within
    :data:`LEAD_RELEVANT_RANGE_M`, or None."""

    points: Mapping[int, tuple[float, float]]
    lead: TruthObject | None

    @classmethod
    def of(cls, state: WorldState, radar: RadarConfig) -> FrameTruth:
        max_range, fov = radar.waveform.max_range_m, math.radians(radar.array.fov_deg)
        points = {}
        for o in state.objects:
            x, y = truth_reference_point(o)
            if x > 0 and math.hypot(x, y) <= max_range and abs(math.atan2(y, x)) <= fov:
                points[o.object_id] = (x, y)
        lead = state.lead()
        return cls(points=points,
                   lead=lead if lead is not None and lead.gap_m <= LEAD_RELEVANT_RANGE_M
                   else None)

    def lead_candidate(self) -> LeadCandidate | None:
        """The true lead as the oracle follows it: at its bumper gap, on the ego axis."""
        if self.lead is None:
            return None
        lead = self.lead
        return LeadCandidate(target_id=lead.object_id, x_m=max(lead.gap_m, 0.0), y_m=0.0,
                             speed_mps=lead.speed_mps * math.cos(lead.heading_rad))

    def object_at(self, x_m: float, y_m: float) -> int | None:
        """The object whose reference point is nearest to (x, y), within
        :data:`TRACK_TO_TRUTH_GATE_M`; None when there is none."""
        best, best_d = None, TRACK_TO_TRUTH_GATE_M
        for oid, (x, y) in self.points.items():
            d = math.hypot(x_m - x, y_m - y)
            if d < best_d:
                best, best_d = oid, d
        return best


@dataclass(frozen=True, kw_only=True)
class StageTimes:
    """Wall time [s] of one frame's perception stages (never compared bit for bit)."""

    radar_s: float = 0.0  # synthesis, CFAR, snapshots
    estimator_s: float = 0.0
    verifier_s: float = 0.0
    resolver_s: float = 0.0
    tracker_s: float = 0.0
    select_s: float = 0.0  # lead selection (reported with the ACC)


@dataclass(frozen=True, kw_only=True)
class Percept:
    """One frame's perception: the lead the ACC follows and everything the run records.

    ``tracks``: every live track after the tracker step (none for the oracle); ``lead_truth``:
    the true object under the selected lead (truth, for metrics); ``lead_xy``: where the lead
    is drawn (ego frame [m]); ``ghost_points``: the apparent positions of the frame's multipath
    ghosts and ``clutter_points`` those of its rail detections (truth, for attributing false
    tracks; ego frame [m]); ``detections``: the frame's detections for drawing, only when
    asked for (``detail=True``)."""

    lead: LeadCandidate | None
    lead_truth: int | None
    lead_xy: tuple[float, float] | None
    tracks: tuple[Track, ...]
    counts: FrameCounts
    times: StageTimes
    ghost_points: tuple[tuple[float, float], ...] = ()
    clutter_points: tuple[tuple[float, float], ...] = ()
    detections: tuple[DetectionMark, ...] = ()

    @property
    def confirmed(self) -> tuple[Track, ...]:
        """The confirmed (or coasting) tracks: what the ACC may follow."""
        return tuple(tk for tk in self.tracks if tk.is_confirmed)

    def track_marks(self) -> tuple[TrackMark, ...]:
        return tuple(TrackMark(track_id=tk.id, x_m=float(tk.state[0]), y_m=float(tk.state[1]),
                               confirmed=tk.is_confirmed) for tk in self.tracks)


class Perception(Protocol):
    """Pipeline stage: world state -> percept. ``radar`` is the sensor config whose coverage
    defines the frame's truth points (the same for every policy of a run, the oracle too)."""

    radar: RadarConfig

    def perceive(self, state: WorldState, truth: FrameTruth, *,
                 detail: bool = False) -> Percept: ...


def to_measurements(processed: ProcessedFrame, time_s: float,
                    rcs_dbsm: Sequence[float] | None = None) -> list[Measurement]:
    """Tracker measurements from the angle chain: one per angle hypothesis (a split detection
    gives two that compete in association), or one without azimuth when the angle was
    dropped. Standard deviations: range and range rate from the SNR, azimuth from the
    hypothesis (CRB, two-source CRB, or the inflated variance). The hypotheses of one
    detection share its ``detection_id``, so that the tracker's extended-object partitioning
    never merges the two cars of a split cell back into one. ``rcs_dbsm``: the apparent RCS
    [dBsm] of every detection of the frame, by detection index (:func:`detection_rcs_dbsm`),
    or None (not reported)."""
    out = []
    for rep in processed.reports:
        hyps = rep.angles if rep.angles else (None,)
        rcs = None if rcs_dbsm is None else float(rcs_dbsm[rep.detection_index])
        for h in hyps:
            out.append(Measurement.with_std(
                range_m=rep.range_m, range_rate_mps=rep.range_rate_mps,
                azimuth_rad=None if h is None else h.azimuth_rad,
                azimuth_std_rad=None if h is None else math.sqrt(h.variance_rad2),
                range_std_m=rep.range_sigma_m, range_rate_std_mps=rep.range_rate_sigma_mps,
                time_s=time_s, detection_id=rep.detection_index, rcs_dbsm=rcs))
    return out


def detection_rcs_dbsm(frame: RadarFrame, radar: RadarConfig) -> np.ndarray:
    """The apparent RCS [dBsm] of each of ``frame.detections``, shape (D,): its SNR through
    the radar's link budget (:func:`radar.scene.apparent_rcs_dbsm`), as a radar's target list
    reports it; the tracker tells weak stationary road-side returns by it."""
    if not frame.detections:
        return np.zeros(0)
    return apparent_rcs_dbsm(np.array([d.range_m for d in frame.detections]),
                             np.array([d.snr_db for d in frame.detections]), radar)


def _angle_errors(processed: ProcessedFrame, frame: RadarFrame) -> tuple[float, int]:
    """Sum of squared errors [deg^2] of every angle handed on to the nearest true azimuth of
    its cell's objects, and how many angles that sum holds."""
    total, count = 0.0, 0
    for rep in processed.reports:
        true_az = frame.truths[rep.detection_index].azimuths_rad
        if not true_az:
            continue
        for h in rep.angles:
            total += math.degrees(min(abs(h.azimuth_rad - a) for a in true_az)) ** 2
            count += 1
    return total, count


def _clutter_points(processed: ProcessedFrame, frame: RadarFrame
                    ) -> tuple[tuple[float, float], ...]:
    """Where the detections whose energy is mostly the rail were seen (range, ML angle): the
    places a clutter track would sit (truth, for the metrics)."""
    out = []
    for rep in processed.reports:
        if frame.truths[rep.detection_index].source == "clutter" and \
                math.isfinite(rep.ml_azimuth_rad):
            out.append((rep.range_m * math.cos(rep.ml_azimuth_rad),
                        rep.range_m * math.sin(rep.ml_azimuth_rad)))
    return tuple(out)


def _detection_marks(processed: ProcessedFrame, frame: RadarFrame
                     ) -> tuple[DetectionMark, ...]:
    marks = []
    for rep in processed.reports:
        tr = frame.truths[rep.detection_index]
        det = frame.detections[rep.detection_index]
        marks.append(DetectionMark(
            range_m=rep.range_m, azimuths_rad=tuple(h.azimuth_rad for h in rep.angles),
            ml_azimuth_rad=rep.ml_azimuth_rad, reliable=rep.reliable, overlap=tr.overlap,
            k_db=rep.k_db, angle_std_deg=rep.angle_std_deg, snr_db=det.snr_db,
            snapshot=tuple(complex(v) for v in det.snapshot),
            noise_variance=det.noise_variance,
            truth_points=tuple((r * math.cos(a), r * math.sin(a))
                               for r, a in zip(tr.ranges_m, tr.azimuths_rad, strict=True))))
    return tuple(marks)


def memory_evidence(report, trigger: str) -> bool | None:
    """What one detection's angle chain says to the verdict memory: False "overlap", True
    "clean", None nothing. ``report``: a :class:`radar.pipeline.AngleReport`; ``trigger``:
    ``flag`` (the gate's verdict as it is) or ``split`` (overlap when the resolver returned two
    sources; clean when the gate called it reliable and the resolver, if called, one source;
    nothing when the gate flagged it and the resolver called it one source)."""
    if trigger == "flag":
        return report.reliable
    if trigger != "split":
        raise ValueError(f"the 'trigger' parameter of memory_evidence must be one of flag, "
                         f"split; got {trigger!r}")
    if report.resolver_called and len(report.angles) == 2:
        return False
    return True if report.reliable is True else None


class VerdictMemory:
    """The verifier's verdicts kept per track (see the module docstring).

    ``clear``: reliable frames in a row that clear a track (>= 1); ``trigger``: ``flag`` or
    ``split``, what puts a track under memory (:func:`memory_evidence`); ``probation``: a new
    track starts under memory (as if its birth detection said "overlap"), so that a track born
    on a merged cell the gate missed earns its trust before its ML angles are used. State:
    ``pending``, track id -> reliable frames still needed (> 0); a track absent from it is
    clear."""

    def __init__(self, clear: int, trigger: str = "flag", probation: bool = False) -> None:
        if isinstance(clear, bool) or not isinstance(clear, int) or clear < 1:
            raise ValueError(f"the 'clear' parameter of VerdictMemory must be an int >= 1; "
                             f"got {clear!r}")
        if trigger not in ("flag", "split"):
            raise ValueError(f"the 'trigger' parameter of VerdictMemory must be one of flag, "
                             f"split; got {trigger!r}")
        if not isinstance(probation, bool):
            raise ValueError(f"the 'probation' parameter of VerdictMemory must be a bool; "
                             f"got {probation!r}")
        self.clear = clear
        self.trigger = trigger
        self.probation = probation
        self.pending: dict[int, int] = {}

    def forced(self, preview: Sequence[tuple[int, int]]) -> set[int]:
        """The detections to treat as unreliable: those of the ``(track id, detection)``
        pairs of ``preview`` whose track is under memory."""
        return {det for track_id, det in preview if track_id in self.pending}

    def update(self, verdicts: Mapping[int, Sequence[bool | None]],
               alive: Collection[int], born: Collection[int] = ()) -> None:
        """One frame: ``verdicts``, track id -> the evidence of every detection assigned to
        (or starting) that track this frame (False overlap, True clean, None nothing:
        :func:`memory_evidence`); ``alive``: the ids of the live tracks (the others are
        forgotten); ``born``: the ids of the tracks started this frame (under ``probation``
        they start under memory, before their birth detection's evidence counts)."""
        if self.probation:
            for track_id in born:
                self.pending[track_id] = self.clear
        for track_id, marks in verdicts.items():
            said = [m for m in marks if m is not None]
            if not said:
                continue
            if not all(said):
                self.pending[track_id] = self.clear
            elif track_id in self.pending:
                left = self.pending[track_id] - 1
                if left > 0:
                    self.pending[track_id] = left
                else:
                    del self.pending[track_id]
        for track_id in [t for t in self.pending if t not in alive]:
            del self.pending[track_id]


def _range_measurements(frame: RadarFrame, processor: AngleProcessor,
                        time_s: float) -> list[Measurement]:
    """The frame's detections as range / range-rate measurements (no azimuth), one per
    detection in ``frame.detections`` order: what the memory asks the tracker about."""
    n = processor.array.n_antennas
    out = []
    for i, det in enumerate(frame.detections):
        sig_r, sig_rr = measurement_sigmas(det, processor.waveform, n)
        out.append(Measurement.with_std(
            range_m=det.range_m, range_rate_mps=det.range_rate_mps, azimuth_rad=None,
            azimuth_std_rad=None, range_std_m=sig_r, range_rate_std_mps=sig_rr,
            time_s=time_s, detection_id=i))
    return out


class RadarPerception:
    """Radar -> angle chain -> tracker -> lead selection, wired through the constructor.

    ``memory``: a :class:`VerdictMemory` (policy key ``memory=on``; needs a verifier) or None.
    Stateful across frames as the real stack is (the tracker's tracks, the selector's
    hysteresis, the radar's random stream, the memory): one instance per run."""

    def __init__(self, *, radar: RadarConfig, processor: AngleProcessor,
                 tracker: MultiTargetTracker, selector: LeadSelector,
                 rng: np.random.Generator, memory: VerdictMemory | None = None) -> None:
        if memory is not None and processor.verifier is None:
            raise ValueError("a verdict memory needs an angle chain with a verifier")
        if memory is not None and memory.trigger == "split" \
                and getattr(processor.resolver, "reaction", None) != "recompute":
            raise ValueError("a verdict memory with trigger='split' needs the two-source "
                             "resolver (reaction 'recompute'): only it decides the model order")
        self.radar = radar
        self.sensor = RadarSensor(radar)
        self.processor = processor
        self.tracker = tracker
        self.selector = selector
        self.memory = memory
        self._rng = rng

    def _forced(self, frame: RadarFrame, time_s: float, ego: EgoMotion) -> set[int]:
        if self.memory is None or not self.memory.pending or not frame.detections:
            return set()
        preview = self.tracker.preview_assignments(
            _range_measurements(frame, self.processor, time_s), time_s, ego)
        return self.memory.forced(preview)

    def _remember(self, processed: ProcessedFrame, meas: Sequence[Measurement],
                  step) -> None:
        if self.memory is None:
            return
        trigger = self.memory.trigger
        verdict = {rep.detection_index: memory_evidence(rep, trigger)
                   for rep in processed.reports}
        marks: dict[int, list[bool | None]] = {}
        for track_id, m in (*step.assignments, *step.births):
            marks.setdefault(track_id, []).append(verdict[meas[m].detection_id])
        self.memory.update(marks, {tk.id for tk in step.tracks},
                           born={track_id for track_id, _ in step.births})

    def perceive(self, state: WorldState, truth: FrameTruth, *,
                 detail: bool = False) -> Percept:
        t = state.time_s
        t0 = time.perf_counter()
        rails, motion = radar_roadside(state)
        frame = self.sensor.observe(radar_objects(state), time_s=t, rng=self._rng,
                                    roadside=rails, radar_motion=motion)
        t1 = time.perf_counter()
        ego = EgoMotion(speed_mps=state.ego.speed_mps, yaw_rate_radps=state.ego.yaw_rate_radps)
        forced = self._forced(frame, t, ego)
        t_memory = time.perf_counter() - t1  # the memory's preview, counted with the verifier
        processed = self.processor.process(frame, force_resolve=forced)
        meas = to_measurements(processed, t, detection_rcs_dbsm(frame, self.radar))
        t2 = time.perf_counter()
        step = self.tracker.step(meas, t, ego)
        self._remember(processed, meas, step)
        t3 = time.perf_counter()
        confirmed = tuple(tk for tk in step.tracks if tk.is_confirmed)
        lead = self.selector.select(
            tuple(LeadCandidate(target_id=tk.id, x_m=float(tk.state[0]),
                                y_m=float(tk.state[1]), speed_mps=float(tk.state[2]))
                  for tk in confirmed),
            speed_mps=state.ego.speed_mps, yaw_rate_radps=state.ego.yaw_rate_radps, time_s=t)
        t4 = time.perf_counter()
        return Percept(
            lead=lead,
            lead_truth=None if lead is None else truth.object_at(lead.x_m, lead.y_m),
            lead_xy=None if lead is None else (lead.x_m, lead.y_m),
            tracks=tuple(step.tracks), counts=self._counts(frame, processed, len(meas), step),
            ghost_points=tuple((g.x_m, g.y_m) for g in frame.ghosts),
            clutter_points=_clutter_points(processed, frame),
            times=StageTimes(radar_s=t1 - t0, estimator_s=processed.estimator_time_s,
                             verifier_s=processed.verifier_time_s + t_memory,
                             resolver_s=processed.resolver_time_s, tracker_s=t3 - t2,
                             select_s=t4 - t3),
            detections=_detection_marks(processed, frame) if detail else ())

    @staticmethod
    def _counts(frame: RadarFrame, processed: ProcessedFrame, n_measurements: int,
                step) -> FrameCounts:
        truths = [frame.truths[rep.detection_index] for rep in processed.reports]
        overlap = [tr.overlap for tr in truths]
        single = [not tr.overlap and bool(tr.object_ids) for tr in truths]
        flagged = [rep.reliable is False for rep in processed.reports]
        sq_err, n_err = _angle_errors(processed, frame)
        load = step.load
        return FrameCounts(
            detections=len(processed.reports), overlap_detections=sum(overlap),
            single_detections=sum(single), flagged=processed.flagged,
            flagged_overlap=sum(f and o for f, o in zip(flagged, overlap, strict=True)),
            flagged_single=sum(f and s for f, s in zip(flagged, single, strict=True)),
            resolver_calls=processed.resolver_calls, measurements=n_measurements,
            angle_sq_err_deg2=sq_err, angle_errors=n_err,
            tentative_tracks=load.n_tentative, confirmed_tracks=load.n_confirmed,
            births=load.births, deaths=load.deaths, association_size=load.association_size,
            gated_pairs=load.gated_pairs,
            ghost_detections=sum(tr.source == "ghost" for tr in truths),
            clutter_detections=sum(tr.source == "clutter" for tr in truths),
            self_ghost_overlaps=sum(tr.self_ghost_overlap for tr in truths),
            clutter_overlaps=sum(tr.clutter_overlap for tr in truths))


class OraclePerception:
    """The reference controller's perception: the true lead, no radar and no tracks."""

    def __init__(self, *, radar: RadarConfig) -> None:
        self.radar = radar

    def perceive(self, state: WorldState, truth: FrameTruth, *,
                 detail: bool = False) -> Percept:
        lead = truth.lead_candidate()
        return Percept(lead=lead, lead_truth=None if lead is None else lead.target_id,
                       lead_xy=None if truth.lead is None
                       else truth_reference_point(truth.lead),
                       tracks=(), counts=FrameCounts(), times=StageTimes())


def build_perception(scenario: Scenario, spec: RunSpec,
                     radar_seed: np.random.SeedSequence) -> RadarPerception | OraclePerception:
    """The perception of ``spec.policy`` on ``scenario`` (radar overrides applied), its radar
    noise drawn from ``radar_seed``."""
    radar = run_radar_config(scenario, spec)
    policy = parse_policy(spec.policy)
    processor = build_angle_processor(policy, radar, spec.verifier)
    if processor is None:
        return OraclePerception(radar=radar)
    return RadarPerception(radar=radar, processor=processor,
                           tracker=MultiTargetTracker(spec.tracker),
                           selector=LeadSelector(spec.lead),
                           rng=np.random.default_rng(radar_seed),
                           memory=VerdictMemory(policy.clear_frames, policy.memory_trigger,
                                                policy.memory_probation)
                           if policy.memory else None)

