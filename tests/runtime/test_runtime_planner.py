"""Planner behaviour: commands, history (first-tick rule, reset), batching, n = 0, fixed shapes."""

from __future__ import annotations

import re

import numpy as np
import onnxruntime as ort
import pytest

from cdplan.runtime import Command, Observation, Planner, action_set

TIE = 1e-5


def _graph(path, feed):
    sess = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    return sess.run(["q", "action", "velocity"], feed)


def _feed(obs: Observation, past=(), actions=(), lags=(1,), action_lags=(1,)):
    def put(o: Observation, suffix: str, d: dict) -> None:
        d["robot" + suffix] = o.robot_vector()[None].astype(np.float32)
        d["obstacles" + suffix] = o.obstacles[None].astype(np.float32)
        d["obstacle_mask" + suffix] = np.ones((1, o.n_obstacles), np.float32)

    d: dict = {}
    put(obs, "", d)
    for k, p in zip(lags, past, strict=False):
        put(p, f"_lag{k}", d)
    for m, a in zip(action_lags, actions, strict=False):
        d[f"action_lag{m}"] = np.asarray(a, np.float32).reshape(1, 2)
    return d


def _same_decision(a: Command, b: Command) -> None:
    np.testing.assert_allclose(a.q, b.q, atol=1e-5)
    top2 = np.sort(a.q)[-2:]
    if top2[1] - top2[0] >= TIE:
        assert a.action == b.action
        np.testing.assert_allclose(a.velocity, b.velocity, atol=1e-6)


def test_command_is_one_of_the_models_actions(model_dir, make_obs):
    planner = Planner.load(model_dir / "causal.onnx")
    rng = np.random.default_rng(0)
    for n in (0, 1, 5, 12):
        obs = make_obs(rng, n)
        cmd = planner.step(obs, return_q=True)
        assert isinstance(cmd, Command)
        assert 0 <= cmd.action < 81
        assert cmd.q.shape == (81,) and np.all(np.isfinite(cmd.q))
        assert cmd.action == int(np.argmax(cmd.q))
        np.testing.assert_allclose(cmd.velocity, action_set(obs.v_pref)[cmd.action], atol=1e-6)
        assert not cmd.velocity.flags.writeable
    assert planner.step(make_obs(rng, 3)).q is None


def test_zero_obstacles_gives_a_command(model_dir):
    planner = Planner.load(model_dir / "causal.onnx")
    obs = Observation.create(robot_pos=[0, -4], robot_vel=[0, 0], goal=[0, 4])
    cmd = planner.step(obs, return_q=True)
    assert obs.n_obstacles == 0 and np.all(np.isfinite(cmd.q))


def test_mapping_layout_equals_observation(model_dir, make_obs):
    obs = make_obs(np.random.default_rng(1), 4)
    a = Planner.load(model_dir / "causal.onnx").step(obs, return_q=True)
    b = Planner.load(model_dir / "causal.onnx").step(obs.to_dict(max_obstacles=10), return_q=True)
    _same_decision(a, b)


def test_step_equals_the_graph(model_dir, make_obs):
    obs = make_obs(np.random.default_rng(2), 6)
    cmd = Planner.load(model_dir / "causal.onnx").step(obs, return_q=True)
    q, action, _ = _graph(model_dir / "causal.onnx", _feed(obs))
    np.testing.assert_allclose(cmd.q, q[0], atol=1e-6)
    assert cmd.action == int(action[0])


def test_first_tick_rule_and_history_for_observation_lags(model_dir, make_obs):
    """v6 needs S_{t-1}: at the first tick it is the first observation repeated."""
    path = model_dir / "v6.onnx"
    planner = Planner.load(path)
    assert planner.input_names[3:] == ("robot_lag1", "obstacles_lag1", "obstacle_mask_lag1")
    rng = np.random.default_rng(3)
    o1, o2, o3 = make_obs(rng, 3), make_obs(rng, 0), make_obs(rng, 5)
    for obs, past in ((o1, o1), (o2, o1), (o3, o2)):
        cmd = planner.step(obs, return_q=True)
        q, _, _ = _graph(path, _feed(obs, past=[past]))
        np.testing.assert_allclose(cmd.q, q[0], atol=1e-6)


def test_first_tick_rule_and_history_for_action_lags(model_dir, make_obs):
    """v5 needs v_{t-1}: zero at the first tick, then the velocity commanded last tick."""
    path = model_dir / "v5.onnx"
    planner = Planner.load(path)
    assert planner.input_names[3:] == ("action_lag1",)
    rng = np.random.default_rng(4)
    prev = np.zeros(2)
    for n in (2, 7, 0):
        obs = make_obs(rng, n)
        cmd = planner.step(obs, return_q=True)
        q, _, _ = _graph(path, _feed(obs, actions=[prev]))
        np.testing.assert_allclose(cmd.q, q[0], atol=1e-6)
        prev = cmd.velocity


@pytest.mark.parametrize("state", ["v5", "v6"])
def test_reset_then_steps_equals_a_fresh_planner(model_dir, make_obs, state):
    rng = np.random.default_rng(5)
    episode_a = [make_obs(rng, n) for n in (3, 4, 5)]
    episode_b = [make_obs(rng, n) for n in (1, 0, 6, 2)]
    used = Planner.load(model_dir / f"{state}.onnx")
    for o in episode_a:
        used.step(o)
    used.reset()
    fresh = Planner.load(model_dir / f"{state}.onnx")
    for o in episode_b:
        _same_decision(used.step(o, return_q=True), fresh.step(o, return_q=True))


@pytest.mark.parametrize("state", ["causal", "v5", "v6"])
def test_step_batch_equals_looped_step(model_dir, make_obs, state):
    rng = np.random.default_rng(6)
    path = model_dir / f"{state}.onnx"
    batch = Planner.load(path)
    singles = [Planner.load(path) for _ in range(3)]
    for _ in range(3):  # several ticks so the per-robot history is exercised
        obs = [make_obs(rng, int(n)) for n in rng.integers(0, 8, size=3)]
        for cmd, single, o in zip(batch.step_batch(obs, return_q=True), singles, obs, strict=True):
            _same_decision(cmd, single.step(o, return_q=True))


def test_step_batch_robot_count_is_fixed_until_reset(model_dir, make_obs):
    planner = Planner.load(model_dir / "causal.onnx")
    rng = np.random.default_rng(7)
    planner.step_batch([make_obs(rng, 1), make_obs(rng, 2)])
    with pytest.raises(
        ValueError,
        match=re.escape(
            "observations: expected 2 robots (as in the first step_batch after reset()), got 3; "
            "call reset() to change the count"
        ),
    ):
        planner.step_batch([make_obs(rng, 1)] * 3)
    planner.reset(robot=1)
    with pytest.raises(ValueError, match=re.escape("robot: expected an index in [0, 2)")):
        planner.reset(robot=2)
    planner.reset()
    assert len(planner.step_batch([make_obs(rng, 1)] * 3)) == 3


def test_fixed_shape_model_matches_dynamic_and_refuses_too_many(model_dir, make_obs):
    fixed = Planner.load(model_dir / "fixed8.onnx")
    dynamic = Planner.load(model_dir / "causal.onnx")
    assert fixed.spec.fixed_obstacles == 8
    rng = np.random.default_rng(8)
    for n in (0, 3, 8):
        o = make_obs(rng, n)
        _same_decision(fixed.step(o, return_q=True), dynamic.step(o, return_q=True))
    with pytest.raises(
        ValueError, match=re.escape("fixed-shape export for at most 8 obstacles, got 9")
    ):
        fixed.step(make_obs(rng, 9))


def test_from_session_and_threads(model_dir, make_obs):
    sess = ort.InferenceSession(str(model_dir / "causal.onnx"), providers=["CPUExecutionProvider"])
    p = Planner.from_session(sess)
    assert p.spec.state_name == "causal" and p.spec.backbone == "lstm-rl"
    o = make_obs(np.random.default_rng(9), 4)
    _same_decision(
        p.step(o, return_q=True),
        Planner.load(model_dir / "causal.onnx", threads=2).step(o, return_q=True),
    )
    assert "lstm-rl" in repr(p)
