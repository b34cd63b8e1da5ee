"""Option groups several subcommands declare alike (argparse only, nothing heavy imported)."""

from __future__ import annotations

import argparse
from pathlib import Path


def add_run_report_options(p: argparse.ArgumentParser, *, json_help: str) -> None:
    """``--json PATH`` (the run's results as JSON, help text ``json_help``; default None: not
    written) and ``--no-progress`` (no progress bar), for commands that run episodes and report
    them (``cdplan demo``, ``cdplan sim``)."""
    p.add_argument("--json", type=Path, default=None, help=json_help)
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
