"""Cramer-Rao bounds for angle estimation from one snapshot of a uniform linear array.

Deterministic (conditional) model: r = A(theta) s + n, n ~ CN(0, sigma^2 I), with the complex
amplitudes s unknown nuisance parameters. For one snapshot the Fisher information of
eta = [theta_1..theta_K, Re s_1, Im s_1, ..., Re s_K, Im s_K] is

    J = (2 / sigma^2) Re(D^H D),   D = d mu / d eta  (N x 3K)

which :func:`deterministic_crb` inverts directly. For one source it reduces to the closed form
of :func:`single_source_crb_rad2`.
"""

from __future__ import annotations

import numpy as np

__all__ = ["single_source_crb_rad2", "deterministic_crb"]


def single_source_crb_rad2(azimuth_rad: np.ndarray | float, snr_linear: np.ndarray | float, *,
                           n_antennas: int, spacing_wavelengths: float) -> np.ndarray:
    """Closed-form CRB on the azimuth of one source, one snapshot [rad^2].

    With omega = 2 pi d sin(theta) and per-channel SNR rho = |s|^2 / sigma^2:
        var(omega) >= 6 / (rho N (N^2 - 1))
        var(theta) >= var(omega) / (2 pi d cos(theta))^2
    Shapes broadcast; the result has the broadcast shape.
    """
    n = n_antennas
    var_omega = 6.0 / (np.asarray(snr_linear, dtype=float) * n * (n * n - 1))
    dtheta = 2.0 * np.pi * spacing_wavelengths * np.cos(np.asarray(azimuth_rad, dtype=float))
    return var_omega / dtheta**2


def deterministic_crb(azimuths_rad: np.ndarray, amplitudes: np.ndarray, noise_variance: float, *,
                      n_antennas: int, spacing_wavelengths: float) -> np.ndarray:
    """CRB matrix of the K azimuths [rad^2], shape ``(K, K)``, from the full Fisher matrix.

    ``azimuths_rad`` and complex ``amplitudes`` have shape ``(K,)``; ``noise_variance`` is
    E|n_k|^2 per channel. Raises ``ValueError`` if the Fisher matrix is singular (coincident
    sources).
    """
    theta = np.asarray(azimuths_rad, dtype=float)
    s = np.asarray(amplitudes, dtype=complex)
    if theta.shape != s.shape or theta.ndim != 1:
        raise ValueError(f"azimuths_rad and amplitudes must both have shape (K,); got "
                         f"{theta.shape} and {s.shape}")
    k = np.arange(n_antennas)[:, None]
    omega_per_theta = 2.0 * np.pi * spacing_wavelengths
    steer = np.exp(1j * omega_per_theta * k * np.sin(theta)[None, :])  # (N, K)
    dsteer = 1j * omega_per_theta * k * np.cos(theta)[None, :] * steer  # d a / d theta
    d_mu = np.concatenate([dsteer * s[None, :], steer, 1j * steer], axis=1)  # (N, 3K)
    fisher = (2.0 / noise_variance) * np.real(d_mu.conj().T @ d_mu)
    n_src = theta.size
    try:
        crb = np.linalg.inv(fisher)
    except np.linalg.LinAlgError as exc:
        raise ValueError("the Fisher matrix is singular: are two sources coincident?") from exc
    return crb[:n_src, :n_src]
