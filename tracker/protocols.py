"""Component protocols (Stone Soup style): what the tracker needs from its parts.

:class:`tracker.MultiTargetTracker` is wired from a filter and an associator passed to its
constructor; these protocols say what a replacement must provide. Shapes as in
:mod:`tracker.filters`.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from tracker.types import EgoMotion, Measurement, TrackerStepResult

if TYPE_CHECKING:
    from tracker.association import Association, MeasurementBatch
    from tracker.filters import PredictedMeasurements

__all__ = ["Associator", "TrackFilter", "Tracker"]

FloatArray = NDArray[np.float64]


@runtime_checkable
class Tracker(Protocol):
    """A multi-target tracker fed one radar frame at a time."""

    def step(
        self, measurements: Sequence[Measurement], time_s: float, ego_motion: EgoMotion
    ) -> TrackerStepResult:
        """Process one frame taken at ``time_s`` [s]; ``ego_motion`` covers the interval
        since the previous frame. Returns an immutable result."""
        ...


class TrackFilter(Protocol):
    """A batched filter over the 4-state ``[x, y, vx, vy]``."""

    def initiate(
        self, z: FloatArray, covariance: FloatArray, ego_speed_mps: float
    ) -> tuple[FloatArray, FloatArray]:
        """(B, 3) polar measurements and (B, 3, 3) covariances -> (B, 4), (B, 4, 4)."""
        ...

    def predict(
        self, state: FloatArray, covariance: FloatArray, dt_s: float, ego_motion: EgoMotion
    ) -> tuple[FloatArray, FloatArray]:
        """(T, 4), (T, 4, 4) -> predicted (T, 4), (T, 4, 4) in the new ego frame."""
        ...

    def predict_measurements(
        self, state: FloatArray, covariance: FloatArray, ego_speed_mps: float, with_angle: bool
    ) -> PredictedMeasurements:
        """Predicted measurements, Jacobians and H P Hᵀ of T tracks."""
        ...

    def residual(self, z: FloatArray, z_hat: FloatArray, with_angle: bool) -> FloatArray:
        """Innovation (..., m), azimuth wrapped."""
        ...

    def update(
        self,
        state: FloatArray,
        covariance: FloatArray,
        z: FloatArray,
        meas_cov: FloatArray,
        ego_speed_mps: float,
        with_angle: bool,
    ) -> tuple[FloatArray, FloatArray]:
        """Update K (track, measurement) pairs: (K, 4), (K, 4, 4), (K, m), (K, m, m)."""
        ...


class Associator(Protocol):
    """Assigns measurements to predicted tracks."""

    def associate(
        self,
        state: FloatArray,
        covariance: FloatArray,
        batch: MeasurementBatch,
        ego_speed_mps: float,
        priority: NDArray[np.integer] | None = None,
    ) -> Association:
        """(T, 4), (T, 4, 4) predicted tracks and a frame's measurements -> pairs; tracks of
        higher ``priority`` (T,) are served first."""
        ...
