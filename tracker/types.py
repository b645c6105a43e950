"""Plain value types that cross the tracker's boundary.

Frames and units (see ../shared/DESIGN.md):

* Ego frame, ISO 8855: x forward from the radar, y to the left, azimuth positive to the left,
  ``azimuth = atan2(y, x)``; the frame moves and turns with the ego between radar frames.
* Range rate is d(range)/dt: positive when the object recedes.
* Track state ``[x_m, y_m, vx_mps, vy_mps]``: position in the *current* ego frame and the
  object's *over-ground* velocity expressed in the current ego frame axes (so a stationary
  object has zero velocity whatever the ego does). See :mod:`tracker.models`.

Everything here is immutable. Arrays held by these values are read-only float64 copies.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "EgoMotion",
    "Measurement",
    "StepTiming",
    "Track",
    "TrackStatus",
    "TrackerLoad",
    "TrackerStepResult",
]

FloatArray = NDArray[np.float64]


def _frozen_array(value: ArrayLike, shape: tuple[int, ...], owner: str, name: str) -> FloatArray:
    """A read-only float64 array of exactly ``shape`` (copied unless already read-only)."""
    arr = np.asarray(value, dtype=np.float64)
    if arr.shape != shape:
        raise ValueError(f"{owner}: {name!r} must have shape {shape}; got {arr.shape}")
    base = arr.base
    if arr.flags.writeable or (isinstance(base, np.ndarray) and base.flags.writeable):
        arr = arr.copy()
        arr.setflags(write=False)
    return arr


class _ArrayValue:
    """Value equality and hashing for frozen dataclasses that hold numpy arrays.

    Two values are equal when every field is equal, arrays bit for bit (``np.array_equal``).
    """

    def _key(self) -> tuple[Any, ...]:
        out: list[Any] = []
        for f in fields(self):  # type: ignore[arg-type]
            if not f.compare:
                continue
            v = getattr(self, f.name)
            out.append((v.shape, v.tobytes()) if isinstance(v, np.ndarray) else v)
        return tuple(out)

    def __eq__(self, other: object) -> bool:
        if type(other) is not type(self):
            return NotImplemented
        return self._key() == other._key()  # type: ignore[attr-defined]

    def __hash__(self) -> int:
        return hash(self._key())


class TrackStatus(enum.Enum):
    """Life-cycle state of a track.

    ``TENTATIVE`` until M of its first N frames had a hit; then ``CONFIRMED``; a confirmed
    track that missed this frame is ``COASTING`` (predicted only, still reported to the ACC);
    ``DELETED`` appears only in :attr:`TrackerStepResult.deleted`.
    """

    TENTATIVE = "tentative"
    CONFIRMED = "confirmed"
    COASTING = "coasting"
    DELETED = "deleted"


@dataclass(frozen=True, kw_only=True, slots=True)
class EgoMotion:
    """Ego motion over the interval since the previous radar frame.

    Both values are taken as constant over the interval (a circular arc). ``speed_mps`` is
    also the ego's velocity ``(speed_mps, 0)`` in the ego frame at the frame time, which the
    range-rate model needs.

    Attributes:
        speed_mps: ego speed over ground [m/s] along the ego x axis.
        yaw_rate_radps: ego yaw rate [rad/s], positive turning left (counter-clockwise seen
            from above, ISO 8855).
    """

    speed_mps: float = 0.0
    yaw_rate_radps: float = 0.0

    def __post_init__(self) -> None:
        for name in ("speed_mps", "yaw_rate_radps"):
            v = getattr(self, name)
            if (
                isinstance(v, bool)
                or not isinstance(v, (int, float, np.floating, np.integer))
                or not math.isfinite(v)
            ):
                raise ValueError(f"EgoMotion: {name!r} must be a finite float; got {v!r}")
            object.__setattr__(self, name, float(v))


@dataclass(frozen=True, kw_only=True, eq=False)
class Measurement(_ArrayValue):
    """One radar detection in polar coordinates of the ego frame.

    Attributes:
        range_m: range [m] from the radar, > 0.
        azimuth_rad: azimuth [rad], ``atan2(y, x)``, positive to the left; ``None`` when the
            radar dropped an unreliable angle (the verifier's ``drop`` reaction). Values
            outside [-pi, pi) are wrapped by the tracker.
        range_rate_mps: range rate [m/s], positive receding.
        covariance: measurement noise covariance; shape (3, 3) over
            ``[range_m, azimuth_rad, range_rate_mps]`` (units m², m·rad, rad², m²/s², ...)
            when an azimuth is given, shape (2, 2) over ``[range_m, range_rate_mps]`` when
            ``azimuth_rad`` is ``None``. Must be symmetric positive definite.
        time_s: time stamp [s] of the radar frame.
        detection_id: optional grouping label, an int >= 0 or ``None`` (default). The angle
            chain may hand two azimuth hypotheses for one range-Doppler detection (a split:
            two objects in one cell); give them the same ``detection_id`` and the extended-
            object partitioning (``TrackerConfig.cluster_extended``) never merges them into
            one cluster. Ids need only be unique within a frame; ``None`` marks a
            measurement that shares its detection with no other. Ignored when clustering is
            off.
        rcs_dbsm: optional apparent radar cross-section [dBsm] of the detection (its SNR
            through the radar's link budget), or ``None`` (default: not reported). With an
            azimuth it lets the tracker tell weak stationary road-side returns from vehicles
            (``TrackerConfig.stationary_clutter_max_rcs_dbsm``); without one it is not used
            (but still checked to be finite).

    Construction checks only the structure (the covariance shape matches the presence of the
    angle). Values (finite, range > 0, covariance positive definite) are checked by
    :meth:`tracker.MultiTargetTracker.step`, which knows the measurement's index in the frame
    and names it in the message.
    """

    range_m: float
    azimuth_rad: float | None
    range_rate_mps: float
    covariance: FloatArray
    time_s: float
    detection_id: int | None = None
    rcs_dbsm: float | None = None

    def __post_init__(self) -> None:
        shape = (2, 2) if self.azimuth_rad is None else (3, 3)
        cov = np.asarray(self.covariance, dtype=np.float64)
        if cov.shape != shape:
            what = (
                "[range, range_rate] when azimuth_rad is None"
                if self.azimuth_rad is None
                else "[range, azimuth, range_rate] when azimuth_rad is given"
            )
            raise ValueError(
                f"Measurement: 'covariance' must have shape {shape} for {what}; got {cov.shape}"
            )
        cov = _frozen_array(cov, shape, "Measurement", "covariance")
        object.__setattr__(self, "covariance", cov)
        for name in ("range_m", "range_rate_mps", "time_s"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)):
                raise TypeError(f"Measurement: {name!r} must be a float; got {v!r}")
            object.__setattr__(self, name, float(v))
        az = self.azimuth_rad
        if az is not None:
            if isinstance(az, bool) or not isinstance(az, (int, float, np.floating, np.integer)):
                raise TypeError(f"Measurement: 'azimuth_rad' must be a float or None; got {az!r}")
            object.__setattr__(self, "azimuth_rad", float(az))
        did = self.detection_id
        if did is not None:
            if isinstance(did, bool) or not isinstance(did, (int, np.integer)):
                raise TypeError(
                    f"Measurement: 'detection_id' must be an int >= 0 or None; got {did!r}"
                )
            if did < 0:
                raise ValueError(
                    f"Measurement: 'detection_id' must be an int >= 0 or None; got {did!r}"
                )
            object.__setattr__(self, "detection_id", int(did))
        rcs = self.rcs_dbsm
        if rcs is not None:
            if isinstance(rcs, bool) or not isinstance(rcs, (int, float, np.floating, np.integer)):
                raise TypeError(f"Measurement: 'rcs_dbsm' must be a float or None; got {rcs!r}")
            object.__setattr__(self, "rcs_dbsm", float(rcs))

    @property
    def has_angle(self) -> bool:
        """True when the measurement carries an azimuth."""
        return self.azimuth_rad is not None

    @classmethod
    def with_std(
        cls,
        *,
        range_m: float,
        azimuth_rad: float | None,
        range_rate_mps: float,
        range_std_m: float,
        azimuth_std_rad: float | None,
        range_rate_std_mps: float,
        time_s: float,
        detection_id: int | None = None,
        rcs_dbsm: float | None = None,
    ) -> Measurement:
        """Build a measurement with a diagonal covariance from standard deviations.

        ``azimuth_std_rad`` is ignored (and may be ``None``) when ``azimuth_rad`` is ``None``.
        """
        if azimuth_rad is None:
            cov = np.diag([range_std_m**2, range_rate_std_mps**2])
        else:
            if azimuth_std_rad is None:
                raise ValueError(
                    "Measurement.with_std: 'azimuth_std_rad' is required when azimuth_rad "
                    "is given; got None"
                )
            cov = np.diag([range_std_m**2, azimuth_std_rad**2, range_rate_std_mps**2])
        return cls(
            range_m=range_m,
            azimuth_rad=azimuth_rad,
            range_rate_mps=range_rate_mps,
            covariance=cov,
            time_s=time_s,
            detection_id=detection_id,
            rcs_dbsm=rcs_dbsm,
        )


@dataclass(frozen=True, kw_only=True, eq=False)
class Track(_ArrayValue):
    """An immutable snapshot of one track after a tracker step.

    Attributes:
        id: positive integer, unique within one tracker's run and never reused.
        status: life-cycle state, see :class:`TrackStatus`.
        state: shape (4,), ``[x_m, y_m, vx_mps, vy_mps]``: position [m] in the current ego
            frame, over-ground velocity [m/s] expressed in the current ego frame axes.
        covariance: shape (4, 4), covariance of ``state`` (m², m²/s, m²/s²).
        age: frames since birth, counting the birth frame (a new track has age 1).
        hits: frames with an associated measurement, counting the birth measurement.
        misses: consecutive frames without an associated measurement, up to now.
        time_s: time [s] the state refers to.
    """

    id: int
    status: TrackStatus
    state: FloatArray
    covariance: FloatArray
    age: int
    hits: int
    misses: int
    time_s: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "state", _frozen_array(self.state, (4,), "Track", "state"))
        object.__setattr__(
            self, "covariance", _frozen_array(self.covariance, (4, 4), "Track", "covariance")
        )

    @classmethod
    def _trusted(cls, **fields_: Any) -> Track:
        """Construct without validation, for the tracker's own read-only arrays (internal)."""
        obj = object.__new__(cls)
        obj.__dict__.update(fields_)
        return obj

    @property
    def is_confirmed(self) -> bool:
        """True for CONFIRMED and COASTING tracks: the ones an ACC may act on."""
        return self.status in (TrackStatus.CONFIRMED, TrackStatus.COASTING)

    @property
    def position_m(self) -> FloatArray:
        """Shape (2,): ``[x_m, y_m]`` in the ego frame."""
        return self.state[:2]

    @property
    def velocity_mps(self) -> FloatArray:
        """Shape (2,): over-ground ``[vx_mps, vy_mps]`` in ego frame axes."""
        return self.state[2:]

    @property
    def range_m(self) -> float:
        """Range [m] of the estimated position."""
        return float(math.hypot(self.state[0], self.state[1]))

    @property
    def azimuth_rad(self) -> float:
        """Azimuth [rad] of the estimated position, ``atan2(y, x)``."""
        return float(math.atan2(self.state[1], self.state[0]))


@dataclass(frozen=True, kw_only=True, slots=True)
class TrackerLoad:
    """Deterministic per-frame load counters of one tracker step.

    Track counts are the population at the end of the step. ``n_confirmed`` counts CONFIRMED
    and COASTING tracks; ``n_coasting`` is the coasting subset.

    Attributes:
        frame_index: 0 for the first step of a run.
        n_measurements: measurements in the frame that the step worked on (those kept out
            as ``stationary_clutter`` excluded).
        n_measurements_no_angle: of which without azimuth (range and range rate only).
        n_tentative: tentative tracks after the step.
        n_confirmed: confirmed tracks (incl. coasting) after the step.
        n_coasting: confirmed tracks that missed in this frame.
        births: tracks created in this step.
        deaths: tracks deleted in this step (the sum of the ``deaths_*`` counters).
        deaths_unconfirmed: tentative tracks that could no longer reach M hits in N frames.
        deaths_misses: confirmed tracks deleted after too many consecutive misses.
        deaths_covariance: tracks deleted because their position uncertainty grew too large.
        association_tracks: tracks entering association (predicted live tracks).
        association_measurements: measurements entering association.
        association_size: ``association_tracks * association_measurements``: the number of
            track-measurement pairs the gate had to consider.
        gated_pairs: pairs inside the chi-square gate.
        assigned_pairs: pairs chosen by the assignment (updates performed).
        unassigned_no_angle: unassigned measurements without azimuth; they cannot start a
            track (the position is unknown along the range circle) and are dropped.
        births_rejected_covariance: unassigned measurements whose converted position was
            already too uncertain to start a track (see ``max_position_std_m``).
        merged_measurements: measurements absorbed into a cluster by the extended-object
            partitioning (``n_measurements - association_measurements``; 0 when it is off).
        deaths_duplicate: tracks deleted as a duplicate of a better track on one vehicle
            (:func:`tracker.partition.duplicate_tracks`; 0 when partitioning is off); also
            counted in ``deaths``.
        births_suppressed_outline: unassigned measurements that started no track because
            they fit in one vehicle outline with a measurement assigned in this frame
            (:func:`tracker.partition.fits_outline`; 0 when partitioning is off).
        births_suppressed_gate: unassigned measurements that started no track because they
            lie inside the gate of a confirmed track that took a measurement in this frame
            (and not counted under ``births_suppressed_outline``; 0 when partitioning is
            off).
        stationary_clutter: measurements kept out of the step as stationary road-side clutter
            (``TrackerConfig.stationary_clutter_max_rcs_dbsm``); not counted in
            ``n_measurements``, which is what the step worked on.
    """

    frame_index: int
    n_measurements: int
    n_measurements_no_angle: int
    n_tentative: int
    n_confirmed: int
    n_coasting: int
    births: int
    deaths: int
    deaths_unconfirmed: int
    deaths_misses: int
    deaths_covariance: int
    association_tracks: int
    association_measurements: int
    association_size: int
    gated_pairs: int
    assigned_pairs: int
    unassigned_no_angle: int
    births_rejected_covariance: int
    merged_measurements: int = 0
    deaths_duplicate: int = 0
    births_suppressed_outline: int = 0
    births_suppressed_gate: int = 0
    stationary_clutter: int = 0


@dataclass(frozen=True, kw_only=True, slots=True)
class StepTiming:
    """Wall-clock timing of one step [s] (``time.perf_counter``).

    Not deterministic: never compare these bit for bit. ``wall_s`` covers the whole step,
    including input validation and building the result.
    """

    wall_s: float
    predict_s: float
    associate_s: float
    update_s: float
    manage_s: float
    partition_s: float = 0.0  # the extended-object partitioning (0 when off)


@dataclass(frozen=True, kw_only=True)
class TrackerStepResult:
    """What one :meth:`Tracker.step` returns.

    Equality ignores ``timing``, so two runs on the same input compare equal.

    Attributes:
        time_s: frame time [s].
        tracks: live tracks after the step (tentative, confirmed, coasting), sorted by id.
        deleted: tracks deleted in this step, status DELETED, with their last state.
        assignments: ``(track_id, measurement_index)`` pairs of this frame's updates, the
            index into the caller's measurement sequence; sorted by track id.
        births: ``(track_id, measurement_index)`` of the tracks started in this frame (the
            measurement each was started from, caller's index; the leader's lowest member
            index with ``cluster_extended``); sorted by track id.
        load: deterministic load counters.
        timing: wall-clock timing (excluded from equality).
    """

    time_s: float
    tracks: tuple[Track, ...]
    deleted: tuple[Track, ...]
    assignments: tuple[tuple[int, int], ...]
    load: TrackerLoad
    timing: StepTiming = field(compare=False)
    births: tuple[tuple[int, int], ...] = ()

    @property
    def confirmed_tracks(self) -> tuple[Track, ...]:
        """CONFIRMED and COASTING tracks, sorted by id."""
        return tuple(t for t in self.tracks if t.is_confirmed)
