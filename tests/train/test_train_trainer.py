"""End-to-end training runs (smoke preset): artifacts, determinism, resume, learning."""

from __future__ import annotations

import csv
import json
import re

import pytest
import torch
from run_files import assert_same_run
from run_files import log_rows as _rows

from cdplan.train import TrainConfig, extend, load_decision_module, preset, train
from cdplan.train.trainer import CHECKPOINT_NAME, CSV_COLUMNS, discounted_returns


@pytest.fixture(scope="module")
def smoke_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("smoke")
    summary = train(preset("smoke"), out)
    return out, summary


def test_smoke_run_writes_artifacts(smoke_run):
    out, summary = smoke_run
    for name in ("checkpoint.pt", "model.pt", "summary.json", "log.csv"):
        assert (out / name).is_file(), name
    ckpt = torch.load(out / "checkpoint.pt", weights_only=True)  # tensors + plain config only
    assert ckpt["episode"] == 16 and ckpt["phase"] == "rl"
    on_disk = json.loads((out / "summary.json").read_text())
    assert on_disk["config"] == preset("smoke").to_dict()
    assert on_disk["validation"]["cases"] == 8
    assert set(on_disk["validation"]) >= {"success_rate", "collision_rate", "timeout_rate"}
    with open(out / "log.csv", newline="") as f:
        header = next(csv.reader(f))
    assert tuple(header) == CSV_COLUMNS
    phases = {r["phase"] for r in _rows(out / "log.csv")}
    assert phases == {"il", "rl", "val"}
    module = load_decision_module(out)
    assert module.backbone == "lstm-rl" and module.state == "causal"
    assert summary["episodes"] == 16


def test_two_seeded_runs_are_identical(smoke_run, tmp_path):
    summary2 = train(preset("smoke"), tmp_path / "again")
    assert_same_run(smoke_run, (tmp_path / "again", summary2))


def test_resume_after_a_kill_equals_an_unbroken_run(smoke_run, tmp_path):
    run = tmp_path / "killed"
    stopped = train(preset("smoke"), run, stop_after=8)
    assert stopped == {"stopped_at": 8}
    assert not (run / "summary.json").exists()
    with pytest.raises(ValueError, match=re.escape("already holds a run; pass resume=True")):
        train(preset("smoke"), run)
    with pytest.raises(
        ValueError,
        match=re.escape(
            "resume: config differs from the checkpoint's in ['seed']; resume with the same options"
        ),
    ):
        train(preset("smoke", seed=1), run, resume=True)
    resumed = train(preset("smoke"), run, resume=True)
    assert_same_run(smoke_run, (run, resumed))


def test_resume_may_switch_a_speed_only_field(smoke_run, tmp_path):
    # a run started before lstm_packing existed (its stored config lacks the key) resumes
    # under a preset that turns it on, and finishes with the new value recorded
    run = tmp_path / "killed"
    assert train(preset("smoke"), run, stop_after=8) == {"stopped_at": 8}
    ckpt = run / CHECKPOINT_NAME
    payload = torch.load(ckpt, weights_only=True)
    del payload["config"]["lstm_packing"]
    torch.save(payload, ckpt)
    resumed = train(preset("smoke", lstm_packing=True), run, resume=True)
    assert resumed["episodes"] == smoke_run[1]["episodes"]
    assert resumed["config"]["lstm_packing"] is True


@pytest.mark.slow
def test_zero_obstacle_scene_is_learned(tmp_path):
    # Open space: no obstacles. Timeouts are never stored, so the episode time limit is the
    # default 25 s (exploring episodes must be able to reach the goal to be learned from).
    cfg = preset(
        "smoke",
        obstacles_low=0,
        obstacles_high=0,
        il_epochs=20,
        rl_episodes=48,
        batches_per_episode=25,
        batch_size=64,
        target_update=16,
        time_limit=25.0,
    )
    summary = train(cfg, tmp_path / "open")
    val = summary["validation"]
    assert val["success_rate"] == 1.0
    # 8 m at 1 m/s, done within the 0.3 m radius: 7.75 s driving straight at full speed.
    # The imitation-only policy needs ~12 s here; after 48 RL episodes it is near-straight.
    assert val["nav_time"] <= 9.5
    first = summary["validation_history"][0]["nav_time"]
    assert val["nav_time"] < first


def test_discounted_returns():
    r = discounted_returns([0.0, 0.0, 1.0], 0.25, 1.0, 0.9)
    g = 0.9**0.25
    assert r.tolist() == pytest.approx([g * g, g, 1.0])


def test_config_validation_names_the_field():
    with pytest.raises(ValueError, match=re.escape("backbone: expected one of")):
        TrainConfig(backbone="gru")
    with pytest.raises(
        ValueError, match=re.escape("obstacles: expected 0 <= obstacles_low <= obstacles_high")
    ):
        TrainConfig(obstacles_low=5, obstacles_high=2)
    with pytest.raises(ValueError, match=re.escape("epsilon_start: expected a value in [0, 1]")):
        TrainConfig(epsilon_start=1.5)
    with pytest.raises(ValueError, match=re.escape("preset: expected one of")):
        preset("rapid")
    with pytest.raises(ValueError, match=re.escape("config: unknown fields ['bogus']")):
        TrainConfig.from_dict({"bogus": 1})


def test_epsilon_schedule():
    cfg = preset("paper")
    assert cfg.epsilon(0) == pytest.approx(0.5)
    assert cfg.epsilon(400) == pytest.approx(0.3)
    assert cfg.epsilon(800) == pytest.approx(0.1)
    assert cfg.epsilon(1999) == pytest.approx(0.1)


def test_load_decision_module_rejects_other_files(tmp_path):
    with pytest.raises(
        ValueError, match=re.escape("no model.pt or checkpoint.pt in run directory")
    ):
        load_decision_module(tmp_path)
    torch.save({"format": 99}, tmp_path / "x.pt")
    with pytest.raises(ValueError, match=re.escape("not a cdplan model/checkpoint of format 1")):
        load_decision_module(tmp_path / "x.pt")


def test_timed_out_episodes_are_dropped_unless_stored(tmp_path):
    # 2 s episodes: nobody reaches the goal 8 m away, every episode times out
    cfg = preset("smoke", time_limit=2.0, il_episodes=0, rl_episodes=8, val_cases=0)
    cfg = cfg.replace(final_val_cases=1)
    dropped = train(cfg, tmp_path / "drop")
    assert dropped["memory"] == 0  # Algorithm 1 line 19: only collided or reached episodes
    stored = train(cfg.replace(timeout_episodes="store"), tmp_path / "store")
    assert stored["memory"] > 0
    ckpt = torch.load(tmp_path / "store" / "checkpoint.pt", weights_only=True)
    assert float(ckpt["replay"]["done"].sum()) == 0.0  # truncated: bootstrapped, not terminal
    with pytest.raises(ValueError, match=re.escape("timeout_episodes: expected 'drop' or 'store'")):
        TrainConfig(timeout_episodes="keep")


def test_demonstrations_can_be_left_out_of_the_replay_memory(tmp_path):
    cfg = preset("smoke", rl_episodes=0, val_cases=0, final_val_cases=1)
    kept = train(cfg, tmp_path / "mc")
    assert kept["memory"] > 0 and kept["demonstrations"]["stored"] > 0
    none = train(cfg.replace(demo_targets="none"), tmp_path / "none")
    assert none["memory"] == 0  # imitation still trained on them, the RL memory starts empty
    assert none["demonstrations"]["stored"] == kept["demonstrations"]["stored"]
    with pytest.raises(ValueError, match=re.escape("demo_targets: expected 'mc', 'td' or 'none'")):
        TrainConfig(demo_targets="drop")


def test_extending_a_finished_run_equals_an_unbroken_longer_run(smoke_run, tmp_path):
    out, _ = smoke_run
    cfg = preset("smoke").extended(32)
    assert [cfg.epsilon(e) for e in range(16)] == [preset("smoke").epsilon(e) for e in range(16)]
    assert extend(out, tmp_path / "ext", 32) == cfg
    extended = train(cfg, tmp_path / "ext", resume=True)
    unbroken = train(cfg, tmp_path / "unbroken")
    assert_same_run((tmp_path / "ext", extended), (tmp_path / "unbroken", unbroken))
    with pytest.raises(ValueError, match=re.escape("already holds a run")):
        extend(out, tmp_path / "ext", 64)
    with pytest.raises(
        ValueError, match=re.escape("rl_episodes: expected more than the run's 16, got 16")
    ):
        extend(out, tmp_path / "same", 16)
    with pytest.raises(ValueError, match=re.escape("extend: no checkpoint.pt in run directory")):
        extend(tmp_path / "nothing", tmp_path / "x", 32)


def test_long_preset_is_the_paper_preset_extended():
    assert preset("long") == preset("paper").extended(4000)
