"""The acc-harness command line. Bad input is one line on stderr and exit code 2."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from radar.errors import ConfigError
from scenarios.errors import ScenarioError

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


def _int_at_least(minimum: int):
    """An argparse type: an int >= ``minimum``, with the CLI's one error wording."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"expected an int >= {minimum}; got {text!r}") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"expected an int >= {minimum}; got {text!r}")
        return value
    return parse


_seed = _int_at_least(0)
_seed_count = _int_at_least(1)


def _gif_path(text: str) -> str:
    from pathlib import Path

    if Path(text).suffix.lower() != ".gif":
        raise argparse.ArgumentTypeError(f"expected a file name ending in .gif; got {text!r}")
    return text


def _policy_list(text: str) -> tuple[str, ...]:
    from harness.policies import POLICIES

    names = tuple(p.strip() for p in text.split(",") if p.strip())
    bad = [p for p in names if p not in POLICIES]
    if bad or not names:
        raise argparse.ArgumentTypeError(
            f"expected a comma-separated list of {', '.join(POLICIES)}; got {text!r}")
    return names


def _verifier_options(parser: argparse.ArgumentParser) -> None:
    from harness.policies import VERIFIERS

    parser.add_argument("--verifier", choices=VERIFIERS, default="patent",
                        help="the gate of the verify policies (default patent)")
    parser.add_argument("--thresholds", default=None, metavar="FILE",
                        help="T1, T2 from a thresholds.json (acc-harness calibrate) instead of "
                             "the shipped defaults")


def _verifier_config(args: argparse.Namespace):
    from radar.calibration import load_verifier_config

    return None if args.thresholds is None else load_verifier_config(args.thresholds)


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

    sub.add_parser("scenarios", help="list the registered scenarios")

    from harness.policies import POLICIES

    run = sub.add_parser("run", help="one closed-loop run: frames.jsonl and metrics.json")
    run.add_argument("--scenario", required=True, help="registered name or path to a .toml")
    run.add_argument("--policy", required=True, choices=POLICIES)
    run.add_argument("--seed", type=_seed, default=0)
    run.add_argument("--out", required=True, help="output folder")
    run.add_argument("--max-frames", type=_seed_count, default=None)
    run.add_argument("--video", type=_gif_path, default=None, metavar="FILE.gif",
                     help="also render the run (traffic, detections, tracks, lead, overlaps) "
                          "as a GIF")
    _verifier_options(run)
    run.add_argument("--video-stride", type=_seed_count, default=None, metavar="K",
                     help="keep every K-th frame in the video (default 2)")

    cmp_ = sub.add_parser("compare", help="policies on the same scenario and seeds, paired")
    cmp_.add_argument("--scenario", required=True, help="registered name or path to a .toml")
    cmp_.add_argument("--seeds", type=_seed_count, required=True, help="seeds 0..N-1")
    cmp_.add_argument("--policies", type=_policy_list, default=None,
                      help="comma-separated (default off,verify,always,oracle)")
    cmp_.add_argument("--out", required=True, help="output folder")
    cmp_.add_argument("--open-loop", action="store_true",
                      help="replay the oracle run's traffic through every policy")
    cmp_.add_argument("--max-frames", type=_seed_count, default=None)
    cmp_.add_argument("--no-progress", action="store_true")
    _verifier_options(cmp_)
    for module in _command_modules():
        module.add_arguments(sub.add_parser(module.NAME, help=module.HELP))
    return parser


def _command_modules() -> list:
    """The modules of :mod:`harness.commands`, in name order."""
    import importlib
    import pkgutil

    import harness.commands

    return [importlib.import_module(f"harness.commands.{info.name}")
            for info in sorted(pkgutil.iter_modules(harness.commands.__path__),
                               key=lambda i: i.name)]


def _command_line(argv: Sequence[str] | None) -> str:
    return "acc-harness " + " ".join(sys.argv[1:] if argv is None else argv)


def _cmd_scenarios(args: argparse.Namespace) -> int:
    from scenarios.registry import list_scenarios

    rows = list_scenarios()
    width = max(len(name) for name, _ in rows)
    for name, description in rows:
        print(f"{name:<{width}}  {description}")
    return 0


def _cmd_run(args: argparse.Namespace, argv: Sequence[str] | None) -> int:
    from pathlib import Path

    from harness.loop import RunSpec, run_episode
    from harness.metrics import episode_metrics, episode_timing
    from harness.report import write_run
    from scenarios.registry import load_scenario

    if args.video_stride is not None and args.video is None:
        raise UsageError("argument --video-stride: needs --video FILE.gif")
    scenario = load_scenario(args.scenario)
    recorder = None
    if args.video is not None:
        from harness.video import DEFAULT_STRIDE, VideoRecorder

        recorder = VideoRecorder(stride=args.video_stride or DEFAULT_STRIDE,
                                 title=f"{scenario.name} / {args.policy} / seed {args.seed}")
    log = run_episode(scenario, RunSpec(policy=args.policy, seed=args.seed,
                                        max_frames=args.max_frames,
                                        verifier=_verifier_config(args),
                                        detector=args.verifier), frame_hook=recorder)
    metrics = episode_metrics(log)
    write_run(Path(args.out), log, metrics, episode_timing(log), _command_line(argv))
    print(f"{scenario.name} / {args.policy} / seed {args.seed}: {len(log.frames)} frames, "
          f"collisions {metrics['collisions']}, phantom brakes "
          f"{metrics['phantom_brake_events']}, min TTC {metrics['min_ttc_s']:.2f} s "
          f"-> {args.out}/metrics.json")
    if recorder is not None:
        recorder.save(args.video)
        print(f"video: {len(recorder.images)} frames (every {recorder.stride}) -> {args.video}")
    return 0


def _cmd_compare(args: argparse.Namespace, argv: Sequence[str] | None) -> int:
    import json
    from pathlib import Path

    from tqdm import tqdm

    from harness.compare import DEFAULT_POLICIES, PLOT_KEYS, compare_policies, summary_markdown
    from harness.loop import RunSpec
    from harness.report import json_ready, plot_metrics, plot_time_series, write_atomic
    from scenarios.registry import load_scenario

    scenario = load_scenario(args.scenario)
    policies = args.policies or DEFAULT_POLICIES
    seeds = list(range(args.seeds))
    out = Path(args.out)
    with tqdm(total=len(policies) * len(seeds), unit="run", disable=args.no_progress,
              file=sys.stderr) as bar:
        result = compare_policies(scenario, seeds=seeds, policies=policies,
                                  open_loop=args.open_loop,
                                  base_spec=RunSpec(policy="off", seed=0,
                                                    max_frames=args.max_frames,
                                                    verifier=_verifier_config(args),
                                                    detector=args.verifier),
                                  progress=lambda label: (bar.set_postfix_str(label),
                                                          bar.update(1)))
    summary = dict(result.summary, command=_command_line(argv))
    write_atomic(out / "summary.json", json.dumps(json_ready(summary), indent=2,
                                                  sort_keys=True) + "\n")
    table = summary_markdown(summary)
    write_atomic(out / "summary.md", table)
    plot_metrics(out / "metrics.png", {p: s["per_seed"] for p, s in summary["policies"].items()},
                 PLOT_KEYS, f"{scenario.name}, {len(seeds)} seeds")
    plot_time_series(out / "timeseries_seed0.png", {p: logs[0] for p, logs in
                                                    result.logs.items()})
    print(table)
    return 0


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
        if args.command == "demo":
            return _cmd_demo(args)
        if args.command == "scenarios":
            return _cmd_scenarios(args)
        if args.command == "run":
            return _cmd_run(args, argv)
        if args.command == "compare":
            return _cmd_compare(args, argv)
        module = next(m for m in _command_modules() if m.NAME == args.command)
        return module.run(args, _command_line(argv))
    except (UsageError, ConfigError, ScenarioError) as exc:
        print(f"acc-harness: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except OSError as exc:  # an output path that cannot be written: bad input, not a crash
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"acc-harness: error: cannot write {where}{exc.strerror or exc}", file=sys.stderr)
        return EXIT_USAGE


if __name__ == "__main__":
    raise SystemExit(main())
