"""Model order of a split detection: one vehicle or two.

The two-source resolver (:mod:`radar.resolve`) decides its model order with a GLRT against
white noise: two sources when the second one explains significantly more of the snapshot
than the noise could. That is the right test for two point targets and the wrong one for one
car. A car is several scattering centres (:mod:`radar.scene`, ``scatterers = "extended"``):
its snapshot is not one steering vector plus noise, and at the 30-50 dB of a car at highway
ranges the mismatch is far above the noise, so the GLRT calls a lone car "two sources" in
about half of its cells. The resolver then places the second source wherever it best fits
the mismatch: on the car's other corner, or, as often, outside the car altogether with a
small share of the power (measured below). Handed to the tracker, such a split is a second
object next to a lone car: false tracks and identity switches (the 30-seed acc-core study in
the README: every resolver chain worse than ``off`` on tracking in 11 of 14 scenarios).

:class:`VehicleModelOrder` adds the decision the GLRT cannot make: whether the two sources
can be two *vehicles*. A split is kept only when both hold:

1. **wider than one vehicle**: the cross-range separation of the two sources,
   ``r |sin(theta_1) - sin(theta_2)|`` at the detection's range ``r``, exceeds the extent of
   the largest vehicle outline (``max_length_m`` x ``max_width_m``, the tracker's, 5.5 x
   2.2 m) across the line of sight at the pair's mean bearing ``theta``,
   ``W |cos(theta)| + L |sin(theta)|`` (a vehicle aligned with the sensor's boresight, the
   road ahead). Two sources inside that extent may be the corners of one car, and the
   tracker's measurement model already spreads one car's returns over its outline
   (``TrackerConfig.cluster_extent_*``);
2. **a second source with real power**: the weaker source carries at least
   ``min_weaker_share`` of the two sources' fitted power ``|s_1|^2 + |s_2|^2``. Below it the
   single-source ML angle is already the strong source's: the ML angle of two sources inside a
   beam is pulled towards the weak one by about its power share times their separation
   (``0.02 x`` one beamwidth of 29 deg is 0.6 deg at N = 4), and beyond a beam it locks onto
   the strong one.

Otherwise the detection is one vehicle and the chain hands on what it hands for a detection
the gate calls reliable: the single-source ML angle with its CRB variance
(:class:`radar.pipeline.AngleProcessor`). The resolver call still counts as a call.

Measured (``.venv/bin/python benchmarks/resolver_model_order.py``; policy ``off`` runs of 12
library scenarios, development seeds 100-103, 400 frames; every detection resolved offline
with :class:`~radar.resolve.TwoSourceResolver`; the figures and the choice of
``min_weaker_share`` are in ``docs/angles.md``, "Model order: one vehicle or two").
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from radar.errors import ConfigError, check_real
from radar.resolve import AngleHypothesis

__all__ = ["VehicleOrderConfig", "VehicleModelOrder", "ORDERS", "cross_range_separation_m",
           "outline_cross_extent_m", "weaker_share"]

# the model-order rules of a split: "glrt", the resolver's own (two point sources against
# white noise); "vehicle", the GLRT and then VehicleModelOrder
ORDERS = ("glrt", "vehicle")
# The largest vehicle outline: the tracker's (tracker.config DEFAULT_CLUSTER_MAX_LENGTH_M and
# DEFAULT_CLUSTER_MAX_WIDTH_M), so that the radar and the tracker agree on what one vehicle
# can span; a test pins the two equal.
DEFAULT_MAX_LENGTH_M = 5.5  # [m]
DEFAULT_MAX_WIDTH_M = 2.2  # [m]
# Chosen on development seeds 100-103 (module docstring): of the grid 0, 0.01, 0.02, 0.05, 0.1
# the largest share that keeps the correctly resolved harmful overlaps split as often as the
# outline test alone (98.4 %; 0.05: 97.3 %), merging 73.9 % of single-car splits (alone: 57.4 %).
DEFAULT_MIN_WEAKER_SHARE = 0.02


def cross_range_separation_m(range_m: float, azimuth_1_rad: float,
                             azimuth_2_rad: float) -> float:
    """Separation [m] across the boresight of two sources at one range: r |sin a1 - sin a2|."""
    return abs(range_m * (math.sin(azimuth_1_rad) - math.sin(azimuth_2_rad)))


def outline_cross_extent_m(bearing_rad: float, length_m: float, width_m: float) -> float:
    """Extent [m] across the line of sight of a length x width outline aligned with the
    boresight, seen at ``bearing_rad``: W |cos(bearing)| + L |sin(bearing)|."""
    return width_m * abs(math.cos(bearing_rad)) + length_m * abs(math.sin(bearing_rad))


def weaker_share(a: AngleHypothesis, b: AngleHypothesis) -> float:
    """The weaker source's share of the two fitted powers |s|^2 (0 when both are zero)."""
    pa, pb = abs(a.amplitude) ** 2, abs(b.amplitude) ** 2
    total = pa + pb
    return min(pa, pb) / total if total > 0 else 0.0


@dataclass(frozen=True, kw_only=True)
class VehicleOrderConfig:
    """Parameters of :class:`VehicleModelOrder` (module docstring)."""

    max_length_m: float = DEFAULT_MAX_LENGTH_M  # [m] L of the largest vehicle outline
    max_width_m: float = DEFAULT_MAX_WIDTH_M  # [m] W of the largest vehicle outline
    min_weaker_share: float = DEFAULT_MIN_WEAKER_SHARE  # share of the fitted power, in [0, 0.5)

    def __post_init__(self) -> None:
        owner = type(self).__name__
        check_real(owner, "max_length_m", self.max_length_m, low=0.0, low_open=True)
        check_real(owner, "max_width_m", self.max_width_m, low=0.0, low_open=True)
        check_real(owner, "min_weaker_share", self.min_weaker_share, low=0.0, high=0.5,
                   high_open=True)


class VehicleModelOrder:
    """One vehicle or two for a detection the resolver split (module docstring)."""

    def __init__(self, config: VehicleOrderConfig | None = None) -> None:
        config = VehicleOrderConfig() if config is None else config
        if not isinstance(config, VehicleOrderConfig):
            raise ConfigError(f"the 'config' parameter of VehicleModelOrder must be a "
                              f"VehicleOrderConfig; got {config!r}")
        self.config = config

    def two_vehicles(self, angles: tuple[AngleHypothesis, ...], range_m: float) -> bool:
        """Whether the two hypotheses of a split at ``range_m`` [m] can be two vehicles:
        wider apart across the line of sight than one outline, and the weaker with at least
        ``min_weaker_share`` of the power. Anything but two finite hypotheses is False."""
        if len(angles) != 2 or not math.isfinite(range_m):
            return False
        a, b = angles
        if not (math.isfinite(a.azimuth_rad) and math.isfinite(b.azimuth_rad)):
            return False
        cfg = self.config
        bearing = 0.5 * (a.azimuth_rad + b.azimuth_rad)
        wide = (cross_range_separation_m(range_m, a.azimuth_rad, b.azimuth_rad)
                > outline_cross_extent_m(bearing, cfg.max_length_m, cfg.max_width_m))
        return wide and weaker_share(a, b) >= cfg.min_weaker_share
