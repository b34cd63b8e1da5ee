"""Gymnasium contract: env checker, spaces, observation layout, determinism, registration."""

from __future__ import annotations

import re
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from cdplan.runtime import OBSERVATION_KEYS, Observation, as_observation
from cdplan.sim import ENV_IDS, CrowdNavEnv, ORCAPolicy


def _check(env):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # infinite Box bounds are intended (world coordinates)
        check_env(env, skip_render_check=True)


@pytest.mark.parametrize(
    "kwargs",
    [
        {},
        {"obstacles": (1, 10)},
        {"obstacles": 0},
        {"scenario": "square-crossing", "action_mode": "discrete"},
        {"robot_visible": True, "obstacles": 3},
        {"scenario": "long-route", "obstacles": (1, 5)},
        {"scenario": "long-route", "obstacles": 2, "action_mode": "discrete"},
    ],
)
def test_check_env(kwargs):
    _check(CrowdNavEnv(**kwargs))


@pytest.mark.parametrize(("scenario", "env_id"), sorted(ENV_IDS.items()))
def test_registered_ids(scenario, env_id):
    env = gym.make(env_id, obstacles=4)
    _check(env.unwrapped)
    obs, _info = env.reset(seed=1)
    assert env.observation_space.contains(obs)
    assert env.unwrapped.scenario == scenario
    env.close()


def test_observation_layout_and_info():
    env = CrowdNavEnv(obstacles=(2, 6))
    obs, info = env.reset(seed=3)
    assert tuple(obs) == OBSERVATION_KEYS
    assert obs["obstacles"].shape == (6, 5) and obs["obstacles"].dtype == np.float32
    assert obs["obstacle_mask"].dtype == np.int8
    n = env.case.n_obstacles
    assert obs["obstacle_mask"].sum() == n
    np.testing.assert_allclose(obs["obstacles"][:n, :2], env.crowd.positions, atol=1e-6)
    assert np.all(obs["obstacles"][:n, 2:4] == 0)  # at rest at reset
    np.testing.assert_allclose(obs["obstacles"][:n, 4], 0.3, atol=1e-7)
    assert np.all(obs["obstacles"][n:] == 0)
    np.testing.assert_array_equal(obs["robot_vel"], [0, 0])
    assert info["outcome"] is None and info["time"] == 0.0 and info["min_distance"] > 0
    # The runtime accepts the env's observation as it comes.
    o = as_observation(obs)
    assert isinstance(o, Observation) and o.n_obstacles == n

    v = np.array([0.3, 0.4])
    obs, _r, _t, _tr, info = env.step(v)
    np.testing.assert_allclose(obs["robot_vel"], v, atol=1e-7)  # last commanded velocity
    np.testing.assert_allclose(obs["robot_pos"], [0.075, -3.9], atol=1e-6)
    np.testing.assert_allclose(obs["obstacles"][:n, 2:4], env.crowd.velocities, atol=1e-6)
    assert info["time"] == pytest.approx(0.25)
    assert set(info) >= {"outcome", "min_distance", "time"}


def test_velocity_is_capped_at_v_pref_and_discrete_actions():
    env = CrowdNavEnv(obstacles=0)
    env.reset(seed=0)
    obs, *_ = env.step(np.array([3.0, 4.0]))
    np.testing.assert_allclose(obs["robot_vel"], [0.6, 0.8], atol=1e-6)
    env = CrowdNavEnv(obstacles=0, action_mode="discrete")
    env.reset(seed=0)
    obs, *_ = env.step(1 + 4 * 5 + 4)  # heading 4 (pi/2), full speed
    np.testing.assert_allclose(obs["robot_vel"], [0.0, 1.0], atol=1e-6)
    obs, *_ = env.step(0)
    np.testing.assert_array_equal(obs["robot_vel"], [0, 0])


def test_bad_actions_and_options(case_factory):
    env = CrowdNavEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match=re.escape("action")):
        env.step(np.array([np.nan, 0.0]))
    with pytest.raises(ValueError, match=re.escape("action")):
        env.step(np.zeros(3))
    denv = CrowdNavEnv(action_mode="discrete")
    denv.reset(seed=0)
    with pytest.raises(ValueError, match=re.escape("action")):
        denv.step(81)
    with pytest.raises(ValueError, match=re.escape("scenario")):
        CrowdNavEnv(scenario="ballroom")
    with pytest.raises(ValueError, match=re.escape("obstacles")):
        CrowdNavEnv(obstacles=(5, 2))
    with pytest.raises(ValueError, match=re.escape("max_obstacles")):
        CrowdNavEnv(obstacles=5, max_obstacles=3)
    with pytest.raises(ValueError, match=re.escape("case")):
        CrowdNavEnv(obstacles=1).reset(options={"case": case_factory(starts=[(2, 0), (-2, 0)])})


def test_step_after_end_raises(case_factory):
    env = CrowdNavEnv(obstacles=0)
    env.reset(options={"case": case_factory(robot_start=(0, 3.9))})
    *_, term, _tr, info = env.step(np.zeros(2))
    assert term and info["outcome"] == "success"
    with pytest.raises(RuntimeError, match=re.escape("reset")):
        env.step(np.zeros(2))


def _rollout(seed, steps=40, **kw):
    env = CrowdNavEnv(**kw)
    obs, _ = env.reset(seed=seed)
    pol = ORCAPolicy()
    pol.reset()
    traj = [obs]
    for _ in range(steps):
        obs, r, term, trunc, info = env.step(pol(obs))
        traj.append((obs, r, info["outcome"]))
        if term or trunc:
            break
    return env.case, traj


def _same(a, b):
    if isinstance(a, dict):
        return all(np.array_equal(a[k], b[k]) for k in a)
    if isinstance(a, tuple):
        return all(_same(x, y) for x, y in zip(a, b, strict=True))
    return a == b


@pytest.mark.parametrize("kw", [{}, {"obstacles": (1, 10), "robot_visible": True}])
def test_seeded_determinism(kw):
    case_a, traj_a = _rollout(11, **kw)
    case_b, traj_b = _rollout(11, **kw)
    assert case_a == case_b
    assert len(traj_a) == len(traj_b)
    assert all(_same(x, y) for x, y in zip(traj_a, traj_b, strict=True))
    case_c, _ = _rollout(12, **kw)
    assert case_c != case_a


def test_replayed_case_is_the_same_episode():
    env = CrowdNavEnv()
    env.reset(seed=5)
    case = env.case
    _, traj_a = _rollout(5)
    env2 = CrowdNavEnv()
    obs, _ = env2.reset(seed=999, options={"case": case})
    assert env2.case == case
    assert _same(obs, traj_a[0])
