"""Further ``acc-harness`` subcommands, one module each, found by :mod:`harness.cli`.

A command module defines ``NAME`` (the subcommand), ``HELP`` (one line),
``add_arguments(parser)`` and ``run(args, command_line) -> int``. Raise
:class:`harness.cli.UsageError`, a ``ConfigError`` or a ``ScenarioError`` for bad input:
the CLI turns them into one line on stderr and exit code 2.
"""
