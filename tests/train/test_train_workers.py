"""Episode worker processes (``episode_workers``) run the episodes one process runs."""

from __future__ import annotations

import re

import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("gymnasium")

from run_files import log_rows  # noqa: E402

from cdplan.train import train  # noqa: E402
from cdplan.train.config import preset  # noqa: E402
from cdplan.train.rollout import exploration_rngs  # noqa: E402
from cdplan.train.workers import EpisodeWorkers, episode_blocks  # noqa: E402


def test_blocks_are_whole_lockstep_groups_the_first_the_largest():
    assert episode_blocks(200, 8, 2) == [(0, 104), (104, 200)]
    assert episode_blocks(20, 8, 2) == [(0, 16), (16, 20)]
    assert episode_blocks(8, 8, 3) == [(0, 8)]  # one group: nothing for the workers
    assert episode_blocks(0, 8, 2) == []
    assert episode_blocks(30, 4, 3) == [(0, 12), (12, 24), (24, 30)]  # 8 groups: 3, 3, 2


def test_blocks_reject_impossible_layouts():
    with pytest.raises(ValueError, match=re.escape("got 10, 0, 2")):
        episode_blocks(10, 0, 2)


def test_an_episode_explores_from_its_own_stream():
    cfg = preset("smoke")
    a, b = exploration_rngs(cfg, [1008, 1009]), exploration_rngs(cfg, [1009])
    assert b[0].random() == a[1].random() != a[0].random()  # by case index, not position
    other = exploration_rngs(cfg.replace(seed=1), [1009])[0]
    assert other.random() != exploration_rngs(cfg, [1009])[0].random()


def test_per_episode_streams_are_another_run_than_the_shared_generator(tmp_path):
    cfg = preset("smoke", il_episodes=8, rl_episodes=8)
    train(cfg, tmp_path / "run")
    train(cfg.replace(exploration_seeding="episode"), tmp_path / "episode")
    rows = [log_rows(tmp_path / d / "log.csv") for d in ("run", "episode")]
    assert [r for r in rows[0] if r["phase"] == "il"] == [r for r in rows[1] if r["phase"] == "il"]
    assert rows[0] != rows[1]  # the same imitation, then other exploration draws


def test_an_unknown_exploration_seeding_is_rejected():
    with pytest.raises(ValueError, match=r"^exploration_seeding: expected 'run' or 'episode'"):
        preset("smoke", exploration_seeding="tick")


def test_workers_need_at_least_two():
    with pytest.raises(ValueError, match=re.escape("workers: expected an integer >= 2, got 1")):
        EpisodeWorkers(preset("smoke"), 1)


@pytest.mark.parametrize("onnx_rollouts", [False, True])
@pytest.mark.parametrize("exploration_seeding", ["run", "episode"])
def test_a_run_with_an_episode_worker_is_the_run_of_one_process(
    tmp_path, onnx_rollouts, exploration_seeding
):
    # with per-episode exploration streams the RL groups are spread over the workers too
    cfg = preset(
        "smoke",
        il_episodes=20,
        rl_episodes=8,
        val_cases=12,
        final_val_cases=20,
        onnx_rollouts=onnx_rollouts,
        exploration_seeding=exploration_seeding,
    )
    one = train(cfg, tmp_path / "one")
    two = train(cfg.replace(episode_workers=2), tmp_path / "two")
    # the same demonstrations (so the same imitation), RL episodes and validations
    assert two["demonstrations"] == one["demonstrations"]
    assert log_rows(tmp_path / "two" / "log.csv") == log_rows(tmp_path / "one" / "log.csv")
    assert two["validation_history"] == one["validation_history"]
    w1 = torch.load(tmp_path / "one" / "model.pt", weights_only=True)["value_state"]
    w2 = torch.load(tmp_path / "two" / "model.pt", weights_only=True)["value_state"]
    assert all(torch.equal(w1[k], w2[k]) for k in w1)
    assert two["config"]["episode_workers"] == 2


def test_a_failing_block_is_raised_in_the_trainer():
    workers = EpisodeWorkers(preset("smoke"), 2)
    try:
        wait = workers.run("val", [(0, 4)], {"module": {}})  # no module config: it fails
        with pytest.raises(RuntimeError, match="episode worker failed: KeyError"):
            wait()
    finally:
        workers.close()
    assert workers.procs == []
