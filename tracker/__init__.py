"""Multi-target radar tracker: EKF on an ego-frame constant-velocity state, GNN association
with chi-square gating, M-of-N track management, per-frame load accounting, and track
metrics (GOSPA, ID switches, false tracks, fragmentations) in :mod:`tracker.metrics`.

The package knows nothing of the radar internals, the scenarios or highway-env: it takes
plain :class:`Measurement` values and returns plain :class:`Track` values.
"""

from tracker.association import GnnAssociator
from tracker.config import TrackerConfig
from tracker.errors import ConfigError
from tracker.filters import BatchedEkf
from tracker.multitarget import MultiTargetTracker
from tracker.protocols import Associator, Tracker, TrackFilter
from tracker.types import (
    EgoMotion,
    Measurement,
    StepTiming,
    Track,
    TrackerLoad,
    TrackerStepResult,
    TrackStatus,
)

__all__ = [
    "Associator",
    "BatchedEkf",
    "ConfigError",
    "EgoMotion",
    "GnnAssociator",
    "Measurement",
    "MultiTargetTracker",
    "StepTiming",
    "Track",
    "TrackFilter",
    "Tracker",
    "TrackerConfig",
    "TrackerLoad",
    "TrackerStepResult",
    "TrackStatus",
]
