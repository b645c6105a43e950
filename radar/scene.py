"""From object states to scatterers with a radar-equation amplitude: the point model and the
physical vehicle model.

Geometry (ego frame, ISO 8855: x forward, y left, azimuth positive to the left)
-------------------------------------------------------------------------------
Each object is a box centred at (x, y) with heading psi, length L along the heading and width
W. Its four faces are front (outward normal f = (cos psi, sin psi)), rear (-f), left
(l = (-sin psi, cos psi)) and right (-l). A face is *visible* when its outward normal points
towards the radar: n . (0 - c_face) > 0. The *projected extent* of a visible face is its length
times n . u, u the unit vector from the face centre to the radar (its width as seen across the
line of sight). The *aspect* alpha of a vehicle is the angle between its rearward axis (-f)
and the direction from it to the radar: 0 seen from straight behind, 90 deg broadside, 180 deg
head-on. A car ahead in the next lane at (x, y), heading 0, is at alpha = atan(|y| / x).

Scatterer models (``SceneModel.scatterers``)
-------------------------------------------
- ``"face"`` (default): one scatterer at the centre of the visible face with the largest
  projected extent, power weight 1, its carrier phase fixed by its range
  (phi = -4 pi R / lambda in :mod:`radar.synth`). A car ahead in the same or the next lane
  shows its rear face; a car abreast shows its side. A lone car is a perfect single source;
  two cars at equal range keep a constant relative phase for the whole run.
- ``"extended"``: the physical model, a scattering-centre representation of the vehicle in
  the manner of Buehren and Yang (reflection centres, each with its own visibility region and
  RCS as a function of aspect) and of Schuler, Becker and Wiesbeck (a few "virtual scattering
  centres, each with its own scattering characteristic"; see Sources). The centres of each
  class (:data:`CENTRES`, :class:`ScatteringCentres`) sit on the outline of the box:

  ===== ===================================================================================
  car   rear centre (plate, bumper; 0.40, cos^30 about the rear normal); rear corners (lamps,
        bumper ends; 0.25 cos^10 + 0.05 each); four wheel houses at +-0.3 L on the sides
        (0.06 cos^2 about the side normal + 0.03); the door panels at mid-side (a broadside
        flash, 6.0 cos^300, 3.9 deg half-power half-width); front centre (0.35 cos^30) and
        front corners (0.22 cos^10 + 0.05)
  truck rear doors at +-W/4 (locking bars, vertical cylinders: 0.25 cos^4 + 0.03 each); rear
        corner posts (0.17 cos^2 + 0.05); trailer axle group 2 m ahead of the rear and
        tractor axles 3 m behind the front (0.10 cos^2 + 0.05 per side); the trailer side
        wall (30 cos^1000); cab front (0.50 cos^8 + 0.05) and cab corners (0.20 cos^4 + 0.05)
  ===== ===================================================================================

  The numbers are each centre's mean RCS relative to its class's mean seen from straight
  behind, a_narrow max(cos beta, 0)^n + a_broad, beta the angle between the centre's boresight
  and the direction from the centre to the radar; a centre counts only while one of its faces
  is visible (a corner belongs to its end face and its side), and one whose mean is under
  :data:`PRUNE_FRACTION` (-30 dB) of its vehicle's total is dropped. A car seen from behind
  has 3 centres (6 on the highway, where the near side shows); 40 highway cars give about 225
  scatterers instead of 40. All share the object's velocity (no wheel micro-Doppler). Each
  centre carries a phase (below) that the synthesis sees through its range: the scatterer is
  moved along the line of sight by delta = (intrinsic offset) + (body displacement), so that
  phi = -4 pi (R + delta) / lambda; |delta| is a few mm, far below a range bin.

Mean RCS by aspect (extended model, far field)
----------------------------------------------
:func:`mean_rcs_pattern`, the sum of the centres' mean RCS (the mean over their independent
phases), in dB relative to the mean seen from straight behind; the fluctuation ratio
E[P^2] / E[P]^2 of the instantaneous RCS P (below) beside it:

  ==========  =====  =====  =====  =====  =====  =====  =====  =====  =====  =====  =====
  alpha [deg]     0     15     30     45     60     75     90    120    150    165    180
  car [dB]     0.00  -1.47  -4.39  -5.44  -5.22  -4.92   7.98  -5.22  -4.57  -1.85  -0.51
  car ratio    1.66   1.75   1.77   1.80   1.79   1.79   1.09   1.79   1.78   1.76   1.66
  truck [dB]   0.00   0.32  -0.48  -1.52  -2.39  -2.83  14.83  -3.22  -1.35   0.17   0.21
  truck ratio  1.75   1.81   1.83   1.85   1.83   1.81   1.03   1.81   1.80   1.73   1.61
  ==========  =====  =====  =====  =====  =====  =====  =====  =====  =====  =====  =====

The mean seen from straight behind is the object's ``rcs_dbsm``, or ``rcs_car_dbsm`` = 10 dBsm
for a car and ``rcs_truck_dbsm`` = 20 dBsm for a truck. Left out above: 105 and 135 deg,
-4.92 / -5.47 dB (car) and -3.11 / -2.75 dB (truck). The pattern is the same with the radar on
the vehicle's right (alpha < 0); tested at every 15 deg.

Sources, and what is not taken from them
----------------------------------------
Read in this work (abstracts and front matter only; the corpora available here hold no figure
or table of these papers):

- M. Buehren, B. Yang, "Automotive radar target list simulation based on reflection center
  representation of objects", Univ. Stuttgart: objects as a few reflection centres, each with
  its visibility region. The representation above follows it. (Their IEEE Intelligent
  Vehicles Symposium 2006 paper on the same model was not itself found here.)
- K. Schuler, D. Becker, W. Wiesbeck, "Extraction of virtual scattering centers of vehicles by
  ray-tracing simulations", IEEE Trans. Antennas Propag. 56(11), 2008,
  doi 10.1109/TAP.2008.2005436 (Ford Focus at 77 GHz, validated by measurement).
- J. Y. Silberling, J. W. Zellner, J. Kelly, J. F. Lenkeit, "Radar measurements of
  representative small light passenger vehicles", Dynamic Research Inc., DRI-TM-14-70-1,
  Dec. 2014: eight small cars, a production 77 GHz radar, five viewing angles x three ranges.
- I. Matsunami, R. Nakamura, A. Kajiwara, "RCS measurements for vehicles and pedestrian at 26
  and 79 GHz", ICSPCS 2012, doi 10.1109/ICSPCS.2012.6508004 (anechoic chamber).
- E. Bel Kamel, A. Peden, P. Pajusco, "RCS modeling and measurements for automotive radar
  applications in the W band", EuCAP 2017, pp. 2445-2449 (a conference paper, not IEEE TAP).
- W. Buller et al., "Statistical modelling of measured automotive radar reflections", I2MTC
  2013, doi 10.1109/I2MTC.2013.6555438: 25 vehicles near tail aspect at W band; a Weibull law
  fitted best (KS test). D. Belgiovane and C.-C. Chen's 2014 77 GHz paper is about pedestrians.
- 3GPP TR 38.901 V19 clause 7.9.2.1, Tables 7.9.2.1-4/-5 (vehicle), as transcribed in NIST's
  getSigmaRCS.m: a log-normal random RCS component of 3.41 dB standard deviation (an ISAC model
  below 77 GHz, used here only as a cross-check of the spread).

So **no number above is read from a measured figure**. The car's rear mean, 10 dBsm, is the
harness's long-standing default (``rcs_car_dbsm``), kept so that switching models changes the
fluctuation, not the mean SNR of a car ahead; the relative pattern (a rear sector falling by
about 5 dB at 30-75 deg, a broadside flash about 8 dB above the rear, the front about the
rear) and the truck (20 dBsm from behind, a flatter rear sector, a 15 dB side-wall flash) are
provisional engineering values. They live in :data:`CENTRES` and the table above (typed again
in tests/radar/test_vehicle_model.py), to be replaced by a measured table when one is read.
The spread is a consequence of the centres, not a fitted number: the dB standard deviation of
P is 4.9 dB for a car from behind and 5.6 dB for a truck (exponential: 5.57 dB; the 3GPP
log-normal: 3.41 dB; a Weibull fit as in Buller et al. sits between them).

A cross-check of the car's pattern, not a measurement either: the 3GPP vehicle lobes (Table
7.9.2.1-4, single scattering point, as transcribed alike in NIST's getSigmaRCS.m and NVIDIA
Sionna RT's ``rt/rcs/tr38901/parameters.py``), evaluated at horizontal incidence with the
lobe formula both codes implement, give relative to the rear: -2.1 dB at 15 deg, -6.5 dB at
30-60 deg, +6.5 dB broadside, -2.8 dB head-on, and a rear of 13.6 dBsm. The pattern above has
the same shape (-1.5, -4.4 to -5.4, +8.0, -0.5 dB) with a rear 3.6 dB lower; the 3GPP model
is an ISAC channel model whose provenance was not read here, and it has no truck.

Physics of the fluctuation (default waveform: lambda = c / 76.5 GHz = 3.919 mm)
------------------------------------------------------------------------------
A vehicle's return is the coherent sum S = sum_s sqrt(sigma_s) exp(-j k (R_s + delta_s)),
k = 4 pi / lambda = 3207 rad/m (two way); P = |S|^2 is its instantaneous RCS
(:func:`vehicle_returns`). What decides the statistics is how fast the path differences
k (R_s - R_r) change, within one chirp sequence and between frames.

1. *Within a frame the return is coherent.* The sequence lasts M Tc = 128 x 19 us = 2.43 ms.
   Body motion (item 3) moves a centre by about 15 mm/s relative to the others: 0.04 mm, 0.12
   rad, in 2.43 ms (a Doppler offset of 8 Hz against the 411 Hz bin). The aspect (item 2)
   turns by 14 urad for the twin pair and by up to 0.2 mrad for a close cut-in, a phase ramp
   of at most 0.6 rad across a 2 m rear, i.e. a Doppler spread under 0.1 bin, which is not
   modelled (all centres share the object's velocity). So one phase per centre and frame,
   constant over the chirps, holds to 0.1-0.6 rad: the model applies one delta per centre
   per frame.
2. *Geometry turns the phases with the aspect.* A centre at transverse offset t (across the
   line of sight) moves radially by t d_alpha when the aspect changes by d_alpha. Over
   independent intrinsic phases the return's correlation is
   rho(d_alpha) = sum_s sqrt(p_s p_s') exp(j k t_s d_alpha) / sqrt(sum p sum p'): a continuum
   of extent L decorrelates at d_alpha = lambda / (2 L); the car from behind (0.4, 0.3, 0.3 at
   t = 0, +-W/2) has rho = 0.4 + 0.6 cos(2 pi W d_alpha / lambda), -0.2 at lambda / (2 W) =
   0.98 mrad (0.056 deg) for W = 2 m and 1 again at lambda / W (tested, car and truck). The
   line of sight to a car at (x, y) turns at (x v_y - y v_x) / R^2 plus its yaw rate: the
   twin pair of twin-adjacent-v1 (x = 55-75 m, y = +-4 m, closing at 6 m/s) turns by 0.28-0.39
   mrad per 50 ms frame; a car in the next lane 20 m ahead closing at 5 m/s by 2.1 mrad; a lead
   car straight ahead at constant gap by nothing. With the centres' exact ranges the
   geometric one-frame correlation of each twin is 0.83 / 0.71 / 0.47 at 75 / 65 / 55 m.
3. *Body motion turns them in any geometry.* Primary ride (heave, pitch, roll of the sprung
   mass) lies at 0.5-5 Hz, secondary ride at 5-25 Hz (Guastadisegni et al., "Ride analysis
   tools for passenger cars", Vehicle System Dynamics 62(7), 2024, Sec. 1). Taking a body
   acceleration of 0.3 m/s^2 rms at 1.2 Hz (the order of ISO 2631-1's "not uncomfortable"
   0.315 m/s^2; an assumption, not a measurement read here): heave velocity 40 mm/s, pitch
   rate about 0.03 rad/s over a 2.7 m wheelbase; two centres 0.3-0.5 m apart in height then
   move 0.44-0.74 mm apart along the line of sight in 50 ms, 1.4-2.4 rad of phase (vertical
   motion itself reaches the radar only through the elevation, 1-2 %). Yaw corrections of lane
   keeping add a fraction of that across the width. The model draws each centre's
   displacement afresh every frame, N(0, sigma_b^2) with sigma_b = ``body_motion_rms_mm`` =
   0.5 mm, independently across centres: a frame-to-frame increment of 0.71 mm rms, 2.3 rad.
   A centre's phasor then keeps g = exp(-(k sigma_b)^2 / 2) = 0.28 of its mean and consecutive
   frames keep c = g^2 = exp(-(k sigma_b)^2) = 0.077 of their correlation (tested with 0, 0.2
   and 0.5 mm: 1, 0.66, 0.077). Drawing a fresh value per frame is a stateless stand-in for a
   process whose phase increments over one frame period exceed about 2 rad; at frame rates
   much above 20 Hz (increments scale with the period) it overstates the decorrelation.
4. *The fluctuation law follows from the centres.* With independent uniform phases,
   E[P] = sum p_s and E[P^2] / E[P]^2 = 2 - sum p_s^2 / (sum p_s)^2: 2 (exponential, Swerling
   1 scan to scan) for many comparable centres, 1 for a single one. The car from behind has
   three comparable centres in one range cell (1.66; 6 % of frames more than 10 dB below the
   mean), 1.75-1.80 at 15-75 deg; broadside the door flash dominates and the law is Rician
   (1.09, close to a chi-square law of 2m = 22 degrees of freedom, 1 + 1/m = 1.09, where
   Swerling 3 has m = 2 and 1.5); the truck from behind has four (1.75). Pooled over vehicles
   and frames these hold exactly (tested: second moments, and KS against direct phasor sums;
   an exponential is rejected broadside). Per vehicle the residual coherence c shifts its
   mean by 6 % rms (15 % at most) for the car from behind.
5. *A twin pair's relative phase.* For two cars at equal range the relative phasor
   z = S_L S_R* has E[z_t z*_{t+1}] / E|z|^2 = rho_L conj(rho_R): the face model keeps |z| and
   arg z constant for the whole run; with frozen bodies (``body_motion_rms_mm = 0``) geometry
   alone leaves 0.70 / 0.51 / 0.22 of the correlation per frame at 75 / 65 / 55 m; with the
   default body motion that is multiplied by c^2 = 0.006, so whether the gate sees the pair
   is decided afresh every frame, as on a road (tested).

Randomness and per-vehicle constants
------------------------------------
- Intrinsic phase (per vehicle, constant): each centre's reflection phase 2 pi u, with u the
  splitmix64 hash of (object id, centre index) mapped to [0, 1) (:func:`intrinsic_offsets_m`);
  no state, no rng: the same id always has the same phases, whatever the frame or the other
  objects, and different ids are independent (tested uniform and uncorrelated).
- Per frame, from the ``rng`` passed in (:func:`build_scene`): extended with
  ``body_motion_rms_mm > 0``: O x :data:`MAX_CENTRES` (13) standard normals, object-major, for
  every centre of every object whether visible or not; face with ``swerling="swerling1"``: one
  exponential per object. Without an ``rng`` the face model has its mean RCS and the extended
  model a frozen body (a single realisation, not a mean).

Radar equation
--------------
Per-sample SNR (noise bandwidth of one complex sample is fs = Ns / Tc):

    SNR_1 = Pt Gt Gr lambda^2 sigma / ((4 pi)^3 R^4 k T0 F fs L_sys)

and the per-channel SNR in the range-Doppler cell, for a scatterer on a bin centre, is
``SNR_1 * Ns * M * eta_r * eta_d`` (:func:`cell_snr`), eta the window processing gains of
:mod:`radar.windows`. With the default config a 10 dBsm target at 100 m gives
**26.2 dB** per channel in its cell (:func:`reference_snr_db`; -15.4 dB per sample, +45.2 dB
coherent integration over 256 x 128 samples, -3.5 dB for the two Hann windows). A scatterer
between bins loses up to 1.4 dB per axis to Hann scalloping.

The synthesis works in units where one ADC sample of noise has E|n|^2 = 1, so a scatterer's
complex amplitude is a_s = sqrt(w_s SNR_1(R_s, sigma) * fluctuation * occlusion * G(theta_s)),
w_s its power weight and G the two-way antenna pattern (:func:`radar.config.antenna_power_gain`).

RCS and fluctuation
-------------------
sigma is the object's ``rcs_dbsm``, or the scene model's default for its ``vehicle_class``
(``rcs_car_dbsm`` 10 dBsm, ``rcs_truck_dbsm`` 20 dBsm) when it has none: the whole RCS of the
face model, the mean from straight behind of the extended model. ``swerling="swerling1"``
(face model only): the object's whole RCS is scaled by one exponential draw (mean 1) per
object and frame, a point target whose power but not phase fluctuates; the extended model
fluctuates physically and refuses it (:class:`radar.config.SceneModel`).

Occlusion
---------
The segment from the radar (origin) to a scatterer that crosses the interior of another
object's box loses ``SceneModel.occlusion_loss_db`` (15 dB) of power per crossed box, added in
dB (two cars in the way: 30 dB). The scatterer's own box never occludes it; touching a box's
edge is not crossing it. There is no diffraction and no ground clutter; road-side rails (their
posts' clutter and the vehicles' multipath ghosts) come from :mod:`radar.roadside` when
``build_scene`` is given a ``roadside``.

Kept scatterers
---------------
Scatterers behind the radar plane (x <= 0, |azimuth| >= 90 deg: no back lobe), closer than
``SceneModel.min_range_m``, or at or beyond the unambiguous range Ns dR (457 m by default:
the IF anti-alias filter removes them; they would otherwise fold back as ghosts at short range)
are dropped, as is an object whose box contains the radar. Scatterers between ``max_range_m``
and Ns dR are kept: they fall in range bins that are not processed, but their sidelobes leak
into the processed ones as they would in the real sensor. Outside the field of view a
scatterer is received through the antenna pattern's sidelobe floor.
Per scatterer: azimuth = atan2(y, x), range = hypot(x, y), radial speed =
(x vx + y vy) / range with the object's velocity relative to the radar.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from radar.config import (
    BOLTZMANN_J_PER_K,
    REFERENCE_TEMPERATURE_K,
    FmcwWaveform,
    LinkBudget,
    RadarConfig,
    SceneModel,
    antenna_power_gain,
)
from radar.errors import param_error
from radar.types import VEHICLE_CLASSES, Guardrail, ObjectState, RadarMotion
from radar.windows import processing_windows

__all__ = [
    "CENTRES",
    "MAX_CENTRES",
    "PRUNE_FRACTION",
    "ScatteringCentres",
    "SOURCE_OBJECT",
    "SOURCE_GHOST",
    "SOURCE_CLUTTER",
    "Sources",
    "Scene",
    "group_sums",
    "centre_mean_rcs",
    "mean_rcs_pattern",
    "intrinsic_offsets_m",
    "scatterer_geometry",
    "occluder_counts",
    "per_sample_snr",
    "cell_snr",
    "apparent_rcs_dbsm",
    "reference_snr_db",
    "build_scene",
    "scatterer_rcs_m2",
    "vehicle_returns",
]

# Crossing length (in units of the segment) below which a line of sight only touches a box.
_TOUCH_TOLERANCE = 1e-9

# Faces in the order used everywhere below: front, rear, left, right.
_FRONT, _REAR, _LEFT, _RIGHT = 1, 2, 4, 8  # bit masks


@dataclass(frozen=True, kw_only=True)
class ScatteringCentres:
    """The scattering centres of one vehicle class (the ``extended`` model), K rows each.

    Centre k sits in the body frame (u forward, v left, origin at the box centre) at
    u = u_frac L/2 + u_abs_m, v = v_frac W/2. Its mean RCS, relative to the class's mean RCS
    seen from straight behind, is

        sigma_k(beta) = a_narrow max(cos beta, 0)^exponent + a_broad

    when one of its faces (``faces``, bit mask front 1, rear 2, left 4, right 8) is visible,
    and 0 otherwise; beta is the angle between the centre's boresight (body-frame angle
    ``boresight_deg``, 0 forward, 90 left) and the direction from the centre to the radar.
    """

    names: tuple[str, ...]
    u_frac: tuple[float, ...]
    u_abs_m: tuple[float, ...]
    v_frac: tuple[float, ...]
    boresight_deg: tuple[float, ...]
    exponent: tuple[float, ...]
    a_narrow: tuple[float, ...]
    a_broad: tuple[float, ...]
    faces: tuple[int, ...]

    def __post_init__(self) -> None:
        k = len(self.names)
        for name in ("u_frac", "u_abs_m", "v_frac", "boresight_deg", "exponent", "a_narrow",
                     "a_broad", "faces"):
            if len(getattr(self, name)) != k:
                raise ValueError(f"ScatteringCentres.{name} must have {k} entries")

    @property
    def size(self) -> int:
        return len(self.names)


def _centres(rows: Sequence[tuple]) -> ScatteringCentres:
    cols = list(zip(*rows, strict=True))
    return ScatteringCentres(names=cols[0], u_frac=cols[1], u_abs_m=cols[2], v_frac=cols[3],
                             boresight_deg=cols[4], exponent=cols[5], a_narrow=cols[6],
                             a_broad=cols[7], faces=cols[8])


_R, _F, _L, _RT = _REAR, _FRONT, _LEFT, _RIGHT
# name, u_frac, u_abs [m], v_frac, boresight [deg], exponent, a_narrow, a_broad, faces
CENTRES: dict[str, ScatteringCentres] = {
    "car": _centres([
        ("rear_centre", -1.0, 0.0, 0.0, 180.0, 30.0, 0.40, 0.00, _R),  # plate, bumper centre
        ("rear_corner_left", -1.0, 0.0, 1.0, 180.0, 10.0, 0.25, 0.05, _R | _L),  # lamp, end
        ("rear_corner_right", -1.0, 0.0, -1.0, 180.0, 10.0, 0.25, 0.05, _R | _RT),
        ("wheel_rear_left", -0.6, 0.0, 1.0, 90.0, 2.0, 0.06, 0.03, _L),  # wheel house
        ("wheel_front_left", 0.6, 0.0, 1.0, 90.0, 2.0, 0.06, 0.03, _L),
        ("wheel_rear_right", -0.6, 0.0, -1.0, -90.0, 2.0, 0.06, 0.03, _RT),
        ("wheel_front_right", 0.6, 0.0, -1.0, -90.0, 2.0, 0.06, 0.03, _RT),
        ("side_left", 0.0, 0.0, 1.0, 90.0, 300.0, 6.00, 0.00, _L),  # door panels: broadside
        ("side_right", 0.0, 0.0, -1.0, -90.0, 300.0, 6.00, 0.00, _RT),
        ("front_centre", 1.0, 0.0, 0.0, 0.0, 30.0, 0.35, 0.00, _F),  # grille, plate
        ("front_corner_left", 1.0, 0.0, 1.0, 0.0, 10.0, 0.22, 0.05, _F | _L),
        ("front_corner_right", 1.0, 0.0, -1.0, 0.0, 10.0, 0.22, 0.05, _F | _RT),
    ]),
    "truck": _centres([
        ("rear_door_left", -1.0, 0.0, 0.5, 180.0, 4.0, 0.25, 0.03, _R),  # door locking bars
        ("rear_door_right", -1.0, 0.0, -0.5, 180.0, 4.0, 0.25, 0.03, _R),
        ("rear_post_left", -1.0, 0.0, 1.0, 180.0, 2.0, 0.17, 0.05, _R | _L),  # corner posts
        ("rear_post_right", -1.0, 0.0, -1.0, 180.0, 2.0, 0.17, 0.05, _R | _RT),
        ("trailer_wheels_left", -1.0, 2.0, 1.0, 90.0, 2.0, 0.10, 0.05, _L),  # axle group
        ("trailer_wheels_right", -1.0, 2.0, -1.0, -90.0, 2.0, 0.10, 0.05, _RT),
        ("tractor_wheels_left", 1.0, -3.0, 1.0, 90.0, 2.0, 0.10, 0.05, _L),
        ("tractor_wheels_right", 1.0, -3.0, -1.0, -90.0, 2.0, 0.10, 0.05, _RT),
        ("side_wall_left", -0.3, 0.0, 1.0, 90.0, 1000.0, 30.0, 0.00, _L),  # trailer wall
        ("side_wall_right", -0.3, 0.0, -1.0, -90.0, 1000.0, 30.0, 0.00, _RT),
        ("cab_front", 1.0, 0.0, 0.0, 0.0, 8.0, 0.50, 0.05, _F),
        ("cab_corner_left", 1.0, 0.0, 1.0, 0.0, 4.0, 0.20, 0.05, _F | _L),
        ("cab_corner_right", 1.0, 0.0, -1.0, 0.0, 4.0, 0.20, 0.05, _F | _RT),
    ]),
}
del _R, _F, _L, _RT
MAX_CENTRES = max(c.size for c in CENTRES.values())  # body-motion draws per object and frame
# A centre whose mean RCS is below this fraction of its vehicle's total (-30 dB) is dropped:
# it changes the vehicle's mean RCS by under 0.1 % and its power moments by less.
PRUNE_FRACTION = 1e-3

# splitmix64 (Steele, Lea, Flood, "Fast splittable pseudorandom number generators",
# OOPSLA 2014): the finaliser that turns (object id, centre index) into a uniform number.
_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)
_PHASE_TAG = np.uint64(0x5CA77E12)  # separates this use of the hash from any other


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.ascontiguousarray(a)
    a.setflags(write=False)
    return a


# Kinds of scatterer sources (radar.roadside adds the last two).
SOURCE_OBJECT = 0  # an object's direct return
SOURCE_GHOST = 1  # an object seen via a road-side rail (multipath)
SOURCE_CLUTTER = 2  # a rail's own return


@dataclass(frozen=True, kw_only=True)
class Sources:
    """What the scatterers' sources are, for truth labels only (the synthesis sums scatterers
    whatever their source). Every array has shape ``(G,)``: the source's kind
    (``SOURCE_*``), its object (index into ``Scene.object_ids``, -1 for a rail), its rail
    (index into the roadside sequence, -1 for a direct return), its path (0 direct, 1 double
    bounce, 2 mixed) and its arrival (0 along the line of sight to the object, 1 off the rail).
    """

    kind: np.ndarray  # (G,) int
    owner: np.ndarray  # (G,) int, -1 for a rail
    rail: np.ndarray  # (G,) int, -1 for a direct return
    path: np.ndarray  # (G,) int: 0 direct, 1 double bounce, 2 mixed
    arrival: np.ndarray  # (G,) int: 0 direct, 1 via the rail

    @property
    def n_sources(self) -> int:
        return int(self.kind.size)


@dataclass(frozen=True, kw_only=True)
class Scene:
    """The scatterers of one frame. Every array has shape ``(S,)`` except ``object_ids``
    ``(O,)``; ``owner[s]`` indexes ``object_ids`` (O counts every input object, also those
    without kept scatterers; -1 for a rail's own return).

    ``source`` and ``sources`` are set by :mod:`radar.roadside` only: ``source[s]`` indexes
    ``sources``; None means that every scatterer is its owner's direct return (source = owner).
    """

    object_ids: np.ndarray  # (O,) int
    owner: np.ndarray  # (S,) int index into object_ids
    x_m: np.ndarray  # (S,) [m]
    y_m: np.ndarray  # (S,) [m]
    range_m: np.ndarray  # (S,) [m]
    azimuth_rad: np.ndarray  # (S,) [rad] atan2(y, x)
    range_rate_mps: np.ndarray  # (S,) [m/s] radial speed, negative when closing
    # (S,) mean RCS of the scatterer over the object's reference RCS (its rcs_dbsm): 1 for the
    # face model; for the extended model it sums, per object, to the class's mean-RCS pattern
    # at the current aspect (1 seen from straight behind); a ghost repeats its scatterer's
    # weight, a rail post has 1
    power_weight: np.ndarray
    n_occluders: np.ndarray  # (S,) int, boxes crossed by the line of sight (a ghost: box
    #                          crossings summed over its one-way legs, radar.roadside)
    snr_per_sample: np.ndarray  # (S,) linear SNR_1 incl. weight, fluctuation and occlusion
    source: np.ndarray | None = None  # (S,) int index into sources (roadside only)
    sources: Sources | None = None

    @property
    def n_objects(self) -> int:
        return int(self.object_ids.size)

    @property
    def source_index(self) -> np.ndarray:
        """Source of every scatterer, ``(S,)``: ``owner`` when there is no roadside."""
        return self.owner if self.source is None else self.source

    @property
    def n_sources(self) -> int:
        return self.n_objects if self.sources is None else self.sources.n_sources

    @property
    def n_scatterers(self) -> int:
        return int(self.range_m.size)

    @property
    def amplitude(self) -> np.ndarray:
        """a_s = sqrt(SNR_1), (S,), in units of the per-sample noise standard deviation."""
        return np.sqrt(self.snr_per_sample)


def _is_real(v: object) -> bool:
    return (not isinstance(v, bool) and isinstance(v, (int, float, np.floating, np.integer))
            and math.isfinite(v))


def group_sums(values: np.ndarray, group: np.ndarray, n_groups: int) -> np.ndarray:
    """Sums of ``values`` ``(D, S, ...)`` over the scatterers of each group along axis 1:
    ``(D, n_groups, ...)``, zero for an empty group; ``group`` ``(S,)`` in [0, n_groups).
    Scatterers are summed in their order within each group (sorted segment sums)."""
    values = np.asarray(values)
    out = np.zeros((values.shape[0], n_groups) + values.shape[2:], dtype=values.dtype)
    if values.shape[1] == 0:
        return out
    order = np.argsort(group, kind="stable")
    g = group[order]
    starts = np.flatnonzero(np.r_[True, g[1:] != g[:-1]])
    out[:, g[starts]] = np.add.reduceat(values[:, order], starts, axis=1)
    return out


def _plain_rows(objects: Sequence[ObjectState], scene_model: SceneModel
                ) -> tuple[list[tuple[float, ...]], list[int], list[int]] | None:
    """The fields of ``objects`` when every one is an :class:`ObjectState` of plain Python
    floats (a world's objects), finite, with positive sizes, an int id and a known class: the
    rows of :func:`_object_arrays`, the ids and the class indices. None when any object is
    anything else, so that :func:`_object_arrays` validates it field by field (and raises
    the error naming the field); the values are the same either way."""
    rows, ids, cls = [], [], []
    class_index = {c: i for i, c in enumerate(VEHICLE_CLASSES)}
    default_rcs: dict[str, float] = {}
    for obj in objects:
        if type(obj) is not ObjectState or type(obj.object_id) is not int:
            return None
        vc = obj.vehicle_class
        ci = class_index.get(vc) if type(vc) is str else None
        if ci is None:
            return None
        rcs = obj.rcs_dbsm
        if rcs is None:
            rcs = default_rcs.get(vc)
            if rcs is None:
                rcs = default_rcs[vc] = scene_model.default_rcs_dbsm(vc)
        row = (obj.x_m, obj.y_m, obj.vx_mps, obj.vy_mps, obj.heading_rad, obj.length_m,
               obj.width_m, rcs)
        for v in row:
            if type(v) is not float or not math.isfinite(v):
                return None
        if not (obj.length_m > 0 and obj.width_m > 0):
            return None
        rows.append(row)
        ids.append(obj.object_id)
        cls.append(ci)
    return rows, ids, cls


def _object_arrays(objects: Sequence[ObjectState],
                   scene_model: SceneModel) -> dict[str, np.ndarray]:
    """Validate the objects and stack their fields into ``(O,)`` arrays (``cls``: the index of
    the vehicle class in :data:`radar.types.VEHICLE_CLASSES`)."""
    names = ("x", "y", "vx", "vy", "heading", "length", "width", "rcs_dbsm")
    plain = _plain_rows(objects, scene_model)
    if plain is not None:  # the common case, validated in one pass
        rows, ids, cls = plain
        table = np.array(rows, dtype=float).reshape(-1, len(names))
        out = {n: table[:, i] for i, n in enumerate(names)}
        out["object_id"] = np.array(ids, dtype=np.int64)
        out["cls"] = np.array(cls, dtype=np.int64)
        return out
    rows = []
    for i, obj in enumerate(objects):
        if not isinstance(obj, ObjectState):
            raise param_error("the radar", f"objects[{i}]", "an ObjectState", obj)
        owner = f"ObjectState (object_id={obj.object_id})"
        for name in ("x_m", "y_m", "vx_mps", "vy_mps", "heading_rad"):
            if not _is_real(getattr(obj, name)):
                raise param_error(owner, name, "a finite float", getattr(obj, name))
        for name in ("length_m", "width_m"):
            v = getattr(obj, name)
            if not _is_real(v) or v <= 0:
                raise param_error(owner, name, "a finite float > 0", v)
        if not isinstance(obj.vehicle_class, str) or obj.vehicle_class not in VEHICLE_CLASSES:
            raise param_error(owner, "vehicle_class",
                              "one of " + ", ".join(repr(c) for c in VEHICLE_CLASSES),
                              obj.vehicle_class)
        rcs = (scene_model.default_rcs_dbsm(obj.vehicle_class) if obj.rcs_dbsm is None
               else obj.rcs_dbsm)
        if not _is_real(rcs):
            raise param_error(owner, "rcs_dbsm", "None or a finite float", obj.rcs_dbsm)
        if isinstance(obj.object_id, bool) or not isinstance(obj.object_id, (int, np.integer)):
            raise param_error(owner, "object_id", "an int", obj.object_id)
        rows.append((obj.x_m, obj.y_m, obj.vx_mps, obj.vy_mps, obj.heading_rad, obj.length_m,
                     obj.width_m, rcs))
    table = np.array(rows, dtype=float).reshape(-1, len(names))
    out = {n: table[:, i] for i, n in enumerate(names)}
    out["object_id"] = np.array([obj.object_id for obj in objects], dtype=np.int64)
    out["cls"] = np.array([VEHICLE_CLASSES.index(obj.vehicle_class) for obj in objects],
                          dtype=np.int64)
    return out


_TEMPLATE_FIELDS = ("u_frac", "u_abs_m", "v_frac", "boresight_deg", "exponent", "a_narrow",
                    "a_broad", "faces")
_template_cache: list = [None, None]  # [the CENTRES entries it was built from, the table]


def _class_table() -> dict[str, np.ndarray]:
    """Per class ``(C, MAX_CENTRES)`` arrays of the centres' fields, built once and rebuilt
    only when an entry of :data:`CENTRES` is replaced (``benchmarks/vehicle_gate.py`` does)."""
    entries = tuple(CENTRES[name] for name in VEHICLE_CLASSES)
    cached, table = _template_cache
    if cached is not None and all(a is b for a, b in zip(cached, entries, strict=True)):
        return table
    table = {f: np.zeros((len(VEHICLE_CLASSES), MAX_CENTRES)) for f in _TEMPLATE_FIELDS}
    for ci, cen in enumerate(entries):
        for f in _TEMPLATE_FIELDS:
            table[f][ci, :cen.size] = getattr(cen, f)
    table["faces"] = table["faces"].astype(np.int64)
    for a in table.values():
        a.setflags(write=False)
    _template_cache[:] = [entries, table]
    return table


def _template_arrays(cls: np.ndarray) -> dict[str, np.ndarray]:
    """The centres of every object's class, padded to :data:`MAX_CENTRES`: ``(O, K)`` arrays
    (padding rows have no face and are never visible)."""
    table = _class_table()
    return {f: table[f][cls] for f in _TEMPLATE_FIELDS}


def _lobe(t: dict[str, np.ndarray], cos_beta: np.ndarray) -> np.ndarray:
    """sigma_k = a_narrow max(cos beta, 0)^exponent + a_broad (visibility not applied)."""
    return t["a_narrow"] * np.maximum(cos_beta, 0.0) ** t["exponent"] + t["a_broad"]


def centre_mean_rcs(vehicle_class: str, aspect_rad: np.ndarray | float) -> np.ndarray:
    """Far-field mean RCS of each centre of ``vehicle_class`` relative to its mean RCS seen
    from straight behind, ``aspect_rad.shape + (K,)`` (0 where the centre is not visible).

    The aspect alpha is the angle between the vehicle's rearward axis and the direction to the
    radar: 0 straight behind, pi/2 broadside with the radar on the vehicle's left, pi head-on;
    negative alpha puts the radar on its right (the pattern is mirror-symmetric).
    """
    if vehicle_class not in CENTRES:
        raise ValueError(f"unknown vehicle class {vehicle_class!r}")
    alpha = np.asarray(aspect_rad, dtype=float)[..., None]
    cls = np.array([VEHICLE_CLASSES.index(vehicle_class)])
    t = {f: v[0] for f, v in _template_arrays(cls).items()}
    du, dv = -np.cos(alpha), np.sin(alpha)  # body-frame unit vector towards the radar
    bore = np.radians(t["boresight_deg"])
    cos_beta = np.cos(bore) * du + np.sin(bore) * dv
    eps = 1e-9  # a face seen exactly edge-on is not visible (sin(pi) is 1.2e-16, not 0)
    seen = (((du > eps) * _FRONT) | ((du < -eps) * _REAR) | ((dv > eps) * _LEFT)
            | ((dv < -eps) * _RIGHT))
    visible = (t["faces"] & seen) != 0
    k = CENTRES[vehicle_class].size
    return np.where(visible, _lobe(t, cos_beta), 0.0)[..., :k]


def mean_rcs_pattern(vehicle_class: str, aspect_rad: np.ndarray | float) -> np.ndarray:
    """Mean RCS of ``vehicle_class`` at ``aspect_rad`` (see :func:`centre_mean_rcs`) relative
    to its mean seen from straight behind, linear, shape of ``aspect_rad``: the sum of its
    centres' mean RCS, i.e. the mean over the centres' independent phases."""
    return centre_mean_rcs(vehicle_class, aspect_rad).sum(axis=-1)


def intrinsic_offsets_m(object_ids: np.ndarray, wavelength_m: float) -> np.ndarray:
    """Each centre's reflection phase as an equivalent radial offset in [0, lambda/2) [m],
    ``(O, MAX_CENTRES)``: a per-vehicle constant, the splitmix64 hash of (object id, centre
    index) mapped to a uniform number u and to the offset u lambda / 2 (phase 2 pi u). It needs
    no state and no rng: the same id always gets the same phases, whatever the frame, the
    object's position in the list or the other objects."""
    ids = np.asarray(object_ids, dtype=np.int64).astype(np.uint64)[:, None]
    slots = np.arange(MAX_CENTRES, dtype=np.uint64)[None, :]
    with np.errstate(over="ignore"):
        z = ids * _GOLDEN + slots * _MIX1 + _PHASE_TAG
        z = (z ^ (z >> np.uint64(30))) * _MIX1
        z = (z ^ (z >> np.uint64(27))) * _MIX2
        z = z ^ (z >> np.uint64(31))
    u = (z >> np.uint64(11)).astype(np.float64) * 2.0 ** -53
    return u * (0.5 * wavelength_m)


def _face_geometry(x_m: np.ndarray, y_m: np.ndarray, heading_rad: np.ndarray,
                   length_m: np.ndarray, width_m: np.ndarray) -> dict[str, np.ndarray]:
    """Box frames and face visibility of ``(O,)`` boxes."""
    c = np.stack([x_m, y_m], axis=-1)  # (O, 2)
    f = np.stack([np.cos(heading_rad), np.sin(heading_rad)], axis=-1)  # forward unit
    lft = np.stack([-f[:, 1], f[:, 0]], axis=-1)  # left unit
    half_l, half_w = 0.5 * length_m, 0.5 * width_m
    # faces: front, rear, left, right
    normals = np.stack([f, -f, lft, -lft], axis=1)  # (O, 4, 2)
    offsets = np.stack([half_l, half_l, half_w, half_w], axis=1)  # (O, 4)
    extents = np.stack([width_m, width_m, length_m, length_m], axis=1)  # (O, 4)
    centres = c[:, None, :] + normals * offsets[..., None]  # (O, 4, 2)
    dist = np.hypot(centres[..., 0], centres[..., 1])
    with np.errstate(invalid="ignore", divide="ignore"):
        cos_view = -np.sum(normals * centres, axis=-1) / dist  # n . u
    cos_view = np.nan_to_num(cos_view, nan=0.0)
    visible = cos_view > 0
    return {"c": c, "f": f, "lft": lft, "half_l": half_l, "half_w": half_w,
            "extents": extents, "centres": centres, "cos_view": cos_view, "visible": visible}


def _extended_geometry(g: dict[str, np.ndarray], cls: np.ndarray
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(owner, slot, sx_m, sy_m, weight)`` of the visible, unpruned centres, each ``(S,)``,
    object-major in centre order."""
    t = _template_arrays(cls)
    u = t["u_frac"] * g["half_l"][:, None] + t["u_abs_m"]  # (O, K) body frame
    v = t["v_frac"] * g["half_w"][:, None]
    f, lft = g["f"][:, None, :], g["lft"][:, None, :]
    pts = g["c"][:, None, :] + u[..., None] * f + v[..., None] * lft  # (O, K, 2)
    dist = np.hypot(pts[..., 0], pts[..., 1])
    with np.errstate(invalid="ignore", divide="ignore"):
        to_radar = -pts / dist[..., None]
    to_radar = np.nan_to_num(to_radar, nan=0.0)
    du = np.sum(to_radar * f, axis=-1)  # body-frame direction from the centre to the radar
    dv = np.sum(to_radar * lft, axis=-1)
    bore = np.radians(t["boresight_deg"])
    cos_beta = np.cos(bore) * du + np.sin(bore) * dv
    vis = g["visible"]  # (O, 4): front, rear, left, right
    seen = vis[:, 0] * _FRONT | vis[:, 1] * _REAR | vis[:, 2] * _LEFT | vis[:, 3] * _RIGHT
    visible = (t["faces"] & seen[:, None]) != 0
    weight = np.where(visible, _lobe(t, cos_beta), 0.0)
    total = weight.sum(axis=1, keepdims=True)
    keep = visible & (weight > 0) & (weight >= PRUNE_FRACTION * total)
    owner, slot = np.nonzero(keep)
    return owner, slot, pts[owner, slot, 0], pts[owner, slot, 1], weight[owner, slot]


def scatterer_geometry(x_m: np.ndarray, y_m: np.ndarray, heading_rad: np.ndarray,
                       length_m: np.ndarray, width_m: np.ndarray, mode: str, *,
                       vehicle_class: np.ndarray | None = None
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Scatterer positions of boxes, before occlusion, range limits and the centres' phase
    offsets.

    Inputs are ``(O,)`` arrays; ``vehicle_class`` ``(O,)`` holds indices into
    :data:`radar.types.VEHICLE_CLASSES` (default: all cars) and is used by ``"extended"`` only.
    Returns ``(owner, sx_m, sy_m, weight)``, each ``(S,)``: the index of the owning box, the
    scatterer position [m] and its power weight (:attr:`Scene.power_weight`). Boxes that
    contain the radar (no visible face) give no scatterer.
    """
    g = _face_geometry(x_m, y_m, heading_rad, length_m, width_m)
    c, visible = g["c"], g["visible"]
    seen = visible.any(axis=1)
    idx = np.arange(c.shape[0])
    if mode == "face":
        proj = np.where(visible, g["extents"] * g["cos_view"], -np.inf)
        face = np.argmax(proj, axis=1)
        pts = g["centres"][idx, face][:, None, :]  # (O, 1, 2)
        weights = np.ones((c.shape[0], 1))
        k = pts.shape[1]
        owner = np.repeat(idx, k)
        keep = np.repeat(seen, k)
        pts = pts.reshape(-1, 2)
        return owner[keep], pts[keep, 0], pts[keep, 1], weights.reshape(-1)[keep]
    if mode == "extended":
        cls = (np.zeros(c.shape[0], dtype=np.int64) if vehicle_class is None
               else np.asarray(vehicle_class, dtype=np.int64))
        owner, _, sx, sy, weight = _extended_geometry(g, cls)
        return owner, sx, sy, weight
    raise ValueError(f"unknown scatterer model {mode!r}")


def occluder_counts(sx_m: np.ndarray, sy_m: np.ndarray, owner: np.ndarray,
                    x_m: np.ndarray, y_m: np.ndarray, heading_rad: np.ndarray,
                    length_m: np.ndarray, width_m: np.ndarray, *,
                    start_xy_m: tuple[np.ndarray, np.ndarray] | None = None,
                    compiled: bool = True) -> np.ndarray:
    """Number of boxes (other than its own) the segment radar -> scatterer crosses, ``(S,)``.

    Scatterer inputs are ``(S,)``, box inputs ``(O,)``. Slab test in each box's frame: the
    segment a + t (b - a), t in [0, 1], crosses the box when the parameter interval inside both
    slabs is longer than 1e-9 (touching an edge or a corner does not count). ``start_xy_m``
    ``((S,), (S,))`` moves the segment's start from the radar to given points (a multipath leg,
    :mod:`radar.roadside`); an ``owner`` < 0 excludes no box. From the radar, ``compiled`` (the
    default) runs the same test as one compiled loop (:mod:`radar.scene_kernels`), counts
    equal to this numpy path's (``compiled=False``).
    """
    if sx_m.size == 0 or x_m.size == 0:
        return np.zeros(sx_m.shape, dtype=np.int64)
    cos_h, sin_h = np.cos(heading_rad), np.sin(heading_rad)
    if start_xy_m is None and compiled:
        from radar.scene_kernels import occluders_from_radar
        return occluders_from_radar(sx_m, sy_m, owner, x_m, y_m, cos_h, sin_h, length_m,
                                    width_m, _TOUCH_TOLERANCE)
    if start_xy_m is None:
        # radar (origin) in each box frame: (O,)
        a_u = -(x_m * cos_h + y_m * sin_h)
        a_v = -(-x_m * sin_h + y_m * cos_h)
    else:
        ax = np.asarray(start_xy_m[0], dtype=float)[:, None] - x_m[None, :]  # (S, O)
        ay = np.asarray(start_xy_m[1], dtype=float)[:, None] - y_m[None, :]
        a_u = ax * cos_h + ay * sin_h
        a_v = -ax * sin_h + ay * cos_h
    rx = sx_m[:, None] - x_m[None, :]  # (S, O)
    ry = sy_m[:, None] - y_m[None, :]
    b_u = rx * cos_h + ry * sin_h
    b_v = -rx * sin_h + ry * cos_h

    def slab(a: np.ndarray, b: np.ndarray, half: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        d = b - a
        inside = np.abs(a) < half
        with np.errstate(divide="ignore", invalid="ignore"):
            t1 = (-half - a) / d
            t2 = (half - a) / d
        lo = np.where(d == 0, np.where(inside, -np.inf, np.inf), np.minimum(t1, t2))
        hi = np.where(d == 0, np.where(inside, np.inf, -np.inf), np.maximum(t1, t2))
        return lo, hi

    if start_xy_m is None:
        a_u, a_v = a_u[None, :], a_v[None, :]
    lo_u, hi_u = slab(a_u, b_u, 0.5 * length_m[None, :])
    lo_v, hi_v = slab(a_v, b_v, 0.5 * width_m[None, :])
    t_in = np.maximum(np.maximum(lo_u, lo_v), 0.0)
    t_out = np.minimum(np.minimum(hi_u, hi_v), 1.0)
    crosses = (t_out - t_in) > _TOUCH_TOLERANCE
    own = owner >= 0
    crosses[np.flatnonzero(own), owner[own]] = False
    return crosses.sum(axis=1)


def per_sample_snr(range_m: np.ndarray | float, rcs_dbsm: np.ndarray | float,
                   link: LinkBudget, waveform: FmcwWaveform) -> np.ndarray:
    """Radar-equation SNR of one complex ADC sample (linear), shape of the broadcast inputs.

    SNR_1 = Pt Gt Gr lambda^2 sigma / ((4 pi)^3 R^4 k T0 F fs L_sys), fs = Ns / Tc.
    """
    r = np.asarray(range_m, dtype=float)
    sigma = 10.0 ** (np.asarray(rcs_dbsm, dtype=float) / 10.0)
    pt_w = 10.0 ** ((link.tx_power_dbm - 30.0) / 10.0)
    gains = 10.0 ** ((link.tx_gain_dbi + link.rx_gain_dbi) / 10.0)
    noise_w = (BOLTZMANN_J_PER_K * REFERENCE_TEMPERATURE_K * 10.0 ** (link.noise_figure_db / 10.0)
               * waveform.samples_per_chirp / waveform.chirp_time_s)
    loss = 10.0 ** (link.system_loss_db / 10.0)
    return (pt_w * gains * waveform.wavelength_m ** 2 * sigma
            / ((4.0 * np.pi) ** 3 * r ** 4 * noise_w * loss))


def cell_snr(range_m: np.ndarray | float, rcs_dbsm: np.ndarray | float,
             config: RadarConfig) -> np.ndarray:
    """Predicted per-channel SNR (linear) in the range-Doppler cell of a scatterer on a bin
    centre: SNR_1 * Ns * M * eta_r * eta_d."""
    wf = config.waveform
    win = processing_windows(config.window, wf.samples_per_chirp, wf.chirps_per_frame)
    gain = wf.samples_per_chirp * wf.chirps_per_frame * win.processing_gain
    return per_sample_snr(range_m, rcs_dbsm, config.link, wf) * gain


def apparent_rcs_dbsm(range_m: np.ndarray | float, snr_db: np.ndarray | float,
                      config: RadarConfig) -> np.ndarray:
    """The RCS [dBsm] that a detection's estimated per-channel cell SNR [dB] at ``range_m``
    [m] implies through :func:`cell_snr` (the radar equation inverted), shape of the broadcast
    inputs. *Apparent*: a scatterer off a bin centre loses the straddle loss of the windows
    (up to about 1.4 dB per dimension for Hann), one off boresight the antenna pattern's
    two-way loss (up to about 0.9 dB at the field of view's edge), and the estimate carries
    the SNR estimate's noise; what a radar's own target list reports as RCS."""
    one_m2 = cell_snr(range_m, 0.0, config)
    return np.asarray(snr_db, dtype=float) - 10.0 * np.log10(one_m2)


def reference_snr_db(config: RadarConfig | None = None, *, rcs_dbsm: float = 10.0,
                     range_m: float = 100.0) -> float:
    """The link budget's reference figure: per-channel cell SNR [dB] of ``rcs_dbsm`` at
    ``range_m`` (default 10 dBsm at 100 m: 26.2 dB with the default config)."""
    config = RadarConfig() if config is None else config
    return float(10.0 * np.log10(cell_snr(range_m, rcs_dbsm, config)))


def build_scene(objects: Sequence[ObjectState], config: RadarConfig, *,
                rng: np.random.Generator | None = None, roadside: Sequence[Guardrail] = (),
                radar_motion: RadarMotion | None = None) -> Scene:
    """Scatterers of ``objects`` for one frame (see the module docstring for the model).

    ``rng`` draws this frame's fluctuation, in this order: for ``scatterers="extended"`` with
    ``body_motion_rms_mm > 0``, ``O x MAX_CENTRES`` standard normals, object-major (object
    order, then centre order, drawn for every centre of every object whether visible or not,
    so that one vehicle's visibility never shifts another's draws); for ``swerling="swerling1"``
    (face model only) one exponential per object, object order, then one per rail post (see
    :mod:`radar.roadside`). Without an ``rng`` the face model uses the mean RCS and the
    extended model freezes the body (intrinsic phases only). ``roadside`` (ego-frame rails)
    adds the rails' clutter and the vehicles' multipath ghosts and needs ``radar_motion``;
    empty, the scene is exactly that of the objects alone.
    """
    from radar import roadside as _roadside  # deferred: radar.roadside builds on this module

    rails = _roadside.check_roadside(roadside, radar_motion)
    scene_model: SceneModel = config.scene
    tab = _object_arrays(objects, scene_model)
    extended = scene_model.scatterers == "extended"
    n_obj = tab["x"].size
    if extended:
        g = _face_geometry(tab["x"], tab["y"], tab["heading"], tab["length"], tab["width"])
        owner, slot, sx, sy, weight = _extended_geometry(g, tab["cls"])
        # each centre's phase as a radial offset: the intrinsic reflection phase (a per-vehicle
        # constant) plus this frame's body displacement; phi = -4 pi (R + delta) / lambda
        delta = intrinsic_offsets_m(tab["object_id"], config.waveform.wavelength_m)
        if rng is not None and scene_model.body_motion_rms_mm > 0:
            body = rng.standard_normal((n_obj, MAX_CENTRES))
            delta = delta + (1e-3 * scene_model.body_motion_rms_mm) * body
        d = delta[owner, slot]
        r0 = np.hypot(sx, sy)
        with np.errstate(invalid="ignore", divide="ignore"):
            scale = np.where(r0 > 0, 1.0 + d / r0, 1.0)
        sx, sy = sx * scale, sy * scale
    else:
        owner, sx, sy, weight = scatterer_geometry(tab["x"], tab["y"], tab["heading"],
                                                   tab["length"], tab["width"],
                                                   scene_model.scatterers)
    n_occ = occluder_counts(sx, sy, owner, tab["x"], tab["y"], tab["heading"], tab["length"],
                            tab["width"])
    direct_view = (owner, sx, sy, weight, n_occ)  # before the range limits, for the roadside
    rng_m = np.hypot(sx, sy)
    keep = ((sx > 0) & (rng_m >= scene_model.min_range_m)
            & (rng_m < config.waveform.unambiguous_range_m))
    owner, sx, sy, weight, n_occ, rng_m = (a[keep] for a in (owner, sx, sy, weight, n_occ,
                                                              rng_m))
    if scene_model.swerling == "swerling1" and rng is not None:
        fluctuation = rng.exponential(1.0, size=n_obj)
    else:
        fluctuation = np.ones(n_obj)
    vx, vy = tab["vx"][owner], tab["vy"][owner]
    with np.errstate(invalid="ignore", divide="ignore"):
        rate = (sx * vx + sy * vy) / rng_m
    snr1 = (per_sample_snr(rng_m, tab["rcs_dbsm"][owner], config.link, config.waveform)
            * weight * fluctuation[owner]
            * 10.0 ** (-scene_model.occlusion_loss_db * n_occ / 10.0)
            * antenna_power_gain(np.arctan2(sy, sx), scene_model))
    scene = Scene(object_ids=_frozen(tab["object_id"]), owner=_frozen(owner.astype(np.int64)),
                  x_m=_frozen(sx), y_m=_frozen(sy), range_m=_frozen(rng_m),
                  azimuth_rad=_frozen(np.arctan2(sy, sx)), range_rate_mps=_frozen(rate),
                  power_weight=_frozen(np.asarray(weight, dtype=float)),
                  n_occluders=_frozen(n_occ.astype(np.int64)), snr_per_sample=_frozen(snr1))
    if rails:  # road-side rails: clutter and ghosts appended, labelled by source
        scene = _roadside.add_roadside(scene, tab, fluctuation, direct_view, rails,
                                       radar_motion, config, rng=rng)
    return scene


def scatterer_rcs_m2(scene: Scene, config: RadarConfig) -> np.ndarray:
    """Each scatterer's RCS this frame [m^2], ``(S,)``: its SNR_1 with the range, the antenna
    pattern and the occlusion loss divided out (the inverse of the radar equation of
    :func:`build_scene`), i.e. power_weight x the object's RCS x its Swerling draw."""
    unit = per_sample_snr(scene.range_m, 0.0, config.link, config.waveform)
    occl = 10.0 ** (-config.scene.occlusion_loss_db * scene.n_occluders / 10.0)
    return scene.snr_per_sample / (unit * occl * antenna_power_gain(scene.azimuth_rad,
                                                                    config.scene))


def vehicle_returns(scene: Scene, config: RadarConfig) -> np.ndarray:
    """The unresolved monostatic return of every object this frame, ``(O,)`` complex
    [sqrt(m^2)]: sum over its scatterers of sqrt(sigma_s) exp(-j 4 pi R_s / lambda), the
    carrier phase of :mod:`radar.synth`. |.|^2 is the object's instantaneous RCS as a
    narrowband (CW) measurement would see it; objects without kept scatterers give 0."""
    amp = np.sqrt(scatterer_rcs_m2(scene, config))
    z = amp * np.exp(-4j * np.pi * scene.range_m / config.waveform.wavelength_m)
    n = scene.n_objects
    return (np.bincount(scene.owner, weights=z.real, minlength=n)
            + 1j * np.bincount(scene.owner, weights=z.imag, minlength=n))
