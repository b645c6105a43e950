"""The perception policies compared by the harness, wired from the radar's stages.

===============  ============================================================================
policy           angle chain
===============  ============================================================================
``off``          the ML angle goes straight to the tracker
``verify``       the TW I470257 gate; ``recompute`` (two-source ML) on unreliable angles
``verify-drop``  the gate; ``drop`` (range and range rate only) on unreliable angles
``always``       the two-source resolver on every detection: the cost ceiling
``oracle``       no radar: the ACC follows the ground-truth lead
===============  ============================================================================
"""

from __future__ import annotations

from radar.calibration import default_verifier_config
from radar.config import RadarConfig
from radar.estimate import MlAngleEstimator
from radar.pipeline import AngleProcessor
from radar.resolve import DropResolver, TwoSourceResolver
from radar.verify import AngleVerifier, VerifierConfig

POLICIES = ("off", "verify", "verify-drop", "always", "oracle")

__all__ = ["POLICIES", "build_angle_processor"]


def build_angle_processor(policy: str, radar: RadarConfig,
                          verifier_config: VerifierConfig | None = None
                          ) -> AngleProcessor | None:
    """The angle chain of ``policy``; None for ``oracle`` (no radar)."""
    if policy not in POLICIES:
        raise ValueError(f"unknown policy {policy!r}; expected one of {', '.join(POLICIES)}")
    if policy == "oracle":
        return None
    array = radar.array
    estimator = MlAngleEstimator(array)
    common = dict(array=array, waveform=radar.waveform, estimator=estimator)
    if policy == "off":
        return AngleProcessor(**common)
    if policy == "always":
        return AngleProcessor(**common, resolver=TwoSourceResolver(array))
    verifier = AngleVerifier(array, verifier_config or default_verifier_config())
    resolver = TwoSourceResolver(array) if policy == "verify" else DropResolver(array)
    return AngleProcessor(**common, verifier=verifier, resolver=resolver)
