"""Readers of a training run's files, shared by the end-to-end and resume tests."""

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
