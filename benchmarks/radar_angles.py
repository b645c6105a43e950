"""Angle-chain benchmark: verifier closed form against a batched SVD, ML estimator, resolver.

    .venv/bin/python benchmarks/radar_angles.py

Prints figures and ratios measured in the same run (medians of repeats). Not a test: the
machine is shared and noisy, so nothing here asserts a time.
"""

from __future__ import annotations

import math
import statistics
import time

import numpy as np

from radar.config import UniformLinearArray
from radar.estimate import ml_angles
from radar.resolve import ResolverConfig, make_resolver
from radar.verify import forward_backward_eigenvalues, verify_snapshots


def median_time(fn, repeats: int = 7) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def snapshots(rng: np.random.Generator, batch: int, n: int) -> np.ndarray:
    return rng.standard_normal((batch, n)) + 1j * rng.standard_normal((batch, n))


def bench_verifier(rng: np.random.Generator, batch: int = 20000) -> None:
    print(f"verifier eigenvalues, batch of {batch} snapshots")
    print(f"{'N':>3} {'closed [Msnap/s]':>17} {'svd [Msnap/s]':>14} {'ratio':>7} "
          f"{'full gate [Msnap/s]':>20} {'gate/svd':>9}")
    for n in (3, 4, 6, 8):
        r = snapshots(rng, batch, n)
        t_closed = median_time(lambda r=r: forward_backward_eigenvalues(r))
        t_svd = median_time(lambda r=r: forward_backward_eigenvalues(r, method="svd"), 3)
        fov = math.degrees(math.asin(1 / (2 * (n - 1) * 0.5))) if n <= 4 else 9.0
        t_gate = median_time(lambda r=r, fov=fov: verify_snapshots(
            r, spacing_wavelengths=0.5, fov_deg=fov, k_threshold_db=20.0,
            std_threshold_deg=1.5))
        print(f"{n:>3} {batch / t_closed / 1e6:>17.2f} {batch / t_svd / 1e6:>14.3f} "
              f"{t_svd / t_closed:>7.1f} {batch / t_gate / 1e6:>20.2f} "
              f"{t_svd / t_gate:>9.1f}")


def bench_ml(rng: np.random.Generator, batch: int = 20000) -> None:
    r = snapshots(rng, batch, 4)
    t = median_time(lambda: ml_angles(r, spacing_wavelengths=0.5, fov_deg=19.0))
    print(f"\nML angle (N = 4, grid + Newton): {batch / t / 1e3:.0f} k snapshots/s "
          f"({t / batch * 1e6:.2f} us each)")


def bench_resolver(rng: np.random.Generator, calls: int = 200) -> None:
    print(f"\nresolver cost per call ({calls} calls, two sources 0.5 beamwidth apart, 25 dB)")
    print(f"{'N':>3} {'reaction':>10} {'ms/call':>9}")
    for n in (3, 4, 6, 8):
        array = UniformLinearArray(n_antennas=n, fov_deg=9.0 if n > 4 else 19.0)
        th = np.array([-0.25, 0.25]) * array.beamwidth_rad
        snaps = (17.8 * np.exp(1j * rng.uniform(0, 6.3, (calls, 2)))) @ array.steering(th)
        snaps = snaps + snapshots(rng, calls, n) / math.sqrt(2)
        for reaction in ("recompute", "inflate", "drop"):
            res = make_resolver(array, ResolverConfig(reaction=reaction))
            t = median_time(lambda res=res, snaps=snaps: [
                res.resolve(s, ml_azimuth_rad=0.0, noise_variance=1.0) for s in snaps], 3)
            print(f"{n:>3} {reaction:>10} {t / calls * 1e3:>9.3f}")


def main() -> int:
    rng = np.random.default_rng(0)
    bench_verifier(rng)
    bench_ml(rng)
    bench_resolver(rng)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
