"""The ``cdplan`` command. Each subcommand lives in its own module ``cdplan.cli._<name>``.

A subcommand module declares ``HELP`` (its line in ``cdplan --help``), ``DESCRIPTION`` (the
top of its own ``--help``), optionally ``EPILOG`` and ``FORMATTER_CLASS`` (default
``argparse.HelpFormatter``), and two functions: ``add_arguments(parser)`` (argparse only,
imports nothing heavy at module level) and ``run(args) -> int``. :func:`build_parser` creates
each subparser from these in one loop; heavy layers (torch, gymnasium, pymavlink, viser) are
imported inside ``run`` so ``cdplan --help`` stays fast and works with any subset of extras.
Options several commands share are added by the helpers of :mod:`cdplan.cli._options`.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from .._version import __version__

#: subcommand name -> module, in the order ``--help`` lists them (product first, then the
#: research workflow, then the integrations); add a line here when adding a subcommand.
COMMANDS: dict[str, str] = {
    "demo": "cdplan.cli._demo",
    "sim": "cdplan.cli._sim",
    "train": "cdplan.cli._train",
    "export": "cdplan.cli._export",
    "eval": "cdplan.cli._eval",
    "reproduce": "cdplan.cli._reproduce",
    "sweep": "cdplan.cli._sweep",
    "view": "cdplan.cli._view",
    "mavlink": "cdplan.cli._mavlink",
    "mock-autopilot": "cdplan.cli._mock_autopilot",
}


def build_parser() -> argparse.ArgumentParser:
    """The ``cdplan`` argument parser with every subcommand of :data:`COMMANDS` registered."""
    parser = argparse.ArgumentParser(
        prog="cdplan",
        description="Causal-deconfounded deep-RL motion planner: simulate, train, export, "
        "evaluate, fly (MAVLink) and view.",
    )
    parser.add_argument("--version", action="version", version=f"cdplan {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, module_name in COMMANDS.items():
        module = importlib.import_module(module_name)
        module.add_arguments(
            sub.add_parser(
                name,
                help=module.HELP,
                description=module.DESCRIPTION,
                epilog=getattr(module, "EPILOG", None),
                formatter_class=getattr(module, "FORMATTER_CLASS", argparse.HelpFormatter),
            )
        )
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run ``cdplan`` on ``argv`` (default: ``sys.argv[1:]``); returns the exit status.

    What the subcommand's ``run`` returns (0 = success); 2 for no command or a ``ValueError``
    (bad input: one ``error:`` line on stderr, no traceback); 130 on Ctrl-C. argparse's own
    usage errors exit with status 2 (``SystemExit``).
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    module = importlib.import_module(COMMANDS[args.command])
    try:
        return int(module.run(args) or 0)
    except ValueError as exc:  # bad user input: a clear message, no traceback
        print(f"cdplan {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"cdplan {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
