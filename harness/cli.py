"""The acc-harness command line. Bad input is one line on stderr and exit code 2."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from radar.errors import ConfigError

EXIT_USAGE = 2


class UsageError(Exception):
    """A bad command line or input file: reported in one line, exit code 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, no usage dump
        raise UsageError(message)


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number; got {text!r}") from None
    if not value > 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"expected a finite number > 0; got {text!r}")
    return value


def _seed(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an int >= 0; got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected an int >= 0; got {text!r}")
    return value


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="acc-harness", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    demo = sub.add_parser("demo", help="radar demonstration: a twin-vehicle overlap, flagged "
                                       "and resolved")
    demo.add_argument("--seed", type=_seed, default=7, help="noise seed (default 7)")
    demo.add_argument("--range-m", type=_positive_float, default=50.0,
                      help="range of the two cars [m] (default 50)")
    demo.add_argument("--lateral-m", type=_positive_float, default=3.75,
                      help="lateral offset of each car from the ego axis [m] (default 3.75)")
    demo.add_argument("--fidelity", choices=("fast", "cube"), default="fast")
    return parser


def _cmd_demo(args: argparse.Namespace) -> int:
    from harness.demo import format_demo, run_demo
    from radar.config import RadarConfig

    result = run_demo(seed=args.seed, range_m=args.range_m, lateral_m=args.lateral_m,
                      config=RadarConfig(fidelity=args.fidelity))
    print(format_demo(result))
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    try:
        args = build_parser().parse_args(argv)
        return {"demo": _cmd_demo}[args.command](args)
    except (UsageError, ConfigError) as exc:
        print(f"acc-harness: error: {exc}", file=sys.stderr)
        return EXIT_USAGE


if __name__ == "__main__":
    raise SystemExit(main())
