"""Track metrics: GOSPA per frame, ID switches, false tracks and fragmentations.

Truth and estimates are given per frame as mappings ``key -> (x_m, y_m)`` in the ego frame:
truth keyed by object id, estimates by track id (normally the confirmed tracks, see
:func:`estimates_from_tracks`). Nothing here knows where the truth came from.

GOSPA (Rahmathullah, García-Fernández and Svensson, "Generalized optimal sub-pattern
assignment metric", FUSION 2017) with alpha = 2, cut-off c [m] and order p. For truth set X
(|X| = m) and estimates Y (|Y| = n)::

    GOSPA^p = min over partial assignments g of
              sum_{(i, j) in g} d(x_i, y_j)^p + c^p / 2 * (m + n - 2 |g|)

which is minimised by ``linear_sum_assignment`` on ``min(d, c)^p`` (a pair at d >= c costs
as much as leaving both unassigned). With alpha = 2 it splits into three additive parts, all
reported as p-th powers [m^p]: *localisation* ``sum d^p`` over the assigned pairs with
d < c, *missed* ``c^p / 2`` per unassigned truth, *false* ``c^p / 2`` per unassigned estimate;
``gospa_m = (localisation + missed + false)^(1/p)``. Stone Soup's ``GOSPAMetric`` reports the
same decomposition.

Track-level metrics use the per-frame GOSPA assignment (pairs with d < c) as the match
between truth objects and tracks:

* ID switch: a truth object is matched to a track other than the one it was last matched to
  (CLEAR-MOT counting; a gap in between does not reset the last match);
* fragmentation: a truth object's matched coverage is interrupted and then resumes: one
  count per run of unmatched frames that lies between two matched frames (frames where the
  object is absent from the truth are skipped, not counted as gaps);
* false track: a track that was unmatched in more than ``false_track_unmatched_fraction`` of
  the frames it appeared in (default 0.5: "not matched for most of its life").
"""

from __future__ import annotations

import math
from collections.abc import Hashable, Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment

from tracker._validate import check_float
from tracker.types import Track

__all__ = [
    "ALPHA",
    "DEFAULT_CUTOFF_M",
    "DEFAULT_ORDER_P",
    "GospaResult",
    "MetricsConfig",
    "TrackMetrics",
    "estimates_from_tracks",
    "evaluate_tracks",
    "gospa",
]

# GOSPA's alpha is fixed at 2: the only value for which the metric decomposes into
# localisation, missed and false parts.
ALPHA = 2.0
# A miss or a false track costs as much as a localisation error of c / 2^(1/p); 5 m is about
# a car length plus the angle error of a far target.
DEFAULT_CUTOFF_M = 5.0  # m
DEFAULT_ORDER_P = 2.0
DEFAULT_FALSE_TRACK_UNMATCHED_FRACTION = 0.5

Position = tuple[float, float]


@dataclass(frozen=True, kw_only=True, slots=True)
class MetricsConfig:
    """Parameters of the track metrics.

    Attributes:
        cutoff_m: GOSPA cut-off c [m], > 0.
        order_p: GOSPA order p, >= 1.
        false_track_unmatched_fraction: a track unmatched in more than this fraction of its
            frames is a false track, in [0, 1).
    """

    cutoff_m: float = DEFAULT_CUTOFF_M
    order_p: float = DEFAULT_ORDER_P
    false_track_unmatched_fraction: float = DEFAULT_FALSE_TRACK_UNMATCHED_FRACTION

    def __post_init__(self) -> None:
        name = type(self).__name__
        object.__setattr__(self, "cutoff_m", check_float(name, "cutoff_m", self.cutoff_m, low=0))
        object.__setattr__(
            self, "order_p", check_float(name, "order_p", self.order_p, low=1, low_open=False)
        )
        object.__setattr__(
            self,
            "false_track_unmatched_fraction",
            check_float(
                name,
                "false_track_unmatched_fraction",
                self.false_track_unmatched_fraction,
                low=0,
                high=1,
                low_open=False,
            ),
        )


@dataclass(frozen=True, kw_only=True, slots=True)
class GospaResult:
    """GOSPA of one frame (alpha = 2).

    Attributes:
        gospa_m: the metric [m], ``(localisation + missed + false)^(1/p)``.
        localisation: sum of d^p over assigned pairs with d < c [m^p].
        missed: ``c^p / 2`` times ``n_missed`` [m^p].
        false: ``c^p / 2`` times ``n_false`` [m^p].
        n_assigned: pairs with d < c.
        n_missed: truth objects without an estimate within c.
        n_false: estimates without a truth object within c.
        assignment: ``(truth_key, estimate_key)`` of the assigned pairs, in truth order.
    """

    gospa_m: float
    localisation: float
    missed: float
    false: float
    n_assigned: int
    n_missed: int
    n_false: int
    assignment: tuple[tuple[Hashable, Hashable], ...]


def _positions(points: Mapping[Hashable, Position], what: str) -> np.ndarray:
    arr = np.zeros((len(points), 2))
    for k, (key, xy) in enumerate(points.items()):
        try:
            x, y = (float(v) for v in xy)
        except (TypeError, ValueError) as exc:
            raise ValueError(
                f"{what} {key!r}: position must be a pair (x_m, y_m); got {xy!r}"
            ) from exc
        if not (math.isfinite(x) and math.isfinite(y)):
            raise ValueError(f"{what} {key!r}: position must be finite; got {(x, y)!r}")
        arr[k] = (x, y)
    return arr


def gospa(
    truth: Mapping[Hashable, Position],
    estimates: Mapping[Hashable, Position],
    *,
    cutoff_m: float = DEFAULT_CUTOFF_M,
    order_p: float = DEFAULT_ORDER_P,
) -> GospaResult:
    """GOSPA (alpha = 2) between truth and estimated 2-D positions of one frame.

    Args:
        truth: object id -> ``(x_m, y_m)``.
        estimates: estimate id (track id) -> ``(x_m, y_m)``.
        cutoff_m: cut-off c [m], > 0.
        order_p: order p >= 1.

    Returns:
        The metric and its decomposition; see :class:`GospaResult`.
    """
    cfg = MetricsConfig(cutoff_m=cutoff_m, order_p=order_p)
    c, p = cfg.cutoff_m, cfg.order_p
    x = _positions(truth, "truth object")
    y = _positions(estimates, "estimate")
    truth_keys = list(truth.keys())
    est_keys = list(estimates.keys())
    pairs: list[tuple[int, int]] = []
    loc = 0.0
    if x.shape[0] and y.shape[0]:
        d = np.hypot(x[:, None, 0] - y[None, :, 0], x[:, None, 1] - y[None, :, 1])
        rows, cols = linear_sum_assignment(np.minimum(d, c) ** p)
        for i, j in zip(rows, cols, strict=True):
            if d[i, j] < c:
                pairs.append((int(i), int(j)))
                loc += float(d[i, j]) ** p
    k = len(pairs)
    n_missed = x.shape[0] - k
    n_false = y.shape[0] - k
    half = c**p / ALPHA
    missed = half * n_missed
    false = half * n_false
    return GospaResult(
        gospa_m=(loc + missed + false) ** (1.0 / p),
        localisation=loc,
        missed=missed,
        false=false,
        n_assigned=k,
        n_missed=n_missed,
        n_false=n_false,
        assignment=tuple((truth_keys[i], est_keys[j]) for i, j in pairs),
    )


@dataclass(frozen=True, kw_only=True, slots=True)
class TrackMetrics:
    """Metrics of one run.

    Attributes:
        frames: per-frame GOSPA results.
        mean_gospa_m: mean of ``gospa_m`` over frames [m].
        mean_localisation, mean_missed, mean_false: means of the parts [m^p].
        id_switches: total ID switches over all truth objects.
        fragmentations: total fragmentations over all truth objects.
        false_tracks: ids of the false tracks, ascending by first appearance.
        n_tracks: distinct estimate ids seen.
        n_truth_objects: distinct truth ids seen.
    """

    frames: tuple[GospaResult, ...]
    mean_gospa_m: float
    mean_localisation: float
    mean_missed: float
    mean_false: float
    id_switches: int
    fragmentations: int
    false_tracks: tuple[Hashable, ...]
    n_tracks: int
    n_truth_objects: int


def evaluate_tracks(
    truth_frames: Sequence[Mapping[Hashable, Position]],
    estimate_frames: Sequence[Mapping[Hashable, Position]],
    config: MetricsConfig | None = None,
) -> TrackMetrics:
    """GOSPA per frame and the track-level metrics of a run (see the module docstring).

    Args:
        truth_frames: per frame, object id -> ``(x_m, y_m)`` in the ego frame.
        estimate_frames: per frame, track id -> ``(x_m, y_m)``; same length.
        config: metric parameters (defaults when omitted).
    """
    cfg = config if config is not None else MetricsConfig()
    if len(truth_frames) != len(estimate_frames):
        raise ValueError(
            f"'truth_frames' and 'estimate_frames' must have the same length; got "
            f"{len(truth_frames)} and {len(estimate_frames)}"
        )
    frames = tuple(
        gospa(t, e, cutoff_m=cfg.cutoff_m, order_p=cfg.order_p)
        for t, e in zip(truth_frames, estimate_frames, strict=True)
    )
    last_match: dict[Hashable, Hashable] = {}
    # per truth object: 0 never matched, 1 matched in its last present frame, 2 in a gap
    coverage: dict[Hashable, int] = {}
    switches = 0
    fragments = 0
    life: dict[Hashable, int] = {}
    matched: dict[Hashable, int] = {}
    truth_ids: set[Hashable] = set()
    for truth, est, res in zip(truth_frames, estimate_frames, frames, strict=True):
        match = dict(res.assignment)
        for key in est:
            life[key] = life.get(key, 0) + 1
        for tr_key in match.values():
            matched[tr_key] = matched.get(tr_key, 0) + 1
        for obj in truth:
            truth_ids.add(obj)
            tr_key = match.get(obj)
            state = coverage.get(obj, 0)
            if tr_key is None:
                if state == 1:
                    coverage[obj] = 2
                continue
            if state == 2:
                fragments += 1
            coverage[obj] = 1
            if obj in last_match and last_match[obj] != tr_key:
                switches += 1
            last_match[obj] = tr_key
    false_tracks = tuple(
        key
        for key, n in life.items()
        if (n - matched.get(key, 0)) > cfg.false_track_unmatched_fraction * n
    )
    n = len(frames)

    def mean(values: Iterable[float]) -> float:
        return float(np.mean(list(values))) if n else 0.0

    return TrackMetrics(
        frames=frames,
        mean_gospa_m=mean(f.gospa_m for f in frames),
        mean_localisation=mean(f.localisation for f in frames),
        mean_missed=mean(f.missed for f in frames),
        mean_false=mean(f.false for f in frames),
        id_switches=switches,
        fragmentations=fragments,
        false_tracks=false_tracks,
        n_tracks=len(life),
        n_truth_objects=len(truth_ids),
    )


def estimates_from_tracks(
    tracks: Iterable[Track], *, confirmed_only: bool = True
) -> dict[int, Position]:
    """Track id -> ``(x_m, y_m)`` for the metrics; by default CONFIRMED and COASTING only."""
    return {
        t.id: (float(t.state[0]), float(t.state[1]))
        for t in tracks
        if t.is_confirmed or not confirmed_only
    }
