"""ViewerModel and the live runners, stepped without viser's browser side."""

from __future__ import annotations

import re

import numpy as np
import pytest

from cdplan.runtime import bundled_model_path
from cdplan.sim import CrowdNavEnv, ORCAPolicy, available_models, make_cases, run_episode
from cdplan.viz import CaseSpec, Episode, ViewerModel, live_model


def test_live_model_logs_what_the_simulator_does():
    spec = CaseSpec(obstacles=5, seed=1)
    model = live_model(spec, ["orca"])
    n = model.run_to_end()
    track = model.episode.tracks[0]
    assert track.done and track.outcome in ("success", "collision", "timeout")
    # The same case and policy run by the simulator's own episode runner agree tick by tick.
    (case,) = make_cases("circle-crossing", 1, 5, "test", 1)
    env = CrowdNavEnv("circle-crossing", 5)
    record = run_episode(env, ORCAPolicy(time_step=env.time_step), case)
    assert record.outcome == track.outcome
    assert n == len(track.frames) == record.steps + 1
    assert track.frames[-1].t == pytest.approx(record.steps * 0.25)
    metrics = track.metrics(gamma=0.9, dt=0.25)
    assert metrics.min_distance_m == pytest.approx(record.min_distance)
    assert metrics.discounted_reward == pytest.approx(record.reward)


def test_advance_replays_recorded_frames_before_simulating():
    model = live_model(CaseSpec(obstacles=3, seed=2), ["straight"])
    for _ in range(4):
        assert model.advance()
    assert model.cursor == 4 and model.n_ticks == 5
    assert model.seek(1) == 1
    assert model.advance() and model.cursor == 2 and model.n_ticks == 5  # replay, no new frame
    assert model.seek(99) == 4  # clamped to the frames so far
    model.run_to_end()
    model.seek(model.n_ticks - 1)
    assert model.at_end and not model.advance()


def test_replay_only_model_never_simulates():
    live = live_model(CaseSpec(obstacles=2, seed=0), ["straight"])
    live.run_to_end()
    model = ViewerModel(Episode.from_json(live.episode.to_json()))
    steps = 0
    while model.advance():
        steps += 1
    assert steps == live.n_ticks - 1 and not model.live and model.at_end


def test_compare_mode_shares_the_case_and_the_obstacles():
    model = live_model(CaseSpec(obstacles=6, seed=4), ["orca", "straight"])
    model.run_to_end()
    a, b = model.episode.tracks
    assert (a.name, b.name) == ("orca", "straight")
    np.testing.assert_array_equal(a.frames[0].robot_pos, b.frames[0].robot_pos)
    # The robot is invisible to the obstacles: both envs move them identically.
    for fa, fb in zip(a.frames, b.frames, strict=False):
        np.testing.assert_allclose(fa.obstacles, fb.obstacles)


def test_attack_disturbs_only_what_the_planner_sees():
    clean = live_model(CaseSpec(obstacles=4, seed=5), ["straight"])
    hit = live_model(CaseSpec(obstacles=4, seed=5, attack_p=1.0, attack_delta=0.5), ["straight"])
    clean.run_to_end(), hit.run_to_end()
    frames = hit.episode.tracks[0].frames
    assert all(f.perceived_pos is not None for f in frames)
    for f in frames:
        assert np.all(np.abs(f.perceived_pos - f.robot_pos) <= 0.5 + 1e-6)
    # The straight policy heads for the goal from where it thinks it is: the true path differs.
    assert not np.allclose(frames[1].robot_pos, clean.episode.tracks[0].frames[1].robot_pos)


def test_bad_planner_and_case_inputs_raise_clear_errors(tmp_path):
    message = (
        "planner: expected a bundled planner ['cd-lstm-rl', 'lstm-rl'] ('bundled' = 'cd-lstm-rl'), "
        "a baseline ['orca', 'straight'], an .onnx file or a run directory holding model.onnx, "
        "got 'sarl'"
    )
    with pytest.raises(ValueError, match=re.escape(message)):
        live_model(CaseSpec(), ["sarl"])
    missing = str(tmp_path / "missing.onnx")
    with pytest.raises(
        ValueError,
        match=re.escape(f"planner: no such file {missing!r}"),
    ):
        live_model(CaseSpec(), ["orca", missing])
    with pytest.raises(ValueError, match=re.escape("planners: expected one or two")):
        live_model(CaseSpec(), ["orca", "orca", "orca"])
    with pytest.raises(
        ValueError, match=re.escape("attack_p: expected a probability in [0, 1], got 1.5")
    ):
        CaseSpec(attack_p=1.5)
    with pytest.raises(ValueError, match=re.escape("obstacles: expected an integer >= 0, got -1")):
        CaseSpec(obstacles=-1)
    model = live_model(CaseSpec(obstacles=1), ["orca"])
    with pytest.raises(ValueError, match=re.escape("runners: expected one per track (1), got 2")):
        ViewerModel(model.episode, model.runners * 2)


HAVE_BUNDLED = all(bundled_model_path(n).is_file() for n in ("cd-lstm-rl", "lstm-rl"))


@pytest.mark.skipif(not HAVE_BUNDLED, reason="bundled models not in cdplan/models yet")
def test_bundled_planners_side_by_side_and_by_path():
    model = live_model(CaseSpec(obstacles=5, seed=0, index=3), ["cd-lstm-rl", "lstm-rl"])
    assert "cd-lstm-rl" in available_models() and "lstm-rl" in available_models()
    for _ in range(6):
        model.advance()
    causal, plain = model.episode.tracks
    assert (causal.name, plain.name) == ("cd-lstm-rl", "lstm-rl")
    assert len(causal.frames) == len(plain.frames) == 7
    by_path = live_model(
        CaseSpec(obstacles=5, seed=0, index=3), [str(bundled_model_path("lstm-rl"))]
    )
    for _ in range(6):
        by_path.advance()
    for a, b in zip(by_path.episode.tracks[0].frames, plain.frames, strict=True):
        np.testing.assert_allclose(a.robot_pos, b.robot_pos)
