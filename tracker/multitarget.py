"""The multi-target tracker: EKF + GNN + M-of-N track management, with load accounting.

One call of :meth:`MultiTargetTracker.step` per radar frame, one private helper per step:

1. validate the frame (time, ego motion, every measurement's values), keep out the
   stationary road-side clutter (a stationary point's range rate and an apparent RCS below
   ``stationary_clutter_max_rcs_dbsm``: ``_stationary_clutter``) and sort the rest into a
   canonical order, so that the result does not depend on the order in which the radar
   listed its detections (``_check_time``, ``_build_batch``).
   With ``cluster_extended``, the measurements with azimuth are then partitioned into
   vehicle clusters, one measurement each (``_partition``, :mod:`tracker.partition`), and
   every measurement the association sees gets the extent noise
   (``cluster_extent_along_std_m`` on the range, ``cluster_extent_across_std_m`` / range on
   the azimuth): the measured point may lie anywhere on the vehicle;
2. predict every live track into the new ego frame (``_predict``, :mod:`tracker.models`);
3. gate and assign, confirmed tracks before tentative ones (``_associate``,
   :mod:`tracker.association`);
4. update the assigned tracks (``_update``: batched EKF, Joseph form);
5. manage: hits and misses, M-of-N confirmation, coasting, deletion (``_manage``); start
   tentative tracks from unassigned measurements that have an azimuth (``_start_tracks``);
6. publish the immutable tracks (``_publish``), count the load (``_account_load``) and
   return a :class:`~tracker.types.TrackerStepResult`.

:meth:`MultiTargetTracker.preview_assignments` runs steps 1-3 on a frame without changing the
tracker: which live track each measurement would be assigned to (a user keeping its own
per-track state, e.g. the harness's verdict memory, asks it before it decides how to measure).

Track management rules (defaults in :mod:`tracker.config`):

* birth: every unassigned measurement with an azimuth starts a TENTATIVE track (age 1,
  hits 1), unless its converted position std already exceeds ``max_position_std_m`` or
  (``cluster_extended``) a vehicle tracked in this frame explains it: it fits in one
  vehicle outline with a measurement assigned in the same frame, or it lies inside the gate
  of a confirmed or coasting track that was assigned a measurement in the same frame
  (``_explained``). Measurements without azimuth never start a track;
* confirmation: a tentative track becomes CONFIRMED when it has ``confirm_hits`` (M) hits
  within its first ``confirm_window`` (N) frames; it is deleted as soon as it can no longer
  get there (``hits + (N - age) < M``);
* coasting: a confirmed track without a measurement in this frame is COASTING (predicted
  only); a hit makes it CONFIRMED again;
* deletion: a confirmed track after ``delete_misses`` consecutive misses; any track whose
  position std along its worst axis exceeds ``max_position_std_m``; with
  ``cluster_extended``, a track on one vehicle outline with a better track
  (:func:`tracker.partition.duplicate_tracks`). A track that meets several rules counts
  under the first of: unconfirmed, misses, covariance, duplicate;
* IDs: 1, 2, 3, ... in birth order (births of a frame in canonical measurement order);
  never reused within one tracker's life.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.stats import chi2

from tracker.association import (
    Association,
    GnnAssociator,
    MeasurementBatch,
    MeasurementGroup,
)
from tracker.config import MERGED_ANGLE_SPEED_FRACTION, TrackerConfig
from tracker.filters import BatchedEkf
from tracker.models import wrap_angle
from tracker.partition import duplicate_tracks, fits_outline, partition_measurements
from tracker.protocols import Associator, TrackFilter
from tracker.types import (
    EgoMotion,
    Measurement,
    StepTiming,
    Track,
    TrackerLoad,
    TrackerStepResult,
    TrackStatus,
)

__all__ = ["MultiTargetTracker"]

FloatArray = NDArray[np.float64]

# All measurements of a frame must carry the frame time to within this [s]; the radar stamps
# a whole scan with one time.
FRAME_TIME_TOLERANCE_S = 1e-6  # s
# Relative asymmetry tolerated in a measurement covariance before it is rejected; what is
# left is rounding error and is removed by symmetrising.
_SYMMETRY_RTOL = 1e-9

# Status codes of the internal arrays.
_TENTATIVE, _CONFIRMED, _COASTING = 0, 1, 2
_STATUS = {
    _TENTATIVE: TrackStatus.TENTATIVE,
    _CONFIRMED: TrackStatus.CONFIRMED,
    _COASTING: TrackStatus.COASTING,
}


def _finite(x: float) -> bool:
    return math.isfinite(x)


@dataclass(frozen=True, slots=True)
class _TrackTable:
    """Tracks as parallel arrays, row i of each one being one track (internal).

    Attributes:
        x: (T, 4) states. p: (T, 4, 4) covariances. ids: (T,) int64.
        status: (T,) int8 status codes. age, hits, misses: (T,) int64 counters (see Track).
    """

    x: FloatArray
    p: FloatArray
    ids: NDArray[np.int64]
    status: NDArray[np.int8]
    age: NDArray[np.int64]
    hits: NDArray[np.int64]
    misses: NDArray[np.int64]

    @classmethod
    def empty(cls) -> _TrackTable:
        return cls(
            x=np.zeros((0, 4)), p=np.zeros((0, 4, 4)), ids=np.zeros(0, dtype=np.int64),
            status=np.zeros(0, dtype=np.int8), age=np.zeros(0, dtype=np.int64),
            hits=np.zeros(0, dtype=np.int64), misses=np.zeros(0, dtype=np.int64),
        )

    @property
    def n(self) -> int:
        return int(self.ids.shape[0])

    def extend(self, other: _TrackTable) -> _TrackTable:
        """These rows followed by ``other``'s (self when ``other`` is empty)."""
        if other.n == 0:
            return self
        return _TrackTable(
            **{
                f: np.concatenate([getattr(self, f), getattr(other, f)])
                for f in ("x", "p", "ids", "status", "age", "hits", "misses")
            }
        )


@dataclass(frozen=True, slots=True)
class _Managed:
    """Outcome of the management step: the surviving tracks (in their order), the deleted
    ones as DELETED Track values, and the deaths counted under each rule."""

    survivors: _TrackTable
    deleted: tuple[Track, ...]
    deaths_unconfirmed: int
    deaths_misses: int
    deaths_covariance: int
    deaths_duplicate: int = 0


@dataclass(frozen=True, slots=True)
class _Births:
    """Outcome of the birth step: the new tracks, the measurements refused a track for
    their position uncertainty, the unassigned measurements without azimuth, and those
    refused a track because they fit in the outline of a vehicle already tracked."""

    table: _TrackTable
    rejected: int
    unassigned_no_angle: int
    suppressed: int = 0
    suppressed_gate: int = 0
    positions: NDArray[np.intp] | None = None  # batch position each new track started from

    def __post_init__(self) -> None:
        if self.positions is None:
            object.__setattr__(self, "positions", np.zeros(0, dtype=np.intp))


class MultiTargetTracker:
    """Multi-target tracker for one radar; implements :class:`tracker.protocols.Tracker`.

    Args:
        config: tracker parameters (defaults when omitted).
        track_filter: the batched filter; default :class:`tracker.filters.BatchedEkf`.
        associator: the data associator; default :class:`tracker.association.GnnAssociator`
            with ``config.gate_probability``.

    The tracker keeps its tracks between calls; every :meth:`step` returns immutable values.
    """

    def __init__(
        self,
        config: TrackerConfig | None = None,
        *,
        track_filter: TrackFilter | None = None,
        associator: Associator | None = None,
    ) -> None:
        self._config = config if config is not None else TrackerConfig()
        if not isinstance(self._config, TrackerConfig):
            raise TypeError(
                f"MultiTargetTracker: 'config' must be a TrackerConfig; got "
                f"{type(self._config).__name__}"
            )
        ekf = track_filter if track_filter is not None else BatchedEkf(self._config)
        self._filter: TrackFilter = ekf
        if associator is None:
            if not isinstance(ekf, BatchedEkf):
                raise TypeError(
                    "MultiTargetTracker: pass an 'associator' together with a custom "
                    "'track_filter'"
                )
            associator = GnnAssociator(ekf, self._config.gate_probability)
        self._associator: Associator = associator
        # chi-square gate with azimuth (3 dof) of the births explained by a track
        self._gate3 = float(chi2.ppf(self._config.gate_probability, 3))
        self._tracks = _TrackTable.empty()
        self._next_id = 1
        self._time_s: float | None = None
        self._frame_index = 0

    @property
    def config(self) -> TrackerConfig:
        """The tracker's configuration."""
        return self._config

    @property
    def time_s(self) -> float | None:
        """Time [s] of the last processed frame, None before the first."""
        return self._time_s

    # ----------------------------------------------------------------------------- step
    def step(
        self,
        measurements: Sequence[Measurement],
        time_s: float,
        ego_motion: EgoMotion,
    ) -> TrackerStepResult:
        """Process one radar frame: the steps of the module docstring, one helper each.

        Args:
            measurements: the frame's detections, any order (the result does not depend on
                it). May be empty.
            time_s: frame time [s], strictly greater than the previous frame's.
            ego_motion: ego speed and yaw rate over the interval since the previous frame
                (ignored for the first frame's prediction, used for its range-rate model).

        Returns:
            The immutable step result: live and deleted tracks, assignments, load counters
            and timing.

        Raises:
            ValueError: a non-finite or out-of-range time, measurement value or covariance;
                the message names the measurement's index and the field.
            TypeError: an argument of the wrong type.
        """
        t_start = time.perf_counter()
        # 1. validate, canonical order
        time_s = self._check_time(time_s)
        if not isinstance(ego_motion, EgoMotion):
            raise TypeError(f"'ego_motion' must be an EgoMotion; got {type(ego_motion).__name__}")
        if self._empty_fast_path and self._tracks.n == 0 and len(measurements) == 0:
            return self._empty_step(time_s, t_start)
        speed = ego_motion.speed_mps
        frame, caller_index, n_clutter = self._build_batch(measurements, time_s, speed)
        start = self._tracks  # the association indexes the tracks alive at the start
        t_part = time.perf_counter()
        if self._config.cluster_extended:  # 1b. one measurement per vehicle cluster
            batch, members, outline_cov = self._partition(frame, caller_index, measurements)
        else:
            batch, members, outline_cov = frame, None, None

        t0 = time.perf_counter()
        x, p = self._predict(time_s, ego_motion)  # 2.
        t1 = time.perf_counter()
        assoc = self._associate(x, p, batch, speed)  # 3.
        t2 = time.perf_counter()
        x_pred, p_pred = x, p
        x, p = self._update(x, p, batch, assoc, speed)  # 4.
        t3 = time.perf_counter()
        managed = self._manage(x, p, assoc, time_s, speed)  # 5. confirm, coast, delete
        births = self._start_tracks(batch, assoc, speed, outline_cov, x_pred, p_pred)  # 5.
        tracks = managed.survivors.extend(births.table)
        self._commit(tracks, time_s)
        result_tracks = self._publish(tracks, time_s)  # 6.
        if members is None:
            assignments = tuple(
                (int(start.ids[t]), int(caller_index[m]))
                for t, m in zip(assoc.track_index, assoc.measurement_index, strict=True)
            )
        else:  # every member of an assigned cluster
            assignments = tuple(
                (int(start.ids[t]), int(i))
                for t, m in zip(assoc.track_index, assoc.measurement_index, strict=True)
                for i in members[m]
            )
        born = tuple(
            (int(tid), int(caller_index[pos]) if members is None else int(members[pos][0]))
            for tid, pos in zip(births.table.ids, births.positions, strict=True)
        )
        load = self._account_load(frame, batch, start.n, assoc, tracks, managed, births, n_clutter)
        self._frame_index += 1
        t4 = time.perf_counter()
        timing = StepTiming(
            wall_s=t4 - t_start,
            partition_s=t0 - t_part,
            predict_s=t1 - t0,
            associate_s=t2 - t1,
            update_s=t3 - t2,
            manage_s=t4 - t3,
        )
        return TrackerStepResult(
            time_s=time_s,
            tracks=result_tracks,
            deleted=managed.deleted,
            assignments=assignments,
            load=load,
            timing=timing,
            births=born,
        )

    def preview_assignments(
        self,
        measurements: Sequence[Measurement],
        time_s: float,
        ego_motion: EgoMotion,
    ) -> tuple[tuple[int, int], ...]:
        """The ``(track_id, measurement_index)`` pairs :meth:`step` would assign if it were
        given ``measurements`` at ``time_s``: steps 1-3 (validation, prediction, gating and
        GNN assignment, confirmed tracks first; no partitioning; the stationary clutter kept
        out as in :meth:`step`), nothing updated, started or stored. Sorted by track id;
        empty before the first frame. Same checks and errors as :meth:`step`."""
        time_s = self._check_time(time_s)
        if not isinstance(ego_motion, EgoMotion):
            raise TypeError(f"'ego_motion' must be an EgoMotion; got {type(ego_motion).__name__}")
        batch, caller_index, _ = self._build_batch(measurements, time_s, ego_motion.speed_mps)
        if self._tracks.n == 0:
            return ()
        x, p = self._predict(time_s, ego_motion)
        assoc = self._associate(x, p, batch, ego_motion.speed_mps)
        return tuple(
            (int(self._tracks.ids[t]), int(caller_index[m]))
            for t, m in zip(assoc.track_index, assoc.measurement_index, strict=True)
        )

    _empty_fast_path = True  # tests switch it off to compare with the general path

    def _empty_step(self, time_s: float, t_start: float) -> TrackerStepResult:
        """The step of a frame without measurements and without live tracks: nothing to
        predict, associate, update, confirm, delete or start; what the general path returns
        for it (the same live table, zero counters), without its array work."""
        self._time_s = time_s
        load = TrackerLoad(
            frame_index=self._frame_index, n_measurements=0, n_measurements_no_angle=0,
            n_tentative=0, n_confirmed=0, n_coasting=0, births=0, deaths=0,
            deaths_unconfirmed=0, deaths_misses=0, deaths_covariance=0, deaths_duplicate=0,
            association_tracks=0, association_measurements=0, association_size=0,
            gated_pairs=0, assigned_pairs=0, unassigned_no_angle=0,
            births_rejected_covariance=0, merged_measurements=0, births_suppressed_outline=0)
        self._frame_index += 1
        wall = time.perf_counter() - t_start
        return TrackerStepResult(
            time_s=time_s, tracks=(), deleted=(), assignments=(), load=load,
            timing=StepTiming(wall_s=wall, partition_s=0.0, predict_s=0.0, associate_s=0.0,
                              update_s=0.0, manage_s=0.0))

    # ------------------------------------------------------------------- the steps
    def _partition(
        self,
        frame: MeasurementBatch,
        caller_index: NDArray[np.intp],
        measurements: Sequence[Measurement],
    ) -> tuple[MeasurementBatch, list[NDArray[np.intp]]]:
        """Step 1b (``cluster_extended``): the measurements with azimuth become one per
        vehicle cluster (:func:`tracker.partition.partition_measurements`); those without
        azimuth pass unchanged. Returns the batch the association sees, in canonical order
        (clusters by their leader's canonical position, then the measurements without
        azimuth), and for each of its positions the caller's indices of its members,
        ascending."""
        cfg = self._config
        ms = measurements if isinstance(measurements, (list, tuple)) else list(measurements)
        group = frame.with_angle
        ids = np.array(
            [
                -1 if (d := ms[int(caller_index[i])].detection_id) is None else d
                for i in group.index
            ],
            dtype=np.int64,
        )
        part = partition_measurements(
            group.z,
            group.covariance,
            ids,
            max_length_m=cfg.cluster_max_length_m,
            max_width_m=cfg.cluster_max_width_m,
            range_rate_spread_mps=cfg.cluster_range_rate_spread_mps,
            gate_sigmas=cfg.cluster_gate_sigmas,
        )
        n_c = part.n_clusters
        order = np.argsort(part.label, kind="stable")  # group rows by cluster, rows ascending
        bounds = np.cumsum(np.bincount(part.label, minlength=n_c))[:-1]
        members = [
            np.sort(caller_index[group.index[rows]])
            for rows in np.split(order, bounds)
        ] if n_c else []
        no_angle = frame.no_angle
        members += [caller_index[i : i + 1] for i in no_angle.index]
        # extent noise: where on the outline the measured point lies, in its line-of-sight
        # frame (along = range, across = range x azimuth); extended targets as point
        # targets with extent-inflated measurement noise
        var_along = cfg.cluster_extent_along_std_m**2  # [m^2]
        var_across = cfg.cluster_extent_across_std_m**2  # [m^2]
        cov3 = part.covariance.copy()
        cov3[:, 0, 0] += var_along
        cov3[:, 1, 1] += var_across / part.z[:, 0] ** 2  # [rad^2]
        cov2 = no_angle.covariance.copy()
        cov2[:, 0, 0] += var_along
        batch = MeasurementBatch(
            with_angle=MeasurementGroup(
                z=part.z,
                covariance=cov3,
                index=np.arange(n_c, dtype=np.intp),
                with_angle=True,
            ),
            no_angle=MeasurementGroup(
                z=no_angle.z,
                covariance=cov2,
                index=np.arange(n_c, n_c + no_angle.size, dtype=np.intp),
                with_angle=False,
            ),
            n=n_c + no_angle.size,
        )
        return batch, members, part.covariance

    def _predict(self, time_s: float, ego_motion: EgoMotion) -> tuple[FloatArray, FloatArray]:
        """Step 2: the live tracks predicted into the ego frame at ``time_s``; (T, 4),
        (T, 4, 4). Before the first frame, or without tracks, a copy of the (empty) state."""
        tracks = self._tracks
        if self._time_s is not None and tracks.n > 0:
            return self._filter.predict(tracks.x, tracks.p, time_s - self._time_s, ego_motion)
        return tracks.x.copy(), tracks.p.copy()

    def _associate(
        self, x: FloatArray, p: FloatArray, batch: MeasurementBatch, speed_mps: float
    ) -> Association:
        """Step 3: gate and assign; confirmed and coasting tracks are served before
        tentative ones."""
        priority = (self._tracks.status != _TENTATIVE).astype(np.int8)
        return self._associator.associate(x, p, batch, speed_mps, priority=priority)

    def _update(
        self,
        x: FloatArray,
        p: FloatArray,
        batch: MeasurementBatch,
        assoc: Association,
        speed_mps: float,
    ) -> tuple[FloatArray, FloatArray]:
        """Step 4: update the assigned tracks, one batched filter call per measurement kind.
        Returns new arrays when any track was updated, the inputs otherwise."""
        if not assoc.track_index.shape[0]:
            return x, p
        x = np.array(x)  # own, writable copies before writing the updated rows
        p = np.array(p)
        for group in batch.groups():
            if group.size == 0:
                continue
            # position of each batch index inside this group (-1: other group)
            row_of = np.full(batch.n, -1, dtype=np.intp)
            row_of[group.index] = np.arange(group.size)
            rows = row_of[assoc.measurement_index]
            sel = rows >= 0
            if not np.any(sel):
                continue
            ti = assoc.track_index[sel]
            gi = rows[sel]
            x[ti], p[ti] = self._filter.update(
                x[ti], p[ti], group.z[gi], group.covariance[gi], speed_mps, group.with_angle
            )
        return x, p

    def _manage(
        self, x: FloatArray, p: FloatArray, assoc: Association, time_s: float,
        speed_mps: float,
    ) -> _Managed:
        """Step 5, existing tracks: hits and misses, M-of-N confirmation, coasting, and the
        three deletion rules (module docstring). ``x``, ``p``: the updated states of the
        tracks alive at the start of the step, in their order."""
        cfg = self._config
        old = self._tracks
        assigned = np.zeros(old.n, dtype=bool)
        assigned[assoc.track_index] = True
        age = old.age + 1
        hits = old.hits + assigned
        misses = np.where(assigned, 0, old.misses + 1)
        status = old.status.copy()
        m_hits, n_window = cfg.confirm_hits, cfg.confirm_window
        tentative = status == _TENTATIVE
        confirmed_before = ~tentative
        status[tentative & (hits >= m_hits)] = _CONFIRMED
        status[confirmed_before & assigned] = _CONFIRMED
        status[confirmed_before & ~assigned] = _COASTING
        die_unconfirmed = tentative & (status == _TENTATIVE) & (hits + (n_window - age) < m_hits)
        die_misses = confirmed_before & (misses >= cfg.delete_misses) & ~die_unconfirmed
        die_cov = (
            (self._worst_position_std(p) > cfg.max_position_std_m)
            & ~die_unconfirmed
            & ~die_misses
        )
        dead = die_unconfirmed | die_misses | die_cov
        die_dup = np.zeros_like(dead)
        if cfg.cluster_extended and old.n > 1:
            # two tracks on one vehicle: keep the one with more hits, then the older
            alive = np.flatnonzero(~dead)
            rank = hits[alive] * (old.n + 1) + (old.n - np.arange(old.n))[alive]
            die_dup[alive] = duplicate_tracks(
                x[alive], p[alive], rank, speed_mps,
                max_length_m=cfg.cluster_max_length_m,
                max_width_m=cfg.cluster_max_width_m,
                range_rate_spread_mps=cfg.cluster_range_rate_spread_mps,
                gate_sigmas=cfg.cluster_gate_sigmas,
            )
            dead = dead | die_dup
        dead_idx = np.flatnonzero(dead)
        x_dead, p_dead = x[dead_idx], p[dead_idx]  # fancy indexing copies
        x_dead.setflags(write=False)
        p_dead.setflags(write=False)
        deleted = tuple(
            Track._trusted(
                id=int(old.ids[i]),
                status=TrackStatus.DELETED,
                state=x_dead[k],
                covariance=p_dead[k],
                age=int(age[i]),
                hits=int(hits[i]),
                misses=int(misses[i]),
                time_s=time_s,
            )
            for k, i in enumerate(dead_idx)
        )
        keep = ~dead
        survivors = _TrackTable(
            x=x[keep], p=p[keep], ids=old.ids[keep], status=status[keep],
            age=age[keep], hits=hits[keep], misses=misses[keep],
        )
        return _Managed(
            survivors=survivors,
            deleted=deleted,
            deaths_unconfirmed=int(np.count_nonzero(die_unconfirmed)),
            deaths_misses=int(np.count_nonzero(die_misses)),
            deaths_covariance=int(np.count_nonzero(die_cov)),
            deaths_duplicate=int(np.count_nonzero(die_dup)),
        )

    def _start_tracks(
        self,
        batch: MeasurementBatch,
        assoc: Association,
        speed_mps: float,
        outline_cov: FloatArray | None,
        x_pred: FloatArray,
        p_pred: FloatArray,
    ) -> _Births:
        """Step 5, births: a tentative track (confirmed when M = 1) from every unassigned
        measurement with an azimuth, in canonical order, unless its converted position is
        already too uncertain or (``cluster_extended``) a vehicle tracked in this frame
        explains it (:meth:`_explained`). Takes the next IDs. ``outline_cov``: the
        with-azimuth covariances without the extent noise (None when partitioning is off);
        ``x_pred``, ``p_pred``: the tracks alive at the start of the step, predicted."""
        cfg = self._config
        used = np.zeros(batch.n, dtype=bool)
        used[assoc.measurement_index] = True
        group = batch.with_angle
        free = group.index[~used[group.index]]
        no_angle_free = int(np.count_nonzero(~used[batch.no_angle.index]))
        row_of = np.full(batch.n, -1, dtype=np.intp)
        row_of[group.index] = np.arange(group.size)
        suppressed = suppressed_gate = 0
        if cfg.cluster_extended and free.shape[0] and outline_cov is not None:
            near_outline, near_gate = self._explained(
                group, row_of[free], row_of[assoc.measurement_index], outline_cov, assoc,
                x_pred, p_pred, speed_mps,
            )
            suppressed = int(np.count_nonzero(near_outline))
            suppressed_gate = int(np.count_nonzero(near_gate & ~near_outline))
            free = free[~(near_outline | near_gate)]
        if not free.shape[0]:
            return _Births(
                table=_TrackTable.empty(), rejected=0, unassigned_no_angle=no_angle_free,
                suppressed=suppressed, suppressed_gate=suppressed_gate,
            )
        rows = row_of[free]
        xb, pb = self._filter.initiate(group.z[rows], group.covariance[rows], speed_mps)
        ok = self._worst_position_std(pb) <= cfg.max_position_std_m
        rejected = int(np.count_nonzero(~ok))
        xb, pb = xb[ok], pb[ok]
        n = int(xb.shape[0])
        ids = np.arange(self._next_id, self._next_id + n, dtype=np.int64)
        self._next_id += n
        born_status = _CONFIRMED if cfg.confirm_hits <= 1 else _TENTATIVE
        table = _TrackTable(
            x=xb, p=pb, ids=ids, status=np.full(n, born_status, dtype=np.int8),
            age=np.ones(n, dtype=np.int64), hits=np.ones(n, dtype=np.int64),
            misses=np.zeros(n, dtype=np.int64),
        )
        return _Births(
            table=table, rejected=rejected, unassigned_no_angle=no_angle_free,
            suppressed=suppressed, suppressed_gate=suppressed_gate, positions=free[ok],
        )

    def _explained(
        self,
        group: MeasurementGroup,
        free_rows: NDArray[np.intp],
        taken_rows: NDArray[np.intp],
        outline_cov: FloatArray,
        assoc: Association,
        x_pred: FloatArray,
        p_pred: FloatArray,
        speed_mps: float,
    ) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
        """Which unassigned measurements (rows ``free_rows`` of ``group``) a vehicle tracked
        in this frame explains, by two tests, shape (F,) each:

        - outline: it fits in one vehicle outline with a measurement assigned in this frame
          (:func:`tracker.partition.fits_outline`, on the covariances without extent noise,
          since the outline already is the extent);
        - gate: it lies inside the chi-square gate (``gate_probability``, 3 dof, extent noise
          included) of a confirmed or coasting track that was assigned a measurement in this
          frame. An extended object makes several measurements per scan, any of them inside
          its gate (Gilholm and Salmond, "Spatial distribution model for tracking extended
          objects", IEE Proc. Radar, Sonar and Navigation 152(5), 2005; the measurement model
          of Granström et al. 2012), so the ones its track did not take are its own, not a
          new object's. Tentative tracks do not explain measurements: they are still vague.
        """
        cfg = self._config
        taken_rows = taken_rows[taken_rows >= 0]
        n_free = int(free_rows.shape[0])
        near_outline = np.zeros(n_free, dtype=bool)
        near_gate = np.zeros(n_free, dtype=bool)
        if taken_rows.shape[0]:
            near_outline = fits_outline(
                group.z[free_rows],
                outline_cov[free_rows],
                group.z[taken_rows],
                outline_cov[taken_rows],
                max_length_m=cfg.cluster_max_length_m,
                max_width_m=cfg.cluster_max_width_m,
                range_rate_spread_mps=cfg.cluster_range_rate_spread_mps,
                gate_sigmas=cfg.cluster_gate_sigmas,
            ).any(axis=1)
        hit = np.zeros(self._tracks.n, dtype=bool)
        hit[assoc.track_index] = True
        explaining = np.flatnonzero(hit & (self._tracks.status != _TENTATIVE))
        if explaining.shape[0]:
            pm = self._filter.predict_measurements(
                x_pred[explaining], p_pred[explaining], speed_mps, True
            )
            # (T, F, 3) innovations and covariances of every (track, measurement) pair
            y = self._filter.residual(group.z[free_rows][None], pm.z_hat[:, None], True)
            s = pm.hph[:, None] + group.covariance[free_rows][None]
            d2 = np.einsum("tki,tki->tk", y, np.linalg.solve(s, y[..., None])[..., 0])
            near_gate = np.any(d2 <= self._gate3, axis=0)
        return near_outline, near_gate

    def _commit(self, tracks: _TrackTable, time_s: float) -> None:
        """Keep ``tracks`` as the live tracks; their state arrays become read-only, shared
        by the published Track values."""
        tracks.x.setflags(write=False)
        tracks.p.setflags(write=False)
        self._tracks = tracks
        self._time_s = time_s

    @staticmethod
    def _publish(tracks: _TrackTable, time_s: float) -> tuple[Track, ...]:
        """Step 6: one immutable Track per live track, in table order (ascending id)."""
        # the arrays are read-only float64 of the right shapes: skip Track's validation
        return tuple(
            Track._trusted(
                id=int(tracks.ids[i]),
                status=_STATUS[int(tracks.status[i])],
                state=tracks.x[i],
                covariance=tracks.p[i],
                age=int(tracks.age[i]),
                hits=int(tracks.hits[i]),
                misses=int(tracks.misses[i]),
                time_s=time_s,
            )
            for i in range(tracks.n)
        )

    def _account_load(
        self,
        frame: MeasurementBatch,
        batch: MeasurementBatch,
        n_tracks_in: int,
        assoc: Association,
        tracks: _TrackTable,
        managed: _Managed,
        births: _Births,
        n_clutter: int,
    ) -> TrackerLoad:
        """The step's deterministic load counters (:class:`~tracker.types.TrackerLoad`).
        ``frame``: the frame's measurements (stationary clutter removed); ``batch``: what the
        association saw (the clusters when partitioning, else ``frame`` itself);
        ``n_clutter``: the measurements kept out as stationary clutter."""
        n_coasting = int(np.count_nonzero(tracks.status == _COASTING))
        n_tentative = int(np.count_nonzero(tracks.status == _TENTATIVE))
        return TrackerLoad(
            frame_index=self._frame_index,
            n_measurements=frame.n,
            n_measurements_no_angle=frame.no_angle.size,
            n_tentative=n_tentative,
            n_confirmed=tracks.n - n_tentative,
            n_coasting=n_coasting,
            births=births.table.n,
            deaths=len(managed.deleted),
            deaths_unconfirmed=managed.deaths_unconfirmed,
            deaths_misses=managed.deaths_misses,
            deaths_covariance=managed.deaths_covariance,
            deaths_duplicate=managed.deaths_duplicate,
            association_tracks=n_tracks_in,
            association_measurements=batch.n,
            association_size=n_tracks_in * batch.n,
            gated_pairs=assoc.gated_pairs,
            assigned_pairs=int(assoc.track_index.shape[0]),
            unassigned_no_angle=births.unassigned_no_angle,
            births_rejected_covariance=births.rejected,
            merged_measurements=frame.n - batch.n,
            births_suppressed_outline=births.suppressed,
            births_suppressed_gate=births.suppressed_gate,
            stationary_clutter=n_clutter,
        )

    # ------------------------------------------------------------------------ helpers
    @staticmethod
    def _worst_position_std(p: FloatArray) -> FloatArray:
        """Shape (T,): sqrt of the largest eigenvalue of each 2 x 2 position covariance [m]."""
        a, b, c = p[:, 0, 0], p[:, 0, 1], p[:, 1, 1]
        half_trace = 0.5 * (a + c)
        lam_max = half_trace + np.sqrt(np.maximum(0.25 * (a - c) ** 2 + b * b, 0.0))
        return np.sqrt(np.maximum(lam_max, 0.0))

    def _check_time(self, time_s: object) -> float:
        if isinstance(time_s, bool) or not isinstance(
            time_s, (int, float, np.floating, np.integer)
        ):
            raise TypeError(f"'time_s' must be a float; got {time_s!r}")
        t = float(time_s)
        if not _finite(t):
            raise ValueError(f"'time_s' must be finite; got {t!r}")
        if self._time_s is not None and not t > self._time_s:
            raise ValueError(
                f"'time_s' must be greater than the previous frame time {self._time_s!r}; "
                f"got {t!r}"
            )
        return t

    def _build_batch(
        self, measurements: Sequence[Measurement], time_s: float, speed_mps: float | None,
        *, checked: bool = False,
    ) -> tuple[MeasurementBatch, NDArray[np.intp], int]:
        """Validate the frame's measurements (not when ``checked``: the clutter branch hands
        on measurements it has validated), keep out the stationary clutter
        (:meth:`_stationary_clutter`; not when ``speed_mps`` is None) and split the rest, in
        canonical order, by kind.

        Returns the batch, for each batch position the index in the caller's sequence, and
        how many measurements were kept out as clutter. The checks are vectorised; when one
        fails, the first failing measurement (in the caller's order) is checked again field
        by field to name the field in the message.
        """
        ms = list(measurements)
        n = len(ms)
        bad_type = [] if checked else [i for i, m in enumerate(ms)
                                       if not isinstance(m, Measurement)]
        if bad_type:
            i = bad_type[0]
            raise TypeError(f"measurement {i}: expected a Measurement; got {type(ms[i]).__name__}")
        has_angle = np.fromiter((m.azimuth_rad is not None for m in ms), dtype=bool, count=n)
        scal = np.empty((n, 5))  # range, azimuth (0 when absent), range rate, time, RCS (0)
        for i, m in enumerate(ms):
            az, rcs = m.azimuth_rad, m.rcs_dbsm
            scal[i] = (m.range_m, 0.0 if az is None else az, m.range_rate_mps, m.time_s,
                       0.0 if rcs is None else rcs)
        idx3 = np.flatnonzero(has_angle)
        idx2 = np.flatnonzero(~has_angle)
        cov3 = np.stack([ms[i].covariance for i in idx3]) if idx3.size else np.zeros((0, 3, 3))
        cov2 = np.stack([ms[i].covariance for i in idx2]) if idx2.size else np.zeros((0, 2, 2))
        if not checked:
            self._check_values(ms, scal, ((cov3, idx3), (cov2, idx2)), time_s)
        if speed_mps is not None:
            clutter = self._stationary_clutter(ms, has_angle, scal, speed_mps)
            if np.any(clutter):
                kept = np.flatnonzero(~clutter)
                batch, order, _ = self._build_batch([ms[i] for i in kept], time_s, None,
                                                    checked=True)
                return batch, kept[order], int(np.count_nonzero(clutter))

        # Canonical order: with azimuth first, then by range, azimuth, range rate and the
        # covariance entries; np.lexsort takes its primary key last.
        z_az = np.where(has_angle, wrap_angle(scal[:, 1]), 0.0)
        cov_keys = np.zeros((n, 9))
        cov_keys[idx3] = cov3.reshape(-1, 9)
        cov_keys[idx2, :4] = cov2.reshape(-1, 4)
        keys = (*cov_keys.T[::-1], scal[:, 2], z_az, scal[:, 0], ~has_angle)
        order = np.lexsort(keys) if n else np.zeros(0, dtype=np.intp)
        n3 = int(idx3.size)
        o3, o2 = order[:n3], order[n3:]  # ~has_angle is the primary key
        # rows of each kind's covariance stack, in canonical order
        row3 = np.empty(n, dtype=np.intp)
        row3[idx3] = np.arange(n3)
        row2 = np.empty(n, dtype=np.intp)
        row2[idx2] = np.arange(idx2.size)
        z3 = np.column_stack([scal[o3, 0], z_az[o3], scal[o3, 2]])
        z2 = np.column_stack([scal[o2, 0], scal[o2, 2]])
        c3 = cov3[row3[o3]]
        c2 = cov2[row2[o2]]
        batch = MeasurementBatch(
            with_angle=MeasurementGroup(
                z=z3,
                covariance=0.5 * (c3 + c3.transpose(0, 2, 1)),
                index=np.arange(n3, dtype=np.intp),
                with_angle=True,
            ),
            no_angle=MeasurementGroup(
                z=z2,
                covariance=0.5 * (c2 + c2.transpose(0, 2, 1)),
                index=np.arange(n3, n, dtype=np.intp),
                with_angle=False,
            ),
            n=n,
        )
        return batch, order.astype(np.intp), 0

    @classmethod
    def _check_values(
        cls, ms: Sequence[Measurement], scal: FloatArray,
        covariances: tuple[tuple[FloatArray, NDArray[np.intp]], ...], time_s: float,
    ) -> None:
        """Raise for the first measurement (caller's order) with a non-finite value, a range
        <= 0, another frame time or a covariance that is not symmetric positive definite.
        ``scal``: (n, 5) as in :meth:`_build_batch`; ``covariances``: each kind's stack with
        the caller's indices of its rows. Vectorised; the message comes from
        :meth:`_raise_for`, which checks the one measurement field by field."""
        bad = ~np.all(np.isfinite(scal), axis=1)
        with np.errstate(invalid="ignore"):
            bad |= ~(scal[:, 0] > 0.0)
            bad |= np.abs(scal[:, 3] - time_s) > FRAME_TIME_TOLERANCE_S
        for cov, idx in covariances:
            if not idx.size:
                continue
            with np.errstate(invalid="ignore"):
                ok = np.all(np.isfinite(cov), axis=(1, 2))
                scale = np.max(np.abs(cov), axis=(1, 2))
                asym = np.max(np.abs(cov - cov.transpose(0, 2, 1)), axis=(1, 2))
                ok &= ~(asym > _SYMMETRY_RTOL * scale)
                # Sylvester's criterion: all leading principal minors > 0
                ok &= cov[:, 0, 0] > 0.0
                ok &= cov[:, 0, 0] * cov[:, 1, 1] - cov[:, 0, 1] * cov[:, 1, 0] > 0.0
                if cov.shape[1] == 3:
                    ok &= np.linalg.det(np.where(np.isfinite(cov), cov, 0.0)) > 0.0
            bad[idx[~ok]] = True
        if np.any(bad):
            i = int(np.flatnonzero(bad)[0])
            cls._raise_for(i, ms[i], time_s)

    def _stationary_clutter(
        self, ms: Sequence[Measurement], has_angle: NDArray[np.bool_], scal: FloatArray,
        speed_mps: float,
    ) -> NDArray[np.bool_]:
        """Which measurements are stationary road-side clutter, shape (n,): with an azimuth
        and an RCS, a range rate within the tolerance of a stationary point's, and an RCS
        below ``stationary_clutter_max_rcs_dbsm`` (all False when that is None). ``scal``:
        shape (n, 5), columns range [m], azimuth [rad] (0 without one), range rate [m/s],
        time [s], RCS [dBsm] (0 without one).

        A stationary point at azimuth az has range rate -u cos(az) (the measurement model
        of :mod:`tracker.models` with v = 0, ego speed u). Tolerance: max(
        ``stationary_range_rate_tol_mps``, :data:`~tracker.config.MERGED_ANGLE_SPEED_FRACTION`
        u), the second for a cell where returns of the two rails abreast merge into one ML
        angle near 0 deg and their -u cos(theta) is read at the wrong azimuth. The radar's
        lateral velocity (lever arm in a turn) is neglected, as in the measurement model; it
        adds vy sin(az), well under the tolerance inside the field of view. A weak target
        crossing the line of sight (no radial motion over ground) also looks stationary."""
        cfg = self._config
        threshold = cfg.stationary_clutter_max_rcs_dbsm
        n = len(ms)
        if threshold is None:
            return np.zeros(n, dtype=bool)
        has_rcs = np.fromiter((m.rcs_dbsm is not None for m in ms), dtype=bool, count=n)
        tolerance = max(cfg.stationary_range_rate_tol_mps,
                        MERGED_ANGLE_SPEED_FRACTION * abs(speed_mps))
        residual = scal[:, 2] + speed_mps * np.cos(scal[:, 1])
        return has_angle & has_rcs & (np.abs(residual) <= tolerance) & (scal[:, 4] < threshold)

    @staticmethod
    def _raise_for(i: int, m: Measurement, time_s: float) -> None:
        """Raise the ValueError that names the first bad field of measurement ``i``."""
        for name in ("range_m", "azimuth_rad", "range_rate_mps", "time_s", "rcs_dbsm"):
            v = getattr(m, name)
            if v is not None and not _finite(v):
                raise ValueError(f"measurement {i}: {name!r} must be finite; got {v!r}")
        if m.range_m <= 0.0:
            raise ValueError(f"measurement {i}: 'range_m' must be > 0; got {m.range_m!r}")
        if abs(m.time_s - time_s) > FRAME_TIME_TOLERANCE_S:
            raise ValueError(
                f"measurement {i}: 'time_s' must equal the frame time {time_s!r}; "
                f"got {m.time_s!r}"
            )
        cov = m.covariance
        if not np.all(np.isfinite(cov)):
            bad = tuple(int(k) for k in np.argwhere(~np.isfinite(cov))[0])
            raise ValueError(
                f"measurement {i}: 'covariance' must be finite; got {float(cov[bad])!r} at "
                f"{list(bad)}"
            )
        asym = np.abs(cov - cov.T)
        if np.any(asym > _SYMMETRY_RTOL * np.max(np.abs(cov))):
            r, c = (int(k) for k in np.unravel_index(np.argmax(asym), asym.shape))
            raise ValueError(
                f"measurement {i}: 'covariance' must be symmetric; got "
                f"C[{r}, {c}] = {float(cov[r, c])!r} and C[{c}, {r}] = {float(cov[c, r])!r}"
            )
        eig_min = float(np.linalg.eigvalsh(cov)[0])
        raise ValueError(
            f"measurement {i}: 'covariance' must be positive definite; got smallest "
            f"eigenvalue {eig_min!r}"
        )
