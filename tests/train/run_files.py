"""Readers of a training run's files and a stand-in kill, shared by the end-to-end and
resume tests."""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any


def log_rows(path: Path) -> list[dict[str, str]]:
    """The rows of a ``log.csv`` at ``path`` without ``wall_time`` (the one timing column)."""
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    for r in rows:
        r.pop("wall_time")
    return rows


def value_weights(run_dir: Path) -> dict[str, Any]:
    """The value network's state dict saved in ``run_dir/model.pt``."""
    import torch

    return torch.load(run_dir / "model.pt", weights_only=True)["value_state"]


class Killed(Exception):
    """Stands in for SIGKILL: raised out of the trainer at a chosen log row."""


def kill_after_row(monkeypatch: Any, phase: str, episode: int) -> None:
    """Make the trainer raise :class:`Killed` right after it logs this row (so ``log.csv``
    holds rows past the last checkpoint, as after a real kill)."""
    from cdplan.train.trainer import _Run

    log = _Run.log

    def log_then_kill(self: Any, row: dict[str, Any]) -> None:
        log(self, row)
        if row["phase"] == phase and row["episode"] == episode:
            raise Killed(f"{phase} {episode}")

    monkeypatch.setattr(_Run, "log", log_then_kill)
