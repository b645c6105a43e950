"""Single-target maximum-likelihood (ML) azimuth from one array snapshot.

For one source in white noise the ML azimuth maximises the beamformer power
P(theta) = |a(theta)^H r|^2 with a_k(theta) = exp(j 2 pi d k sin(theta)), k = 0..N-1.
We search in spatial frequency omega = 2 pi d sin(theta): a coarse grid (``oversampling``
points per null-to-null lobe half-width) finds the main lobe, then Newton iterations on
P(omega) with analytic derivatives refine it inside the grid cell. Sign: a snapshot
r_k = exp(j 2 pi d k sin(theta)) gives +theta (positive to the left, ISO 8855).
"""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np

from radar.config import UniformLinearArray
from radar.errors import ConfigError, check_int, check_real

__all__ = ["ml_angles", "AngleEstimator", "MlAngleEstimator", "steering_matrix"]

NEWTON_ITERATIONS = 6  # quadratic convergence: 6 steps reach float precision from a grid cell


def steering_matrix(omegas: np.ndarray, n_antennas: int) -> np.ndarray:
    """exp(j omega k), shape ``omegas.shape + (N,)``."""
    return np.exp(1j * np.asarray(omegas)[..., None] * np.arange(n_antennas))


def _check_snapshots(snapshots: np.ndarray, n_expected: int | None = None) -> np.ndarray:
    r = np.asarray(snapshots)
    if r.ndim == 0:
        raise ValueError("snapshots must have shape (..., N) with N >= 3; got a scalar")
    if n_expected is not None and r.shape[-1] != n_expected:
        raise ValueError(f"snapshots must have shape (..., {n_expected}) for this "
                         f"{n_expected}-antenna array; got shape {r.shape}")
    if r.shape[-1] < 3:
        raise ValueError(f"snapshots must have shape (..., N) with N >= 3; got shape {r.shape}")
    return r.astype(complex, copy=False)


def ml_angles(snapshots: np.ndarray, *, spacing_wavelengths: float, fov_deg: float,
              oversampling: int = 8) -> np.ndarray:
    """Single-source ML azimuths [rad], shape ``(...)``, for snapshots of shape ``(..., N)``.

    The search is restricted to |theta| <= fov_deg. Non-finite snapshots give NaN.
    """
    check_int("ml_angles", "oversampling", oversampling, minimum=2)
    check_real("ml_angles", "spacing_wavelengths", spacing_wavelengths, low=0.0, low_open=True)
    check_real("ml_angles", "fov_deg", fov_deg, low=0.0, high=90.0, low_open=True)
    r = _check_snapshots(snapshots)
    n = r.shape[-1]
    batch_shape = r.shape[:-1]
    flat = r.reshape(-1, n)
    finite = np.all(np.isfinite(flat), axis=-1)
    flat = np.where(finite[:, None], flat, 0.0)

    omega_max = 2.0 * math.pi * spacing_wavelengths * math.sin(math.radians(fov_deg))
    # The main lobe of P(omega) is 4 pi / N wide (null to null); `oversampling` points per
    # 2 pi / N keep the global maximum's basin on the grid.
    step = 2.0 * math.pi / (n * oversampling)
    n_grid = max(3, int(math.ceil(2.0 * omega_max / step)) + 1)
    grid = np.linspace(-omega_max, omega_max, n_grid)
    step = grid[1] - grid[0]
    beam = flat @ steering_matrix(grid, n).conj().T  # (B, G): a(omega)^H r
    best = np.argmax(np.abs(beam) ** 2, axis=-1)
    omega = grid[best]

    k = np.arange(n)
    lo = np.maximum(omega - step, -omega_max)
    hi = np.minimum(omega + step, omega_max)
    for _ in range(NEWTON_ITERATIONS):
        e = np.exp(-1j * omega[:, None] * k)
        b0 = np.sum(flat * e, axis=-1)  # B(omega) = sum r_k e^{-j omega k}
        b1 = np.sum(flat * e * (-1j * k), axis=-1)
        b2 = np.sum(flat * e * (-(k**2)), axis=-1)
        grad = 2.0 * np.real(np.conj(b0) * b1)  # dP/domega
        curv = 2.0 * np.real(np.abs(b1) ** 2 + np.conj(b0) * b2)  # d2P/domega2
        # Newton step where P is locally concave; elsewhere a bounded step uphill.
        newton = np.where(curv < 0, -grad / np.where(curv < 0, curv, -1.0),
                          np.sign(grad) * step / 4)
        omega = np.clip(omega + newton, lo, hi)
    # Guard: never return a point worse than the grid maximum (Newton cannot fail silently).
    p_refined = np.abs(np.sum(flat * np.exp(-1j * omega[:, None] * k), axis=-1)) ** 2
    p_grid = np.abs(beam[np.arange(beam.shape[0]), best]) ** 2
    omega = np.where(p_refined >= p_grid, omega, grid[best])

    theta = np.arcsin(np.clip(omega / (2.0 * math.pi * spacing_wavelengths), -1.0, 1.0))
    theta = np.where(finite, theta, np.nan)
    return theta.reshape(batch_shape)


class AngleEstimator(Protocol):
    """Pipeline stage: snapshots ``(..., N)`` -> azimuths [rad] ``(...)``."""

    def estimate(self, snapshots: np.ndarray) -> np.ndarray: ...


class MlAngleEstimator:
    """Single-source ML estimator bound to an array geometry."""

    def __init__(self, array: UniformLinearArray, *, oversampling: int = 8) -> None:
        if not isinstance(array, UniformLinearArray):
            raise ConfigError(f"the 'array' parameter of MlAngleEstimator must be a "
                              f"UniformLinearArray; got {array!r}")
        self.array = array
        self.oversampling = check_int(type(self).__name__, "oversampling", oversampling,
                                      minimum=2)

    def estimate(self, snapshots: np.ndarray) -> np.ndarray:
        _check_snapshots(snapshots, self.array.n_antennas)
        return ml_angles(snapshots, spacing_wavelengths=self.array.spacing_wavelengths,
                         fov_deg=self.array.fov_deg, oversampling=self.oversampling)
