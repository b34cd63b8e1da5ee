"""Resume after a kill inside the imitation phase and between two target-network refreshes.

A kill is an exception raised right after ``log.csv`` got a given row (so the file holds rows
past the last checkpoint, as after a real kill); resuming must give the log, weights and
validation of an unbroken run. Tiny config: 4 demonstrations, 3 imitation epochs, 8 RL
episodes one at a time (all stored), checkpoints every 2 and target refreshes every 4 episodes.
"""

from __future__ import annotations

import pytest

torch = pytest.importorskip("torch")

from run_files import Killed, kill_after_row, log_rows, value_weights  # noqa: E402

from cdplan.train import preset, train  # noqa: E402
from cdplan.train.checkpoint import CHECKPOINT_NAME  # noqa: E402

CFG = preset(
    "smoke",
    il_episodes=4,
    il_epochs=3,
    rl_episodes=8,
    parallel_envs=1,
    batches_per_episode=2,
    target_update=4,
    checkpoint_every=2,
    val_every=4,
    val_cases=2,
    final_val_cases=2,
    # Early RL episodes all time out here; stored, their TD targets come from the target net,
    # so a target net restored wrongly changes the run.
    timeout_episodes="store",
)


def _rows(run_dir):
    return log_rows(run_dir / "log.csv")


@pytest.fixture(scope="module")
def unbroken(tmp_path_factory):
    out = tmp_path_factory.mktemp("unbroken")
    return out, train(CFG, out)


def resume_equals_unbroken(run_dir, unbroken) -> None:
    out, summary = unbroken
    resumed = train(CFG, run_dir, resume=True)
    assert _rows(run_dir) == _rows(out)
    w1, w2 = value_weights(out), value_weights(run_dir)
    assert all(torch.equal(w1[k], w2[k]) for k in w1)
    assert resumed["validation"] == summary["validation"]
    assert (resumed["target_updates"], resumed["memory"]) == (
        summary["target_updates"],
        summary["memory"],
    )


def test_resume_after_a_kill_mid_imitation(unbroken, tmp_path, monkeypatch):
    run = tmp_path / "killed"
    kill_after_row(monkeypatch, "il", 2)  # epoch 2 of 3: no checkpoint yet
    with pytest.raises(Killed):
        train(CFG, run)
    monkeypatch.undo()
    assert [r["phase"] for r in _rows(run)] == ["il", "il"]  # the killed run's partial log
    assert not (run / CHECKPOINT_NAME).exists()
    resume_equals_unbroken(run, unbroken)


def test_resume_after_a_kill_between_target_refreshes(unbroken, tmp_path, monkeypatch):
    run = tmp_path / "killed"
    kill_after_row(monkeypatch, "rl", 7)  # refreshes at 4 and 8; last checkpoint at 6
    with pytest.raises(Killed):
        train(CFG, run)
    monkeypatch.undo()
    assert _rows(run)[-1]["episode"] == "7"  # a row past the checkpoint, to be redone
    ckpt = torch.load(run / CHECKPOINT_NAME, weights_only=True)
    assert (ckpt["episode"], ckpt["target_updates"]) == (6, 1)
    # Between refreshes the target net lags the online one: resume must restore it, not copy.
    value, target = ckpt["value_state"], ckpt["target_state"]
    assert any(not torch.equal(value[k], target[k]) for k in value)
    resume_equals_unbroken(run, unbroken)
