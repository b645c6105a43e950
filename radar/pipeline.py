"""The angle chain of one frame: ML estimate -> verify -> resolve, with its cost counted.

:class:`AngleProcessor` is wired through its constructor (Stone Soup style) from an
:class:`~radar.estimate.AngleEstimator`, an optional :class:`~radar.verify.Verifier` and an
optional :class:`~radar.resolve.Resolver`:

=====================  ==========  ==========  ================================================
mode                   verifier    resolver    angles handed on
=====================  ==========  ==========  ================================================
ML only ("off")        None        None        the ML angle, CRB variance
verify + react         given       given       ML angle when reliable, else the resolver's
resolve everything     None        given       the resolver's, on every detection
=====================  ==========  ==========  ================================================

Field of view. Real sensors report only what lies inside their field of view, but a car
beside the ego still returns a strong echo through the pattern's sidelobes. Estimating its
angle inside the FOV only would clip it to the FOV edge: a ghost that walks into the ego's
path as the car draws level. So every detection is first located by ML over the whole
unambiguous region (+-90 deg at d = lambda/2) and dropped (counted in ``outside_fov``) when
that angle lies outside the FOV; only the rest go through the angle chain.

One ML pass. With :class:`~radar.estimate.MlAngleEstimator` (anything with a ``locate``
method) the wide location and the in-FOV estimate share one grid:
:func:`radar.estimate.ml_angles_in_fov` evaluates the beamformer once on the estimator's FOV
grid extended outwards to +-90 deg by the same step, decides inside/outside from the maximum
of the whole grid (refining it only where that maximum is on or next to the FOV edge: the
refinement never leaves the neighbouring grid points), and takes the in-FOV estimate of the
kept detections from the FOV part exactly as :meth:`~radar.estimate.MlAngleEstimator.estimate`
does (same grid, same expression, same refinement). So the angle handed on for every
detection kept in the FOV is the one the two separate passes gave, bit for bit
(``tests/radar/test_pipeline.py``). What can differ is which detections are kept: the wide grid
is not the one the separate wide pass used, so where two lobes of a noisy snapshot are nearly
equal the two grids can pick different ones (1 of 58 916 random detections, at 1 dB SNR; none
of the 909 detections of 100 dense-highway-v1 frames).
Any other estimator gets the two separate passes (``ml_angles`` over +-90 deg, then its own
``estimate`` on the kept detections).

Resolver calls. The flagged detections of a frame go to the resolver in one
``resolve_many`` call when it has one (all the resolvers of :mod:`radar.resolve` do; the
results per detection are those of ``resolve``), otherwise one ``resolve`` call each.

Model order of a split. With a :class:`~radar.order.VehicleModelOrder` (``order=``), a
detection the resolver split into two sources that cannot be two vehicles (closer across the
line of sight than one vehicle outline, or a second source with almost no power: see
:mod:`radar.order`) is handed on as one: the single-source ML angle with its CRB variance, as
for a detection the gate calls reliable, or with ``VehicleOrderConfig.merge = "dominant"`` the
split's stronger source with its two-source variance. ``ProcessedFrame.splits_merged`` counts
them.

Forced reactions. ``process(frame, force_resolve=...)`` sends the listed detections (indices
into ``frame.detections``) to the resolver whatever the verifier says, as if flagged (their
verdict is still computed and reported): the harness's track memory uses it (a verdict that
lives on the track, :mod:`harness.loop.perception`); the radar knows nothing of tracks.

Measurement accuracy. Range and range rate come from interpolating a windowed DFT peak; the
CRB of a tone's frequency in bins is 3 / (2 pi^2 SNR) for a rectangular window (SNR after
integration, here the non-coherent sum of N channels). The Hann window widens the main lobe
and the estimator is not efficient, so we multiply by ``WINDOW_SIGMA_FACTOR`` and floor at
``MIN_SIGMA_BINS`` (interpolation bias of a log-parabolic fit).
"""

from __future__ import annotations

import math
import time
from collections.abc import Collection
from dataclasses import dataclass

import numpy as np

from radar.bounds import single_source_crb_rad2
from radar.config import FmcwWaveform, UniformLinearArray
from radar.estimate import AngleEstimator, ml_angles, visible_half_angle_deg
from radar.order import VehicleModelOrder
from radar.resolve import AngleHypothesis, Resolver
from radar.types import Detection, RadarFrame
from radar.verify import Verifier

__all__ = ["AngleReport", "ProcessedFrame", "AngleProcessor", "measurement_sigmas"]

WINDOW_SIGMA_FACTOR = 1.5  # Hann main lobe is 1.5x the rectangular one
MIN_SIGMA_BINS = 0.05  # [bins] floor: bias of log-parabolic peak interpolation
MIN_ANGLE_SIGMA_RAD = math.radians(0.05)  # [rad] floor on any reported angle sigma


def measurement_sigmas(detection: Detection, waveform: FmcwWaveform,
                       n_antennas: int) -> tuple[float, float]:
    """(range sigma [m], range-rate sigma [m/s]) of one detection."""
    snr_nc = max(detection.snr_linear, 1e-3) * n_antennas
    bins = max(WINDOW_SIGMA_FACTOR * math.sqrt(3.0 / (2.0 * math.pi**2 * snr_nc)), MIN_SIGMA_BINS)
    return bins * waveform.range_resolution_m, bins * waveform.velocity_resolution_mps


@dataclass(frozen=True)
class AngleReport:
    """One detection after the angle chain. ``angles`` is what the tracker gets: empty (no
    angle: range and range rate only), one, or two hypotheses (a split detection)."""

    detection_index: int
    range_m: float
    range_rate_mps: float
    range_sigma_m: float
    range_rate_sigma_mps: float
    ml_azimuth_rad: float
    k_db: float  # NaN when not verified
    angle_std_deg: float  # NaN when not verified
    reliable: bool | None  # None when not verified
    resolver_called: bool
    angles: tuple[AngleHypothesis, ...]


@dataclass(frozen=True)
class ProcessedFrame:
    """The angle chain's output for one frame and what it cost. Times are wall clock and
    never compared bit for bit."""

    time_s: float
    reports: tuple[AngleReport, ...]
    outside_fov: int  # detections located outside the field of view and not reported
    verifier_calls: int  # snapshots verified
    flagged: int  # snapshots the verifier called unreliable
    resolver_calls: int
    estimator_time_s: float
    verifier_time_s: float
    resolver_time_s: float
    forced: int = 0  # resolver calls forced by ``force_resolve`` on detections verified reliable
    splits_merged: int = 0  # splits the model order (``order``) handed on as one vehicle


class AngleProcessor:
    """ML estimate, optional verification, optional reaction, for every detection of a frame."""

    def __init__(self, *, array: UniformLinearArray, waveform: FmcwWaveform,
                 estimator: AngleEstimator, verifier: Verifier | None = None,
                 resolver: Resolver | None = None,
                 order: VehicleModelOrder | None = None) -> None:
        if verifier is not None and resolver is None:
            raise ValueError("a verifier needs a resolver to react to unreliable angles "
                             "(use DropResolver to drop them)")
        if order is not None and resolver is None:
            raise ValueError("a model order (order=) needs a resolver whose splits it decides")
        self.array = array
        self.waveform = waveform
        self.estimator = estimator
        self.verifier = verifier
        self.resolver = resolver
        self.order = order

    def _ml_hypothesis(self, azimuth: float, det: Detection) -> tuple[AngleHypothesis, ...]:
        if not math.isfinite(azimuth):
            return ()
        var = float(single_source_crb_rad2(azimuth, max(det.snr_linear, 1e-3),
                                           n_antennas=self.array.n_antennas,
                                           spacing_wavelengths=self.array.spacing_wavelengths))
        return (AngleHypothesis(azimuth, max(var, MIN_ANGLE_SIGMA_RAD**2)),)

    def _locate(self, snaps: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(indices of the detections inside the FOV, their ML azimuths [rad])."""
        fov_rad = math.radians(self.array.fov_deg)
        if snaps.shape[0] == 0:  # a frame without detections: nothing to locate
            return np.zeros(0, dtype=np.intp), np.zeros(0)
        if hasattr(self.estimator, "locate"):
            inside, ml = self.estimator.locate(snaps)
            keep = np.nonzero(inside)[0]
            return keep, ml[keep]
        d = self.array.spacing_wavelengths
        wide = ml_angles(snaps, spacing_wavelengths=d, fov_deg=visible_half_angle_deg(d))
        # NaN (broken snapshot) stays in: the verifier flags it with a reason code.
        keep = np.nonzero(~(np.abs(wide) > fov_rad))[0]
        return keep, self.estimator.estimate(snaps[keep])

    def _resolve(self, dets: list[Detection], snaps: np.ndarray, ml: np.ndarray,
                 flagged: list[int]) -> list:
        """The resolver's results for the detections ``flagged`` (indices into ``dets``)."""
        if not flagged:
            return []
        if hasattr(self.resolver, "resolve_many"):
            return list(self.resolver.resolve_many(
                snaps[flagged], ml_azimuths_rad=ml[flagged],
                noise_variances=np.array([dets[i].noise_variance for i in flagged])))
        return [self.resolver.resolve(dets[i].snapshot, ml_azimuth_rad=float(ml[i]),
                                      noise_variance=dets[i].noise_variance) for i in flagged]

    def process(self, frame: RadarFrame, *,
                force_resolve: Collection[int] = ()) -> ProcessedFrame:
        """The angle chain on every detection of ``frame``; ``force_resolve``: indices into
        ``frame.detections`` whose angle goes to the resolver whatever the verifier says
        (needs a resolver; indices of detections outside the FOV are ignored)."""
        if force_resolve and self.resolver is None:
            raise ValueError("force_resolve needs a resolver")
        n = self.array.n_antennas
        t0 = time.perf_counter()
        all_snaps = (np.stack([d.snapshot for d in frame.detections]) if frame.detections
                     else np.zeros((0, n), dtype=complex))
        keep, ml = self._locate(all_snaps)
        index = [int(i) for i in keep]
        dets = [frame.detections[i] for i in index]
        snaps = all_snaps[keep]
        t1 = time.perf_counter()
        verdict = None
        if self.verifier is not None and dets:
            extra = {}
            if getattr(self.verifier, "needs_noise_variance", False):
                # detectors that compare with the noise level (GLRT) get each cell's variance
                extra["noise_variance"] = np.array([d.noise_variance for d in dets])
            if getattr(self.verifier, "needs_snr", False):
                # SNR-aware gates (patent-snr) get each detection's estimated SNR [dB]
                extra["snr_db"] = np.array([d.snr_db for d in dets])
            verdict = self.verifier.verify(snaps, **extra)
        t2 = time.perf_counter()
        reliable = [None if verdict is None else bool(verdict.reliable[i])
                    for i in range(len(dets))]
        forced = [det_index in force_resolve for det_index in index]
        calls = [self.resolver is not None and (self.verifier is None or not ok or f)
                 for ok, f in zip(reliable, forced, strict=True)]
        flagged_idx = [i for i, c in enumerate(calls) if c]
        resolved = dict(zip(flagged_idx, self._resolve(dets, snaps, ml, flagged_idx),
                            strict=True))
        reports = []
        resolver_time = 0.0
        merged = 0
        for i, (det_index, det) in enumerate(zip(index, dets, strict=True)):
            if calls[i]:
                res = resolved[i]
                resolver_time += res.elapsed_s
                angles = res.angles
                if (self.order is not None and len(angles) == 2
                        and not self.order.two_vehicles(angles, det.range_m, snaps[i])):
                    # one vehicle (radar.order): what a reliable detection hands on, or the
                    # split's stronger source
                    angles = ((self.order.dominant(angles),)
                              if self.order.config.merge == "dominant"
                              else self._ml_hypothesis(float(ml[i]), det))
                    merged += 1
            else:
                angles = self._ml_hypothesis(float(ml[i]), det)
            sig_r, sig_rr = measurement_sigmas(det, self.waveform, n)
            reports.append(AngleReport(
                detection_index=det_index, range_m=det.range_m, range_rate_mps=det.range_rate_mps,
                range_sigma_m=sig_r, range_rate_sigma_mps=sig_rr, ml_azimuth_rad=float(ml[i]),
                k_db=math.nan if verdict is None else float(verdict.k_db[i]),
                angle_std_deg=math.nan if verdict is None else float(verdict.angle_std_deg[i]),
                reliable=reliable[i], resolver_called=calls[i], angles=angles))
        return ProcessedFrame(time_s=frame.time_s, reports=tuple(reports),
                              outside_fov=len(frame.detections) - len(dets),
                              verifier_calls=0 if verdict is None else len(dets),
                              flagged=sum(ok is False for ok in reliable),
                              resolver_calls=len(flagged_idx),
                              estimator_time_s=t1 - t0, verifier_time_s=t2 - t1,
                              resolver_time_s=resolver_time,
                              forced=sum(f and ok is not False
                                         for f, ok in zip(forced, reliable, strict=True)),
                              splits_merged=merged)
