"""What to do with an angle the verifier calls unreliable: recompute, drop or inflate.

``recompute`` is the patent's "recalculate" ([0048]): a two-source deterministic ML fit,

    (theta_1, theta_2) = argmax ||P_A r||^2,  P_A = A (A^H A)^-1 A^H,  A = [a(theta_1), a(theta_2)]

found on a 2-D grid in u = sin(theta) and refined by alternating projection (Ziskind & Wax,
1988): each angle in turn maximises the projection with the other held fixed (a vectorised
zooming line search inside +-2 grid steps), for three sweeps; because AP converges only
linearly when the two angles are close, a joint 2-D zooming search then polishes the pair
to 1e-9 in u.

Model order. With the per-channel noise variance sigma^2 known, the GLRT statistic

    T = (||P_2 r||^2 - ||P_1 r||^2) / (sigma^2 / 2)

is about chi-square with 3 degrees of freedom under one source (one more angle and one more
complex amplitude); two sources are reported when T exceeds the chi-square(3) quantile at
``1 - order_false_alarm`` (default 1e-3, T > 16.27) and the two angles are at least
``min_separation_beamwidths`` apart; otherwise the single-source ML angle is kept.

N = 3. Three complex samples carry six real numbers and two sources have six real unknowns:
the two-source model is exactly determined. A snapshot is then fitted with zero residual
whenever two angles inside the field of view can do it, ||P_2 r|| = ||r||, and T reduces to
the single-source residual ||P_1^perp r||^2 / (sigma^2/2), about chi-square(3) under one source
(2N - 3 = 3). The recomputed angles absorb all the noise (nothing is left to average it), so
their errors are larger than for N >= 4 at the same SNR, but the Fisher matrix stays
regular and the CRB is finite; the tests exercise N = 3 and report its resolution rate.

Cost. Every :class:`Resolution` carries its wall time; the angle chain
(:class:`radar.pipeline.AngleProcessor`) counts calls and sums their times per frame, which is
what the tracker-load comparison reads. Resolvers themselves keep no counters (results are
values).

Variances. Recomputed angles carry the diagonal of the two-source deterministic CRB
(:func:`radar.bounds.deterministic_crb`) evaluated at the estimates, floored at
``(min_sigma_deg)^2``. ``inflate`` keeps the single-source ML angle and widens its variance to
cover the bias of an unresolved pair: the ML angle of two sources inside one beam lies
between them, anywhere within about one beamwidth, so the rule is

    sigma_inflated^2 = sigma_crb^2 + (beamwidth / sqrt(12))^2     (uniform over one beamwidth)

which is 8.7 deg for N = 4 at lambda/2.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from scipy import stats

from radar.bounds import deterministic_crb, single_source_crb_rad2
from radar.config import UniformLinearArray
from radar.errors import ConfigError, check_choice, check_real

__all__ = [
    "AngleHypothesis",
    "Resolution",
    "TwoSourceFit",
    "ResolverConfig",
    "Resolver",
    "TwoSourceResolver",
    "DropResolver",
    "InflateResolver",
    "make_resolver",
    "two_source_ml",
    "REACTIONS",
]

REACTIONS = ("recompute", "drop", "inflate")
AP_SWEEPS = 3  # alternating-projection sweeps (AP converges only linearly for close pairs,
#               so a joint 2-D polish finishes the job)
LINE_POINTS = 17  # points per zoom level of the 1-D searches
LINE_ZOOM = 8.0  # window shrink per level
LINE_LEVELS = 4  # +-2 grid steps down to about 2e-6 in u
POLISH_POINTS = 7  # per axis, joint 2-D zooming search around the AP result
POLISH_ZOOM = 3.0
POLISH_TOLERANCE_U = 1e-9  # [sin(theta)] final half-width of the polish window (CRB ~1e-3)


@dataclass(frozen=True)
class AngleHypothesis:
    """One angle the resolver hands on: azimuth [rad] and its variance [rad^2]."""

    azimuth_rad: float
    variance_rad2: float
    amplitude: complex = 0j


@dataclass(frozen=True)
class Resolution:
    """Outcome of one resolver call.

    ``angles`` is empty for ``drop`` (range and range rate only), one hypothesis for a single
    source or ``inflate``, two when the recompute found two sources. ``elapsed_s`` is wall time
    (never compared bit for bit).
    """

    reaction: str
    angles: tuple[AngleHypothesis, ...]
    n_sources: int
    glrt_statistic: float
    elapsed_s: float


@dataclass(frozen=True)
class TwoSourceFit:
    """Result of :func:`two_source_ml` for one snapshot."""

    azimuths_rad: np.ndarray  # (2,) ascending
    amplitudes: np.ndarray  # (2,) complex least-squares amplitudes
    projection_power: float  # ||P_2 r||^2
    single_azimuth_rad: float  # the one-source ML azimuth
    single_projection_power: float  # ||P_1 r||^2
    iterations: int  # levels of the final joint polish


@dataclass(frozen=True, kw_only=True)
class ResolverConfig:
    reaction: str = "recompute"
    grid_step_deg: float = 0.25  # [deg] at broadside; the 2-D grid is uniform in sin(theta)
    order_false_alarm: float = 1e-3  # GLRT false-alarm rate for declaring two sources
    min_separation_beamwidths: float = 0.05  # closer pairs are one source
    min_sigma_deg: float = 0.05  # [deg] floor on reported angle standard deviations

    def __post_init__(self) -> None:
        owner = type(self).__name__
        check_choice(owner, "reaction", self.reaction, REACTIONS)
        check_real(owner, "grid_step_deg", self.grid_step_deg, low=0.01, high=5.0)
        check_real(owner, "order_false_alarm", self.order_false_alarm, low=0.0, high=0.5,
                   low_open=True)
        check_real(owner, "min_separation_beamwidths", self.min_separation_beamwidths,
                   low=0.0, high=1.0, low_open=True)
        check_real(owner, "min_sigma_deg", self.min_sigma_deg, low=0.0, low_open=True)


def _projection_power(b1: np.ndarray, b2: np.ndarray, c: np.ndarray, n: int) -> np.ndarray:
    """||P_A r||^2 for A = [a1 a2] with ||a_i||^2 = N, b_i = a_i^H r, c = a1^H a2:
    b^H G^{-1} b with G = [[N, c], [c^*, N]]."""
    num = n * (np.abs(b1) ** 2 + np.abs(b2) ** 2) - 2.0 * np.real(np.conj(b1) * c * b2)
    return num / (n * n - np.abs(c) ** 2)


class _Grid:
    """Precomputed 2-D search grid for one array geometry (u = sin(theta))."""

    def __init__(self, array: UniformLinearArray, grid_step_deg: float,
                 min_separation_beamwidths: float) -> None:
        self.n = array.n_antennas
        self.d = array.spacing_wavelengths
        u_max = math.sin(math.radians(array.fov_deg))
        du = math.sin(math.radians(grid_step_deg))
        self.u = np.linspace(-u_max, u_max, int(math.ceil(2 * u_max / du)) + 1)
        self.du = float(self.u[1] - self.u[0])
        self.u_max = u_max
        self.k = np.arange(self.n)
        self.steer = np.exp(2j * math.pi * self.d * self.u[:, None] * self.k)  # (G, N)
        i, j = np.triu_indices(self.u.size, k=1)
        min_du = min_separation_beamwidths * math.sin(array.beamwidth_rad)
        keep = (self.u[j] - self.u[i]) >= min_du
        self.i, self.j = i[keep], j[keep]
        self.min_du = min_du
        diff = self.u[self.j] - self.u[self.i]
        self.c = np.sum(np.exp(2j * math.pi * self.d * diff[:, None] * self.k), axis=-1)

    def a(self, u: float) -> np.ndarray:
        return np.exp(2j * math.pi * self.d * u * self.k)

    def steer_at(self, us: np.ndarray) -> np.ndarray:
        return np.exp(2j * math.pi * self.d * np.asarray(us)[:, None] * self.k)


def _line_search(grid: _Grid, r: np.ndarray, u0: float, *, partner: float | None) -> float:
    """Maximise ||P r||^2 over one angle (u = sin theta) with the ``partner`` angle fixed
    (``None``: single-source power |a^H r|^2 / N). Zooming grid search: LINE_POINTS points over
    +-2 coarse steps, then the window shrinks by LINE_ZOOM around the best point, LINE_LEVELS
    times; vectorised, so far cheaper than a scalar Brent loop in Python, and it never returns
    a point worse than ``u0``."""
    n = grid.n
    half = 2.0 * grid.du
    best_u = u0
    a_p = grid.a(partner) if partner is not None else None
    b_p = np.vdot(a_p, r) if a_p is not None else None

    def objective(us: np.ndarray) -> np.ndarray:
        steer = np.exp(2j * math.pi * grid.d * us[:, None] * grid.k)
        b = steer.conj() @ r
        if a_p is None:
            return np.abs(b) ** 2 / n
        c = steer.conj() @ a_p  # a(u)^H a_partner
        val = _projection_power(b, np.full_like(b, b_p), c, n)
        # Too close to the partner: the pair is one source, not a candidate.
        return np.where(np.abs(us - partner) >= grid.min_du, val, -np.inf)

    best_val = objective(np.array([u0]))[0]
    for _ in range(LINE_LEVELS):
        cand = np.clip(best_u + np.linspace(-half, half, LINE_POINTS), -grid.u_max, grid.u_max)
        vals = objective(cand)
        i = int(np.argmax(vals))
        if vals[i] > best_val:
            best_val, best_u = float(vals[i]), float(cand[i])
        half /= LINE_ZOOM
    return best_u


def _polish(grid: _Grid, r: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, int]:
    """Joint zooming search of ||P_2 r||^2 over (u1, u2): a POLISH_POINTS^2 grid around the
    current best, shrinking by POLISH_ZOOM per level until the half-width is below
    POLISH_TOLERANCE_U. Monotone: the result is never worse than the start."""
    n = grid.n
    offsets = np.linspace(-1.0, 1.0, POLISH_POINTS)
    half = 0.5 * grid.du
    best = u.copy()

    def objective(u1: np.ndarray, u2: np.ndarray) -> np.ndarray:
        a1 = np.exp(2j * math.pi * grid.d * u1[:, None] * grid.k)
        a2 = np.exp(2j * math.pi * grid.d * u2[:, None] * grid.k)
        c = np.sum(a1.conj() * a2, axis=-1)
        val = _projection_power(a1.conj() @ r, a2.conj() @ r, c, n)
        return np.where(np.abs(u2 - u1) >= grid.min_du, val, -np.inf)

    best_val = objective(best[:1], best[1:])[0]
    levels = 0
    while half > POLISH_TOLERANCE_U:
        levels += 1
        g1, g2 = np.meshgrid(best[0] + half * offsets, best[1] + half * offsets, indexing="ij")
        g1 = np.clip(g1.ravel(), -grid.u_max, grid.u_max)
        g2 = np.clip(g2.ravel(), -grid.u_max, grid.u_max)
        vals = objective(g1, g2)
        i = int(np.argmax(vals))
        if vals[i] > best_val:
            best_val, best = float(vals[i]), np.array([g1[i], g2[i]])
        half /= POLISH_ZOOM
    return best, levels


def _fit_two(grid: _Grid, r: np.ndarray) -> TwoSourceFit:
    n = grid.n
    beam = grid.steer.conj() @ r  # (G,) a(u)^H r
    p1 = np.abs(beam) ** 2 / n
    i1 = int(np.argmax(p1))
    obj = _projection_power(beam[grid.i], beam[grid.j], grid.c, n)
    best = int(np.argmax(obj))
    u = np.array([grid.u[grid.i[best]], grid.u[grid.j[best]]])

    for _ in range(AP_SWEEPS):
        for m in (0, 1):
            u[m] = _line_search(grid, r, u[m], partner=u[1 - m])
    u, iterations = _polish(grid, r, u)
    u.sort()
    a_mat = np.stack([grid.a(u[0]), grid.a(u[1])], axis=1)
    amp, *_ = np.linalg.lstsq(a_mat, r, rcond=None)
    u1 = _line_search(grid, r, float(grid.u[i1]), partner=None)
    b_final = grid.steer_at(u).conj() @ r
    c_final = np.vdot(grid.a(u[0]), grid.a(u[1]))
    p2 = float(_projection_power(b_final[0], b_final[1], c_final, n))
    p1_refined = float(np.abs(np.vdot(grid.a(u1), r)) ** 2 / n)
    return TwoSourceFit(azimuths_rad=np.arcsin(u), amplitudes=amp, projection_power=p2,
                        single_azimuth_rad=float(math.asin(u1)),
                        single_projection_power=p1_refined, iterations=iterations)


def two_source_ml(snapshot: np.ndarray, *, array: UniformLinearArray,
                  grid_step_deg: float = 0.25,
                  min_separation_beamwidths: float = 0.05) -> TwoSourceFit:
    """Two-source deterministic ML fit of one snapshot of shape ``(N,)``."""
    r = np.asarray(snapshot, dtype=complex)
    if r.shape != (array.n_antennas,):
        raise ValueError(f"snapshot must have shape ({array.n_antennas},); got {r.shape}")
    if not np.all(np.isfinite(r)):
        raise ValueError("snapshot must be finite; got a NaN or infinite sample")
    return _fit_two(_Grid(array, grid_step_deg, min_separation_beamwidths), r)


class Resolver(Protocol):
    """Pipeline stage: one unreliable detection -> the angles to hand to the tracker."""

    def resolve(self, snapshot: np.ndarray, *, ml_azimuth_rad: float,
                noise_variance: float) -> Resolution: ...


def _single_sigma2(array: UniformLinearArray, azimuth_rad: float, snapshot: np.ndarray,
                   noise_variance: float) -> float:
    """CRB-based variance for a single-source angle, SNR estimated from the snapshot."""
    n = array.n_antennas
    snr = max(float(np.sum(np.abs(snapshot) ** 2)) / n / noise_variance - 1.0, 1e-3)
    return float(single_source_crb_rad2(azimuth_rad, snr, n_antennas=n,
                                        spacing_wavelengths=array.spacing_wavelengths))


def _check_array(owner: str, array: object) -> UniformLinearArray:
    if not isinstance(array, UniformLinearArray):
        raise ConfigError(f"the 'array' parameter of {owner} must be a UniformLinearArray; "
                          f"got {array!r}")
    return array


def _check_call(array: UniformLinearArray, snapshot: np.ndarray,
                noise_variance: float) -> np.ndarray:
    r = np.asarray(snapshot, dtype=complex)
    if r.shape != (array.n_antennas,):
        raise ValueError(f"snapshot must have shape ({array.n_antennas},); got {r.shape}")
    if not (math.isfinite(noise_variance) and noise_variance > 0):
        raise ValueError(f"noise_variance must be a finite float > 0; got {noise_variance!r}")
    return r


class TwoSourceResolver:
    """``recompute``: two-source ML with a GLRT model-order decision."""

    reaction = "recompute"

    def __init__(self, array: UniformLinearArray, config: ResolverConfig | None = None) -> None:
        config = config or ResolverConfig()
        _check_array("TwoSourceResolver", array)
        if not isinstance(config, ResolverConfig):
            raise ConfigError(f"the 'config' parameter of TwoSourceResolver must be a "
                              f"ResolverConfig; got {config!r}")
        self.array = array
        self.config = config
        self._grid = _Grid(array, config.grid_step_deg, config.min_separation_beamwidths)
        self._glrt_threshold = float(stats.chi2.isf(config.order_false_alarm, 3))

    def resolve(self, snapshot: np.ndarray, *, ml_azimuth_rad: float,
                noise_variance: float) -> Resolution:
        t0 = time.perf_counter()
        r = _check_call(self.array, snapshot, noise_variance)
        if not np.all(np.isfinite(r)):
            # Nothing can be recomputed from a broken snapshot: no angle.
            return Resolution("recompute", (), 0, math.nan, time.perf_counter() - t0)
        fit = _fit_two(self._grid, r)
        glrt = (fit.projection_power - fit.single_projection_power) / (noise_variance / 2.0)
        min_sigma2 = math.radians(self.config.min_sigma_deg) ** 2
        if glrt > self._glrt_threshold:
            try:
                crb = deterministic_crb(fit.azimuths_rad, fit.amplitudes, noise_variance,
                                        n_antennas=self.array.n_antennas,
                                        spacing_wavelengths=self.array.spacing_wavelengths)
                variances = np.maximum(np.diag(crb), min_sigma2)
            except ValueError:
                variances = np.full(2, math.radians(90.0) ** 2)
            angles = tuple(AngleHypothesis(float(th), float(v), complex(a))
                           for th, v, a in zip(fit.azimuths_rad, variances, fit.amplitudes,
                                               strict=True))
            return Resolution("recompute", angles, 2, float(glrt), time.perf_counter() - t0)
        sigma2 = max(_single_sigma2(self.array, fit.single_azimuth_rad, r, noise_variance),
                     min_sigma2)
        return Resolution("recompute", (AngleHypothesis(fit.single_azimuth_rad, sigma2),), 1,
                          float(glrt), time.perf_counter() - t0)


class DropResolver:
    """``drop``: keep range and range rate, hand on no angle."""

    reaction = "drop"

    def __init__(self, array: UniformLinearArray) -> None:
        self.array = _check_array("DropResolver", array)

    def resolve(self, snapshot: np.ndarray, *, ml_azimuth_rad: float,
                noise_variance: float) -> Resolution:
        t0 = time.perf_counter()
        _check_call(self.array, snapshot, noise_variance)
        return Resolution("drop", (), 0, math.nan, time.perf_counter() - t0)


class InflateResolver:
    """``inflate``: keep the ML angle, variance sigma_crb^2 + (beamwidth / sqrt 12)^2."""

    reaction = "inflate"

    def __init__(self, array: UniformLinearArray) -> None:
        self.array = _check_array("InflateResolver", array)

    def resolve(self, snapshot: np.ndarray, *, ml_azimuth_rad: float,
                noise_variance: float) -> Resolution:
        t0 = time.perf_counter()
        r = _check_call(self.array, snapshot, noise_variance)
        if not (np.all(np.isfinite(r)) and math.isfinite(ml_azimuth_rad)):
            return Resolution("inflate", (), 0, math.nan, time.perf_counter() - t0)
        sigma2 = (_single_sigma2(self.array, ml_azimuth_rad, r, noise_variance)
                  + self.array.beamwidth_rad ** 2 / 12.0)
        return Resolution("inflate", (AngleHypothesis(float(ml_azimuth_rad), sigma2),), 1,
                          math.nan, time.perf_counter() - t0)


def make_resolver(array: UniformLinearArray, config: ResolverConfig | None = None) -> Resolver:
    """The resolver for ``config.reaction``."""
    config = config or ResolverConfig()
    if config.reaction == "recompute":
        return TwoSourceResolver(array, config)
    if config.reaction == "drop":
        return DropResolver(array)
    return InflateResolver(array)


