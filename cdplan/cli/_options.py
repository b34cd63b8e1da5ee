"""Option groups several subcommands declare alike (argparse only, nothing heavy imported)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any


def add_run_report_options(p: argparse.ArgumentParser, *, json_help: str) -> None:
    """``--json PATH`` (the run's results as JSON, help text ``json_help``; default None: not
    written) and ``--no-progress`` (no progress bar), for commands that run episodes and report
    them (``cdplan demo``, ``cdplan sim``)."""
    p.add_argument("--json", type=Path, default=None, help=json_help)
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def option_values(args: argparse.Namespace, *names: str) -> dict[str, Any]:
    """``{name: args.name}`` for each of ``names``: the parsed options a command passes on, as
    keywords of the same names, to the function that does its work."""
    return {name: getattr(args, name) for name in names}
