"""Argument checks run before a command starts its work (and before torch is imported).

Output paths are checked up front, so a bad path costs no run.

The writers create missing parent folders, so a path is writable when its nearest existing
ancestor is a folder a file can be created in. That is probed by creating (and removing) a temp
file there: ``os.access`` says yes to root even on read-only or virtual filesystems (/proc).
Each error is a ``ValueError`` naming the flag (the CLI prints it as one line, exit 2).
"""

from __future__ import annotations

import argparse
import os
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path


def check_min(value: int | None, minimum: int, *, flag: str) -> None:
    """``value >= minimum`` (``None``: the option was not given, passes)."""
    if value is not None and value < minimum:
        raise ValueError(f"{flag}: expected >= {minimum}, got {value}")


def _nearest_existing(path: Path) -> Path:
    p = path
    while not p.exists() and p != p.parent:
        p = p.parent
    return p


def _check_can_create_in(folder: Path, *, flag: str, path: Path) -> None:
    """A file can be created in ``folder`` (or below it), else ``ValueError`` naming ``flag``."""
    anc = _nearest_existing(folder)
    if not anc.is_dir():
        raise ValueError(f"{flag}: cannot write {str(path)!r}: {str(anc)!r} is not a folder")
    try:  # an anonymous temp file: nothing is left behind, whatever happens
        with tempfile.TemporaryFile(dir=anc, prefix=".cdplan-write-check."):
            pass
    except OSError as exc:
        raise ValueError(
            f"{flag}: cannot write {str(path)!r}: folder {str(anc)!r} is not writable "
            f"({exc.strerror})"
        ) from None


def check_output_file(path: str | os.PathLike[str] | None, *, flag: str) -> None:
    """``path`` can be written as a file: not a folder, its folder exists or can be created.

    ``None`` (an output that was not asked for) passes.
    """
    if path is None:
        return
    p = Path(path)
    if p.is_dir():
        raise ValueError(f"{flag}: expected a file path, got the folder {str(p)!r}")
    _check_can_create_in(p.parent, flag=flag, path=p)


def check_output_dir(path: str | os.PathLike[str], *, flag: str) -> None:
    """``path`` is, or can be created as, a folder that files can be written in."""
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise ValueError(f"{flag}: expected a folder, got the file {str(p)!r}")
    _check_can_create_in(p, flag=flag, path=p)


def _dest(flag: str) -> str:
    """The ``argparse`` attribute of a flag as the errors name it: ``--attack-seed`` ->
    ``attack_seed``, ``-o/--output`` -> ``output`` (the long form)."""
    return flag.rsplit("/", 1)[-1].removeprefix("--").replace("-", "_")


def check_options(
    args: argparse.Namespace,
    *,
    minimums: Mapping[str, int] | None = None,
    files: Sequence[str] = (),
) -> None:
    """The common up-front checks of a command's parsed options, in this order: each
    ``minimums`` flag's value ``>=`` its minimum (:func:`check_min`), then each ``files`` flag's
    path writable as a file (:func:`check_output_file`). Flags are as the errors name them
    (``"--cases"``, ``"-o/--output"``); the value is the attribute argparse stores them in.
    """
    for flag, minimum in (minimums or {}).items():
        check_min(getattr(args, _dest(flag)), minimum, flag=flag)
    for flag in files:
        check_output_file(getattr(args, _dest(flag)), flag=flag)
