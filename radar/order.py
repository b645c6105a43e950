"""Model order of a split detection: one vehicle or two.

The two-source resolver (:mod:`radar.resolve`) decides its model order with a GLRT against
white noise: two sources when the second one explains significantly more of the snapshot
than the noise could. That is the right test for two point targets and the wrong one for one
car. A car is several scattering centres (:mod:`radar.scene`, ``scatterers = "extended"``):
its snapshot is not one steering vector plus noise, and at the 30-50 dB of a car at highway
ranges the mismatch is far above the noise, so the GLRT calls a lone car "two sources" in
about half of its cells. The resolver then places the second source wherever it best fits
the mismatch: on the car's other corner, outside the car with a small share of the power, as
a near-cancelling pair of large amplitudes around the car, or pinned on the edge of the
field of view (the search's constraint). Handed to the tracker, such a split is a second
object next to a lone car: false tracks and identity switches (the 30-seed acc-core study in
the README: every resolver chain worse than ``off`` on tracking in 11 of 14 scenarios).

:class:`VehicleModelOrder` adds the decision the GLRT cannot make: whether the two sources
can be two *vehicles*. A split is kept only when both hold:

1. **wider than one vehicle**: the two sources' separation across the line of sight, the
   chord ``2 r sin(|theta_1 - theta_2| / 2)`` at the detection's range ``r``, exceeds the
   extent across the line of sight of the largest vehicle outline (``max_length_m`` x
   ``max_width_m``, the same constants as the tracker's partition, 5.5 x 2.2 m), aligned with
   the boresight (the road ahead) and seen at the pair's mean bearing ``theta``:
   ``W |cos(theta)| + L |sin(theta)|``. That is the extent of the whole outline, an upper
   bound on what one range cell of it can hold (a cell of 1.8 m holds about
   ``1.8 m x tan(theta)`` of the side, 0.6 m at 19 deg), so near the edge of the field of view
   it merges more than a tighter bound would. The tracker's own outline test
   (:mod:`tracker.partition`) differs: it works on measurements of different range cells and
   adds a noise allowance;
2. **a second source with real power**: the weaker source *adds* at least
   ``min_added_share`` of the fitted power ``||P_2 r||^2`` to what the other source alone
   explains: ``(||P_2 r||^2 - |a_j^H r|^2 / N) / ||P_2 r||^2`` for the other source ``j``
   (:func:`added_power_shares`). For two well-separated sources it is the weaker's share of
   the power; for a near-cancelling pair of large amplitudes, which together model one
   source's spread, it is small, since either source alone explains almost as much.

A source pinned on the field-of-view edge is *not* treated as unlocated: a car beside the ego
at close range lies partly outside the field of view, and merging its splits put a phantom
between the twin pair on development seeds (twin-adjacent-v1, seeds 100-103: one phantom
brake with the edge test, none without it).

Otherwise the detection is one vehicle and the chain hands on what it hands for a detection
the gate calls reliable: the single-source ML angle with its CRB variance
(:class:`radar.pipeline.AngleProcessor`). The tracker's extent noise
(``TrackerConfig.cluster_extent_*``) covers where on the car that angle lies; the partition's
widening of a within-outline split (``sep^2 / 12``) no longer applies, since there is no split.
The resolver call still counts as a call.

What a merge hands on (``VehicleOrderConfig.merge``). ``"ml"`` (the default, and what every
stored ``order=vehicle`` token means): the single-source ML angle with its CRB. ``"dominant"``:
the split's stronger source (larger fitted amplitude) with its two-source CRB variance. The
single-source ML angle of several interfering scatterers glints: where they nearly cancel it
falls outside the car (angle glint of an extended target; Sherman and Barton, *Monopulse
Principles and Techniques*, 2nd ed., Artech House 2011, ch. 14), and on a true pair the split
failed to resolve it lies between the cars; the stronger source stays on one scatterer. Its
two-source variance is large where the fit is ill conditioned (a narrow merge), so the tracker
also leans less on that azimuth (a control on development seeds puts about two fifths of the
tracking gain on the variance, the rest on the angle). Measured with
``benchmarks/merge_accuracy.py`` and in closed loop in docs/angles.md, "What a merge hands
on"; not recommended (README: better tracking, a later cut-in lead).

Bias kept by a merge. The ML angle of a merged split is pulled towards the weaker source by
about the amplitude ratio ``sqrt(p / (1 - p))`` times their separation (``p`` the weaker's
power share; 0.14 at 2 %). At N = 4 (beamwidth 30 deg), noise-free, over every relative
phase, at a power share of 2 %: at most 0.33 deg at 2 deg apart, 0.80 at 5, 1.42 at 10, 1.84
at 20 and never more than 1.85 up to one beamwidth apart (5 %: 2.92 deg at 20 deg apart);
``tests/radar/test_order.py`` recomputes them. The rule's added share is not the power
share: for two sources inside a beam it is smaller (two equal sources in phase 0.2 beamwidth
apart add 3.2 % each), so these figures describe the bias, not the threshold.

Measured on cells (``benchmarks/resolver_model_order.py``, development seeds; the figures and
the choice of ``min_added_share`` are in ``docs/angles.md``, "Model order: one vehicle or
two").
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from radar.config import UniformLinearArray
from radar.errors import ConfigError, check_choice, check_real
from radar.resolve import AngleHypothesis

__all__ = ["VehicleOrderConfig", "VehicleModelOrder", "ORDERS", "MERGES", "DEFAULT_MERGE",
           "across_los_separation_m", "outline_cross_extent_m", "added_power_shares"]

# the model-order rules of a split: "glrt", the resolver's own (two point sources against
# white noise); "vehicle", the GLRT and then VehicleModelOrder
ORDERS = ("glrt", "vehicle")
# what a split the vehicle order merges hands on: "ml", the single-source ML angle with its
# CRB; "dominant", the split's stronger source with its two-source CRB (module docstring)
MERGES = ("ml", "dominant")
DEFAULT_MERGE = "ml"
# The largest vehicle outline: the tracker's constants (tracker.config
# DEFAULT_CLUSTER_MAX_LENGTH_M and DEFAULT_CLUSTER_MAX_WIDTH_M); a test pins the two equal.
DEFAULT_MAX_LENGTH_M = 5.5  # [m]
DEFAULT_MAX_WIDTH_M = 2.2  # [m]
# Chosen on development seeds (docs/angles.md, "Model order: one vehicle or two").
DEFAULT_MIN_ADDED_SHARE = 0.005


def across_los_separation_m(range_m: float, azimuth_1_rad: float,
                            azimuth_2_rad: float) -> float:
    """Separation [m] across the line of sight of two sources at one range: the chord
    2 r sin(|a1 - a2| / 2)."""
    return abs(2.0 * range_m * math.sin(0.5 * (azimuth_1_rad - azimuth_2_rad)))


def outline_cross_extent_m(bearing_rad: float, length_m: float, width_m: float) -> float:
    """Extent [m] across the line of sight of a length x width outline aligned with the
    boresight, seen at ``bearing_rad``: W |cos(bearing)| + L |sin(bearing)|."""
    return width_m * abs(math.cos(bearing_rad)) + length_m * abs(math.sin(bearing_rad))


def added_power_shares(array: UniformLinearArray, snapshot: np.ndarray, azimuth_1_rad: float,
                       azimuth_2_rad: float) -> tuple[float, float]:
    """What each of two sources adds to the fit, as a share of the two-source fitted power.

    ``snapshot``: shape (N,) complex. Returns ``(d_1, d_2)`` with
    ``d_i = (||P_2 r||^2 - |a_j^H r|^2 / N) / ||P_2 r||^2`` (``j`` the other source): the
    share of the projected power lost when source ``i`` is dropped and the other is kept at
    its angle. (0, 0) when nothing is fitted.
    """
    a = array.steering(np.array([azimuth_1_rad, azimuth_2_rad]))  # (2, N)
    n = array.n_antennas
    b = a.conj() @ snapshot  # a_i^H r, shape (2,)
    c = np.vdot(a[0], a[1])  # a_1^H a_2
    det = n * n - abs(c) ** 2
    if not det > 1e-12 * n * n:  # coincident steering vectors: one source
        return 0.0, 0.0
    # ||P_2 r||^2 = b^H G^-1 b with G = [[N, c], [c*, N]] (the 2 x 2 projection's closed form)
    p2 = float((n * (abs(b[0]) ** 2 + abs(b[1]) ** 2)
                - 2.0 * (b[0].conjugate() * c * b[1]).real) / det)
    if not p2 > 0.0:
        return 0.0, 0.0
    alone = np.abs(b) ** 2 / n  # ||P_i r||^2 of each source alone
    return (max(p2 - float(alone[1]), 0.0) / p2, max(p2 - float(alone[0]), 0.0) / p2)


@dataclass(frozen=True, kw_only=True)
class VehicleOrderConfig:
    """Parameters of :class:`VehicleModelOrder` (module docstring)."""

    max_length_m: float = DEFAULT_MAX_LENGTH_M  # [m] L of the largest vehicle outline
    max_width_m: float = DEFAULT_MAX_WIDTH_M  # [m] W of the largest vehicle outline
    min_added_share: float = DEFAULT_MIN_ADDED_SHARE  # of ||P_2 r||^2, in [0, 0.5)
    merge: str = DEFAULT_MERGE  # one of MERGES: what a merged split hands on

    def __post_init__(self) -> None:
        owner = type(self).__name__
        check_choice(owner, "merge", self.merge, MERGES)
        check_real(owner, "max_length_m", self.max_length_m, low=0.0, low_open=True)
        check_real(owner, "max_width_m", self.max_width_m, low=0.0, low_open=True)
        check_real(owner, "min_added_share", self.min_added_share, low=0.0, high=0.5,
                   high_open=True)


class VehicleModelOrder:
    """One vehicle or two for a detection the resolver split (module docstring)."""

    def __init__(self, array: UniformLinearArray,
                 config: VehicleOrderConfig | None = None) -> None:
        if not isinstance(array, UniformLinearArray):
            raise ConfigError(f"the 'array' parameter of VehicleModelOrder must be a "
                              f"UniformLinearArray; got {array!r}")
        config = VehicleOrderConfig() if config is None else config
        if not isinstance(config, VehicleOrderConfig):
            raise ConfigError(f"the 'config' parameter of VehicleModelOrder must be a "
                              f"VehicleOrderConfig; got {config!r}")
        self.array = array
        self.config = config

    def two_vehicles(self, angles: tuple[AngleHypothesis, ...], range_m: float,
                     snapshot: np.ndarray) -> bool:
        """Whether the two hypotheses of a split at ``range_m`` [m] of ``snapshot`` (N,)
        can be two vehicles (the two conditions of the module docstring). Anything but
        two finite hypotheses is False."""
        if len(angles) != 2 or not math.isfinite(range_m):
            return False
        t1, t2 = angles[0].azimuth_rad, angles[1].azimuth_rad
        if not (math.isfinite(t1) and math.isfinite(t2)):
            return False
        cfg = self.config
        extent = outline_cross_extent_m(0.5 * (t1 + t2), cfg.max_length_m, cfg.max_width_m)
        if across_los_separation_m(range_m, t1, t2) <= extent:
            return False  # 1. one outline can hold both
        return min(added_power_shares(self.array, snapshot, t1, t2)) >= cfg.min_added_share

    @staticmethod
    def dominant(angles: tuple[AngleHypothesis, ...]) -> AngleHypothesis:
        """The stronger of a split's two hypotheses (larger fitted amplitude; the first on a
        tie), with its own (two-source) variance."""
        if len(angles) != 2:
            raise ValueError(f"the 'angles' parameter of VehicleModelOrder.dominant must be "
                             f"two hypotheses; got {len(angles)}")
        return angles[1] if abs(angles[1].amplitude) > abs(angles[0].amplitude) else angles[0]

