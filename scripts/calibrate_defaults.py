"""Write radar/data/default_thresholds.json: the default T1, T2 of the TW I470257 gate.

    .venv/bin/python scripts/calibrate_defaults.py --seed 20261213

A later tool (`acc-harness calibrate`) does the full study; this is the first, reproducible
calibration on the default array, and the file records the command line beside the numbers.
"""

from __future__ import annotations

import argparse
import json
import sys

from radar.calibration import DEFAULT_THRESHOLDS_PATH, CalibrationSpec, calibrate
from radar.config import UniformLinearArray


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=20261213)
    parser.add_argument("--trials", type=int, default=CalibrationSpec().trials)
    parser.add_argument("--out", default=str(DEFAULT_THRESHOLDS_PATH))
    args = parser.parse_args(argv)
    result = calibrate(seed=args.seed, array=UniformLinearArray(),
                       spec=CalibrationSpec(trials=args.trials))
    result["command"] = ("python scripts/calibrate_defaults.py "
                         + " ".join(argv if argv is not None else sys.argv[1:])).strip()
    with open(args.out, "w", encoding="utf-8") as fh:
        json.dump(result, fh, indent=2, sort_keys=True)
        fh.write("\n")
    print(json.dumps(result, indent=2, sort_keys=True))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
