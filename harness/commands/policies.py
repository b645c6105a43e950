"""``acc-harness policies``: the policy names, aliases and keys, with choices and defaults.

``acc-harness policies SPEC ...`` also prints the canonical token of each SPEC (exit 2 with
one line on a bad one), the key outputs are filed under.
"""

from __future__ import annotations

import argparse

NAME = "policies"
HELP = "list the policy names, aliases and keys (or canonicalise the given policy tokens)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from harness.commands.args import policy

    parser.add_argument("specs", nargs="*", type=policy, metavar="SPEC",
                        help="policy tokens to print in canonical form, e.g. verify-drop")


def run(args: argparse.Namespace, command_line: str) -> int:
    from harness.loop.policies import policy_table

    if args.specs:
        for spec in args.specs:  # already canonical (the argument type)
            print(spec)
        return 0
    table = policy_table()
    print("policy token: NAME or NAME+key=value+... (e.g. verify+gate=glrt+memory=on)")
    print("names:   " + ", ".join(table["names"])
          + "   (only verify takes keys; always takes order and merge)")
    print("aliases: " + ", ".join(f"{a} = {t}" for a, t in table["aliases"].items()))
    print("keys (canonical order; defaults are left out of the canonical token):")
    width = max(len(k) for k in table["keys"])
    for key, row in table["keys"].items():
        choices = row["choices"] if isinstance(row["choices"], str) \
            else " | ".join(row["choices"])
        print(f"  {key:<{width}}  {choices}; default {row['default']}; for {row['applies']}")
    return 0
