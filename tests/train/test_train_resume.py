"""Resume after a kill inside the imitation phase and between two target-network refreshes.

A kill is an exception raised right after ``log.csv`` got a given row (so the file holds rows
past the last checkpoint, as after a real kill); resuming must give the log, weights and
validation of an unbroken run. Tiny config: 4 demonstrations, 3 imitation epochs, 8 RL
episodes one at a time (all stored), checkpoints every 2 and target refreshes every 4 episodes.
"""

from __future__ import annotations

import pytest

torch = pytest.importorskip("torch")

from run_files import KILLABLE_RUN, assert_same_run, log_rows, train_killed_after_row  # noqa: E402

from cdplan.train import preset, train  # noqa: E402
from cdplan.train.checkpoint import CHECKPOINT_NAME  # noqa: E402

# The short run to kill (timed-out episodes stored: a target net restored wrongly changes it),
# RL episodes one at a time, checkpoints every 2 episodes.
CFG = preset(
    "smoke",
    **KILLABLE_RUN,
    il_epochs=3,
    parallel_envs=1,
    checkpoint_every=2,
    val_cases=2,
    final_val_cases=2,
)


def _rows(run_dir):
    return log_rows(run_dir / "log.csv")


@pytest.fixture(scope="module")
def unbroken(tmp_path_factory):
    out = tmp_path_factory.mktemp("unbroken")
    return out, train(CFG, out)


def resume_equals_unbroken(run_dir, unbroken) -> None:
    _, summary = unbroken
    resumed = train(CFG, run_dir, resume=True)
    assert_same_run(unbroken, (run_dir, resumed))
    assert (resumed["target_updates"], resumed["memory"]) == (
        summary["target_updates"],
        summary["memory"],
    )


def test_resume_after_a_kill_mid_imitation(unbroken, tmp_path, monkeypatch):
    run = tmp_path / "killed"
    train_killed_after_row(monkeypatch, CFG, run, "il", 2)  # epoch 2 of 3: no checkpoint yet
    assert [r["phase"] for r in _rows(run)] == ["il", "il"]  # the killed run's partial log
    assert not (run / CHECKPOINT_NAME).exists()
    resume_equals_unbroken(run, unbroken)


def test_resume_after_a_kill_between_target_refreshes(unbroken, tmp_path, monkeypatch):
    run = tmp_path / "killed"
    # refreshes at 4 and 8; last checkpoint at 6
    train_killed_after_row(monkeypatch, CFG, run, "rl", 7)
    assert _rows(run)[-1]["episode"] == "7"  # a row past the checkpoint, to be redone
    ckpt = torch.load(run / CHECKPOINT_NAME, weights_only=True)
    assert (ckpt["episode"], ckpt["target_updates"]) == (6, 1)
    # Between refreshes the target net lags the online one: resume must restore it, not copy.
    value, target = ckpt["value_state"], ckpt["target_state"]
    assert any(not torch.equal(value[k], target[k]) for k in value)
    resume_equals_unbroken(run, unbroken)


def test_a_run_with_the_fast_presets_options_resumes_as_unbroken(tmp_path, monkeypatch):
    # Adam (fused), the annealed rate, the packed LSTM, decisions in onnxruntime and episode
    # workers running the RL groups too: a resumed run still gives the log, weights and
    # validation of an unbroken one
    cfg = CFG.replace(
        optimizer="adam",
        rl_lr_final=0.1,
        lstm_packing=True,
        onnx_rollouts=True,
        episode_workers=2,
        exploration_seeding="episode",
    )
    unbroken = (tmp_path / "unbroken", train(cfg, tmp_path / "unbroken"))
    run = tmp_path / "killed"
    train_killed_after_row(monkeypatch, cfg, run, "rl", 7)
    assert_same_run(unbroken, (run, train(cfg, run, resume=True)))
