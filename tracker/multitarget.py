"""The multi-target tracker: EKF + GNN + M-of-N track management, with load accounting.

One call of :meth:`MultiTargetTracker.step` per radar frame:

1. validate the frame (time, ego motion, every measurement's values) and sort the
   measurements into a canonical order, so that the result does not depend on the order
   in which the radar listed its detections;
2. predict every live track into the new ego frame (:mod:`tracker.models`);
3. gate and assign (:mod:`tracker.association`), confirmed tracks before tentative ones;
4. update the assigned tracks (batched EKF, Joseph form);
5. manage: hits and misses, M-of-N confirmation, coasting, deletion; start tentative tracks
   from unassigned measurements that have an azimuth;
6. return an immutable :class:`~tracker.types.TrackerStepResult`.

Track management rules (defaults in :mod:`tracker.config`):

* birth: every unassigned measurement with an azimuth starts a TENTATIVE track (age 1,
  hits 1), unless its converted position std already exceeds ``max_position_std_m``.
  Measurements without azimuth never start a track;
* confirmation: a tentative track becomes CONFIRMED when it has ``confirm_hits`` (M) hits
  within its first ``confirm_window`` (N) frames; it is deleted as soon as it can no longer
  get there (``hits + (N - age) < M``);
* coasting: a confirmed track without a measurement in this frame is COASTING (predicted
  only); a hit makes it CONFIRMED again;
* deletion: a confirmed track after ``delete_misses`` consecutive misses; any track whose
  position std along its worst axis exceeds ``max_position_std_m``. A track that meets
  several rules counts under the first of: unconfirmed, misses, covariance;
* IDs: 1, 2, 3, ... in birth order (births of a frame in canonical measurement order);
  never reused within one tracker's life.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from tracker.association import GnnAssociator, MeasurementBatch, MeasurementGroup
from tracker.config import TrackerConfig
from tracker.filters import BatchedEkf
from tracker.models import wrap_angle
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
        self._x = np.zeros((0, 4))
        self._p = np.zeros((0, 4, 4))
        self._ids = np.zeros(0, dtype=np.int64)
        self._status = np.zeros(0, dtype=np.int8)
        self._age = np.zeros(0, dtype=np.int64)
        self._hits = np.zeros(0, dtype=np.int64)
        self._misses = np.zeros(0, dtype=np.int64)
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
        """Process one radar frame.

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
        time_s = self._check_time(time_s)
        if not isinstance(ego_motion, EgoMotion):
            raise TypeError(f"'ego_motion' must be an EgoMotion; got {type(ego_motion).__name__}")
        batch, caller_index = self._build_batch(measurements, time_s)
        speed = ego_motion.speed_mps
        cfg = self._config

        # 2. predict
        t0 = time.perf_counter()
        if self._time_s is not None and self._x.shape[0] > 0:
            x, p = self._filter.predict(self._x, self._p, time_s - self._time_s, ego_motion)
        else:
            x, p = self._x.copy(), self._p.copy()
        n_tracks = x.shape[0]
        ids_start = self._ids  # the association indexes the tracks alive at the start

        # 3. associate
        t1 = time.perf_counter()
        # confirmed and coasting tracks are served before tentative ones
        assoc = self._associator.associate(
            x, p, batch, speed, priority=(self._status != _TENTATIVE).astype(np.int8)
        )

        # 4. update, per measurement kind
        t2 = time.perf_counter()
        assigned = np.zeros(n_tracks, dtype=bool)
        assigned[assoc.track_index] = True
        used = np.zeros(batch.n, dtype=bool)
        used[assoc.measurement_index] = True
        if assoc.track_index.shape[0]:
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
                    x[ti], p[ti], group.z[gi], group.covariance[gi], speed, group.with_angle
                )

        # 5. manage
        t3 = time.perf_counter()
        age = self._age + 1
        hits = self._hits + assigned
        misses = np.where(assigned, 0, self._misses + 1)
        status = self._status.copy()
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
        dead_idx = np.flatnonzero(dead)
        x_dead, p_dead = x[dead_idx], p[dead_idx]  # fancy indexing copies
        x_dead.setflags(write=False)
        p_dead.setflags(write=False)
        deleted = tuple(
            Track._trusted(
                id=int(self._ids[i]),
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
        x, p = x[keep], p[keep]
        ids, status = self._ids[keep], status[keep]
        age, hits, misses = age[keep], hits[keep], misses[keep]

        # births from unassigned measurements with azimuth (canonical order)
        free = batch.with_angle.index[~used[batch.with_angle.index]]
        births_rejected = 0
        n_births = 0
        if free.shape[0]:
            row_of = np.full(batch.n, -1, dtype=np.intp)
            row_of[batch.with_angle.index] = np.arange(batch.with_angle.size)
            rows = row_of[free]
            xb, pb = self._filter.initiate(
                batch.with_angle.z[rows], batch.with_angle.covariance[rows], speed
            )
            ok = self._worst_position_std(pb) <= cfg.max_position_std_m
            births_rejected = int(np.count_nonzero(~ok))
            xb, pb = xb[ok], pb[ok]
            n_births = int(xb.shape[0])
            new_ids = np.arange(self._next_id, self._next_id + n_births, dtype=np.int64)
            self._next_id += n_births
            x = np.concatenate([x, xb])
            p = np.concatenate([p, pb])
            ids = np.concatenate([ids, new_ids])
            born_status = _CONFIRMED if m_hits <= 1 else _TENTATIVE
            status = np.concatenate([status, np.full(n_births, born_status, dtype=np.int8)])
            age = np.concatenate([age, np.ones(n_births, dtype=np.int64)])
            hits = np.concatenate([hits, np.ones(n_births, dtype=np.int64)])
            misses = np.concatenate([misses, np.zeros(n_births, dtype=np.int64)])
        no_angle_free = int(np.count_nonzero(~used[batch.no_angle.index]))

        # publish: the arrays become read-only and are shared by the Track values
        x.setflags(write=False)
        p.setflags(write=False)
        self._x, self._p, self._ids, self._status = x, p, ids, status
        self._age, self._hits, self._misses = age, hits, misses
        self._time_s = time_s
        # the arrays are read-only float64 of the right shapes: skip Track's validation
        tracks = tuple(
            Track._trusted(
                id=int(ids[i]),
                status=_STATUS[int(status[i])],
                state=x[i],
                covariance=p[i],
                age=int(age[i]),
                hits=int(hits[i]),
                misses=int(misses[i]),
                time_s=time_s,
            )
            for i in range(ids.shape[0])
        )
        assignments = tuple(
            (int(ids_start[t]), int(caller_index[m]))
            for t, m in zip(assoc.track_index, assoc.measurement_index, strict=True)
        )
        n_coasting = int(np.count_nonzero(status == _COASTING))
        n_tentative = int(np.count_nonzero(status == _TENTATIVE))
        load = TrackerLoad(
            frame_index=self._frame_index,
            n_measurements=batch.n,
            n_measurements_no_angle=batch.no_angle.size,
            n_tentative=n_tentative,
            n_confirmed=int(ids.shape[0]) - n_tentative,
            n_coasting=n_coasting,
            births=n_births,
            deaths=int(np.count_nonzero(dead)),
            deaths_unconfirmed=int(np.count_nonzero(die_unconfirmed)),
            deaths_misses=int(np.count_nonzero(die_misses)),
            deaths_covariance=int(np.count_nonzero(die_cov)),
            association_tracks=n_tracks,
            association_measurements=batch.n,
            association_size=n_tracks * batch.n,
            gated_pairs=assoc.gated_pairs,
            assigned_pairs=int(assoc.track_index.shape[0]),
            unassigned_no_angle=no_angle_free,
            births_rejected_covariance=births_rejected,
        )
        self._frame_index += 1
        t4 = time.perf_counter()
        timing = StepTiming(
            wall_s=t4 - t_start,
            predict_s=t1 - t0,
            associate_s=t2 - t1,
            update_s=t3 - t2,
            manage_s=t4 - t3,
        )
        return TrackerStepResult(
            time_s=time_s,
            tracks=tracks,
            deleted=deleted,
            assignments=assignments,
            load=load,
            timing=timing,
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
        self, measurements: Sequence[Measurement], time_s: float
    ) -> tuple[MeasurementBatch, NDArray[np.intp]]:
        """Validate the frame's measurements and split them, in canonical order, by kind.

        Returns the batch and, for each batch position, the index in the caller's sequence.
        The checks are vectorised; when one fails, the first failing measurement (in the
        caller's order) is checked again field by field to name the field in the message.
        """
        ms = list(measurements)
        n = len(ms)
        for i, m in enumerate(ms):
            if not isinstance(m, Measurement):
                raise TypeError(f"measurement {i}: expected a Measurement; got {type(m).__name__}")
        has_angle = np.fromiter((m.azimuth_rad is not None for m in ms), dtype=bool, count=n)
        scal = np.empty((n, 4))  # range, azimuth (0 when absent), range rate, time
        for i, m in enumerate(ms):
            az = m.azimuth_rad
            scal[i] = (m.range_m, 0.0 if az is None else az, m.range_rate_mps, m.time_s)
        idx3 = np.flatnonzero(has_angle)
        idx2 = np.flatnonzero(~has_angle)
        cov3 = np.stack([ms[i].covariance for i in idx3]) if idx3.size else np.zeros((0, 3, 3))
        cov2 = np.stack([ms[i].covariance for i in idx2]) if idx2.size else np.zeros((0, 2, 2))
        bad = ~np.all(np.isfinite(scal), axis=1)
        with np.errstate(invalid="ignore"):
            bad |= ~(scal[:, 0] > 0.0)
            bad |= np.abs(scal[:, 3] - time_s) > FRAME_TIME_TOLERANCE_S
        for cov, idx in ((cov3, idx3), (cov2, idx2)):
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
            self._raise_for(i, ms[i], time_s)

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
        return batch, order.astype(np.intp)

    @staticmethod
    def _raise_for(i: int, m: Measurement, time_s: float) -> None:
        """Raise the ValueError that names the first bad field of measurement ``i``."""
        for name in ("range_m", "azimuth_rad", "range_rate_mps", "time_s"):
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
