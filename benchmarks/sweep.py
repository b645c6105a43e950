"""Sweep scaling: throughput with 1 and 2 local workers, and peak memory of a run and a sweep.

    .venv/bin/python benchmarks/sweep.py [--executor process|dask] [--frames 0] [--seeds 4]
    .venv/bin/python benchmarks/sweep.py --vehicles [--frames 100]

Throughput: the same sweep (twin-adjacent-v1 and cut-in-v1 x seeds x off, verify) run with 1
and then 2 local workers in this run, pool or cluster start-up included; the figure is the
same-run ratio runs/s (2 workers) / runs/s (1 worker). The runs are full length by default
(``--frames 0``: the scenarios' own durations, as every bench, study and regress sweep runs
them); a short ``--frames`` measures mostly the fixed start-up of each worker process
(imports, of which highway-env's own import of matplotlib.pyplot is about 0.7 s, and loading
the compiled kernels from numba's cache), which a second worker cannot share. From the two
wall times, with S the fixed start-up and r the time of one run on one worker (T1 = S + n r,
T2 = S + n r / 2), the script also prints the implied S. Peak memory: the maximum resident set
size (``resource.getrusage``, ru_maxrss) of a fresh process doing one full-length run
(cut-in-v1, verify, 30 s), and of a fresh process sweeping with the process pool (the largest
of the parent and any worker, i.e. per process, not the sum); the Python-level peak of one
run from ``tracemalloc`` as well. ``--vehicles``: instead, closed-loop ms per frame (verify,
seed 0, the run's own stage timing) of dense-highway-v1 with its random traffic set to 10, 25,
50 and 100 cars, and the growth exponent b of a least-squares fit ms = a * n^b. Printed,
never asserted.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ONE_RUN = """
import json, resource, tracemalloc
from harness.loop import RunSpec, run_episode
from scenarios.registry import load_scenario
sc = load_scenario("cut-in-v1")
tracemalloc.start()
log = run_episode(sc, RunSpec(policy="verify", seed=0))
peak = tracemalloc.get_traced_memory()[1]
tracemalloc.stop()
print(json.dumps({"frames": len(log.frames), "tracemalloc_peak_mb": peak / 2**20,
                  "maxrss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""

SWEEP = """
import json, resource, sys
from pathlib import Path
from harness.sweeps.bench import make_jobs, run_sweep
from harness.sweeps.store import ResultStore
frames, seeds, out = int(sys.argv[1]) or None, int(sys.argv[2]), Path(sys.argv[3])
jobs = make_jobs([("twin-adjacent-v1",) * 2, ("cut-in-v1",) * 2], range(seeds),
                 ["off", "verify"], max_frames=frames)
run_sweep(jobs, ResultStore(out), executor="process", workers=2)
print(json.dumps({"runs": len(jobs),
                  "parent_maxrss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
                  "worker_maxrss_mb":
                      resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024}))
"""


def throughput(executor: str, workers: int, frames: int | None,
               seeds: int) -> tuple[int, float]:
    from harness.sweeps.bench import make_jobs, run_sweep
    from harness.sweeps.store import ResultStore

    jobs = make_jobs([("twin-adjacent-v1",) * 2, ("cut-in-v1",) * 2], range(seeds),
                     ["off", "verify"], max_frames=frames)
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        counts = run_sweep(jobs, ResultStore(Path(tmp)), executor=executor, workers=workers)
        wall = time.perf_counter() - t0
    if counts["failed"]:
        raise RuntimeError(f"{counts['failed']} runs failed")
    return len(jobs), wall


def vehicles(frames: int) -> None:
    import dataclasses

    import numpy as np

    from harness.loop import RunSpec, run_episode
    from harness.loop.metrics import episode_timing
    from scenarios.registry import load_scenario

    base = load_scenario("dense-highway-v1")
    counts, costs = (10, 25, 50, 100), []
    for n in counts:
        sc = dataclasses.replace(base, traffic=dataclasses.replace(base.traffic, count=n))
        log = run_episode(sc, RunSpec(policy="verify", seed=0, max_frames=frames))
        t = episode_timing(log)
        costs.append(t["total_ms_per_frame"])
        print(f"  {n:3d} cars: {t['total_ms_per_frame']:7.2f} ms/frame (world "
              f"{t['world_ms_per_frame']:.2f}, radar {t['radar_ms_per_frame']:.2f}, tracker "
              f"{t['tracker_ms_per_frame']:.2f})")
    b = np.polyfit(np.log(counts), np.log(costs), 1)[0]
    print(f"growth exponent of ms/frame in the number of cars (10..100): {b:.2f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--executor", choices=("process", "dask"), default="process")
    ap.add_argument("--frames", type=int, default=None,
                    help="frames per run (0.05 s each); default: the scenarios' own length "
                         "(0 also means that), 100 with --vehicles")
    ap.add_argument("--seeds", type=int, default=4)
    ap.add_argument("--vehicles", action="store_true",
                    help="per-frame cost at 10, 25, 50, 100 cars instead")
    args = ap.parse_args()
    if args.vehicles:
        vehicles(args.frames or 100)  # 100 frames of dense traffic per car count by default
        return
    import os

    frames = args.frames or None  # 0 or absent: full length
    length = "full-length runs" if frames is None else f"{frames} frames per run"
    print(f"CPUs: {os.cpu_count()}; executor {args.executor}; {length}; "
          f"load average {os.getloadavg()[0]:.1f} (a load above the CPU count leaves the "
          "second worker no core of its own)")
    rates, walls = {}, {}
    for workers in (1, 2):
        n, walls[workers] = throughput(args.executor, workers, frames, args.seeds)
        rates[workers] = n / walls[workers]
        print(f"  {workers} worker(s): {n} runs in {walls[workers]:.1f} s = "
              f"{rates[workers]:.2f} runs/s")
    print(f"throughput ratio 2 workers / 1 worker (same run): {rates[2] / rates[1]:.2f}; "
          f"load average now {os.getloadavg()[0]:.1f}")
    # T1 = S + n r and T2 = S + n r / 2 (docstring), so S = 2 T2 - T1
    startup = 2 * walls[2] - walls[1]
    share = startup / walls[1]  # s = S / T1, and then the ratio T1 / T2 is 2 / (1 + s)
    print(f"implied fixed start-up S = {startup:.1f} s ({share:.0%} of the 1-worker wall "
          f"time; with it the ratio can reach at most 2 / (1 + s) = {2 / (1 + share):.2f})")
    one = json.loads(subprocess.run([sys.executable, "-c", ONE_RUN], capture_output=True,
                                    text=True, check=True).stdout)
    print(f"one run (cut-in-v1, verify, {one['frames']} frames): peak RSS "
          f"{one['maxrss_mb']:.0f} MB, tracemalloc peak {one['tracemalloc_peak_mb']:.1f} MB")
    with tempfile.TemporaryDirectory() as tmp:
        sw = json.loads(subprocess.run([sys.executable, "-c", SWEEP, str(frames or 0),
                                        str(args.seeds), tmp], capture_output=True,
                                       text=True, check=True).stdout)
    print(f"sweep of {sw['runs']} runs on 2 process workers: parent peak RSS "
          f"{sw['parent_maxrss_mb']:.0f} MB, largest worker peak RSS "
          f"{sw['worker_maxrss_mb']:.0f} MB")


if __name__ == "__main__":
    main()
