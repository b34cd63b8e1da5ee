"""A short run to kill, a stand-in kill, readers of a training run's files and the check that
two runs are the same, shared by the end-to-end and resume tests."""

from __future__ import annotations

import csv
from collections.abc import Mapping
from pathlib import Path
from typing import Any

#: Preset changes for a short run to kill and resume: 4 demonstrations, 8 RL episodes of 2 SGD
#: batches each, target refreshes and validations every 4 episodes. Timed-out episodes are
#: stored: the early RL episodes all time out, so their TD targets come from the target net, and
#: a target net restored wrongly changes the run.
KILLABLE_RUN: dict[str, Any] = {
    "il_episodes": 4,
    "rl_episodes": 8,
    "batches_per_episode": 2,
    "target_update": 4,
    "val_every": 4,
    "timeout_episodes": "store",
}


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


def assert_same_run(a: tuple[Path, Mapping[str, Any]], b: tuple[Path, Mapping[str, Any]]) -> None:
    """Runs ``a`` and ``b``, each ``(run folder, summary train() returned)``, are the same run:
    equal ``log.csv`` rows (but the wall time), value weights and final validation."""
    import torch

    (dir_a, summary_a), (dir_b, summary_b) = a, b
    assert log_rows(dir_a / "log.csv") == log_rows(dir_b / "log.csv")
    w1, w2 = value_weights(dir_a), value_weights(dir_b)
    assert all(torch.equal(w1[k], w2[k]) for k in w1)
    assert summary_a["validation"] == summary_b["validation"]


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


def train_killed_after_row(
    monkeypatch: Any, cfg: Any, run_dir: Path, phase: str, episode: int
) -> None:
    """Train ``cfg`` into ``run_dir`` and kill the run right after it logs this row
    (:func:`kill_after_row`); the trainer is restored after (``monkeypatch.undo()``)."""
    import pytest

    from cdplan.train import train

    kill_after_row(monkeypatch, phase, episode)
    with pytest.raises(Killed):
        train(cfg, run_dir)
    monkeypatch.undo()
