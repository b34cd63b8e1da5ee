"""The viewer's attacked case i is the episode ``cdplan eval`` scores for case i."""

from __future__ import annotations

import re

import numpy as np
import pytest

from cdplan.eval.figures import record_trajectory
from cdplan.eval.runner import run_chunk
from cdplan.eval.testsets import TestSet
from cdplan.sim import Attack, attack_episode_seed, resolve_model
from cdplan.viz import CaseSpec, live_model

SEED, INDEX, P_D, DELTA = 3, 7, 0.4, 1.0


@pytest.mark.parametrize("planner", ["orca", "cd-lstm-rl"])
def test_viewer_attacked_case_equals_the_eval_episode(planner):
    spec = CaseSpec(obstacles=5, seed=SEED, index=INDEX, attack_p=P_D, attack_delta=DELTA)
    viewer = live_model(spec, [planner])
    viewer.run_to_end()
    track = viewer.episode.tracks[0]
    assert sum(f.perceived_pos is not None for f in track.frames) >= 3  # the attack acted

    tset = TestSet("t", 5, cases=1, seed=SEED, start=INDEX, attack=Attack(P_D, DELTA))
    model = resolve_model(planner)
    (record,), _ = run_chunk(model, tset, INDEX, INDEX + 1)  # what cdplan eval scores
    assert record["case_index"] == INDEX
    assert (record["outcome"], record["steps"]) == (track.outcome, len(track.frames) - 1)
    metrics = track.metrics(gamma=0.9, dt=0.25)
    assert metrics.discounted_reward == pytest.approx(record["reward"], abs=1e-12)
    # Same trajectory, tick by tick (eval's per-tick positions from the same runner rules).
    traj = record_trajectory(model, tset)
    np.testing.assert_array_equal(np.array([f.robot_pos for f in track.frames]), traj["robot"])

    # The attack-free episode of the same case is a different one (the seed matters).
    clean = live_model(CaseSpec(obstacles=5, seed=SEED, index=INDEX), [planner])
    clean.run_to_end()
    clean_pos = [f.robot_pos for f in clean.episode.tracks[0].frames]
    assert len(clean_pos) != len(track.frames) or not np.array_equal(clean_pos, traj["robot"])


def test_attack_episode_seed_is_the_seed_sequence_rule():
    want = int(np.random.SeedSequence([SEED, INDEX]).generate_state(1)[0])
    assert attack_episode_seed(SEED, INDEX) == want
    assert attack_episode_seed(SEED, INDEX + 1) != want


@pytest.mark.parametrize(("seed", "index", "name"), [(-1, 0, "attack_seed"), (0, 1.5, "index")])
def test_attack_episode_seed_rejects_bad_values(seed, index, name):
    with pytest.raises(ValueError, match=re.escape(f"{name}: expected an integer >= 0, got")):
        attack_episode_seed(seed, index)
