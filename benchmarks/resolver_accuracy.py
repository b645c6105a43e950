"""Two-source resolver accuracy against the issue's goals and the two-source CRB.

    .venv/bin/python benchmarks/resolver_accuracy.py [--trials 300]

Prints, per case: the fraction resolved (each estimate within half the separation of its
true angle), the fraction declared two sources, RMSE / CRB per source, and ms per call.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from radar.bounds import deterministic_crb
from radar.config import UniformLinearArray
from radar.resolve import TwoSourceResolver

CASES = [  # (N, SNR dB, separation in beamwidths, single source only)
    (4, 25.0, 0.5, False), (4, 25.0, 1.0, False), (4, 35.0, 0.3, False),
    (3, 25.0, 0.5, False), (3, 35.0, 0.3, False),
    (4, 25.0, 0.5, True), (4, 15.0, 0.5, True), (3, 25.0, 0.5, True),
]


def run_case(rng, n, snr_db, sep_bw, single, trials):
    array = UniformLinearArray(n_antennas=n)
    resolver = TwoSourceResolver(array)
    sep = sep_bw * array.beamwidth_rad
    th = np.array([-sep / 2, sep / 2])
    amp = math.sqrt(10 ** (snr_db / 10))
    ok = two = 0
    errs = []
    t0 = time.perf_counter()
    for _ in range(trials):
        s = amp * np.exp(1j * rng.uniform(0, 2 * np.pi, 2))
        if single:
            s[1] = 0.0
        r = array.steering(th).T @ s + (rng.standard_normal(n)
                                         + 1j * rng.standard_normal(n)) / math.sqrt(2)
        out = resolver.resolve(r, ml_azimuth_rad=0.0, noise_variance=1.0)
        if out.n_sources == 2:
            two += 1
            e = np.array([a.azimuth_rad for a in out.angles]) - th
            ok += bool(np.all(np.abs(e) < sep / 2))
            errs.append(e)
    ms = (time.perf_counter() - t0) / trials * 1e3
    ratio = "-"
    if errs and not single:
        rmse = np.sqrt(np.mean(np.square(errs), axis=0))
        crb = np.mean([np.diag(deterministic_crb(th, amp * np.array([1, np.exp(1j * p)]), 1.0,
                                                 n_antennas=n, spacing_wavelengths=0.5))
                       for p in np.linspace(0, 2 * np.pi, 64, endpoint=False)], axis=0)
        ratio = " / ".join(f"{x:.2f}" for x in rmse / np.sqrt(crb))
    return ok / trials, two / trials, ratio, ms


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=300)
    parser.add_argument("--seed", type=int, default=3)
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    print(f"{'N':>2} {'SNR':>5} {'sep[bw]':>7} {'sources':>7} {'resolved':>9} {'2 src':>6} "
          f"{'RMSE/CRB':>12} {'ms/call':>8}")
    for n, snr, sep, single in CASES:
        ok, two, ratio, ms = run_case(rng, n, snr, sep, single, args.trials)
        print(f"{n:>2} {snr:>5.0f} {sep:>7.1f} {'1' if single else '2':>7} {ok:>9.3f} "
              f"{two:>6.3f} {ratio:>12} {ms:>8.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
