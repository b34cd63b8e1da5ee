"""CrowdNav step mechanics: swept collision, outcome order, rewards, timing."""

from __future__ import annotations

import numpy as np
import pytest

from cdplan.sim import CrowdNavEnv, swept_distances

R2 = 0.6  # robot radius + obstacle radius


def test_swept_pass_through_is_a_collision():
    # Obstacle 1.5 m ahead, closing at 3 m/s for 1 s: ends 1.5 m behind; never closer than
    # 0.6 m at either tick, but the segment passes through the origin.
    d = swept_distances(np.array([[0.0, 1.5]]), np.array([[0.0, -3.0]]), 1.0, R2)
    assert d[0] == pytest.approx(-R2)
    start_end = [1.5 - R2, abs(1.5 - 3.0) - R2]
    assert min(start_end) > 0  # a check at the ticks alone would miss it


def test_swept_near_miss_is_not():
    # Lateral offset 0.61: closest approach 0.01 m surface to surface.
    d = swept_distances(np.array([[0.61, 1.5]]), np.array([[0.0, -3.0]]), 1.0, R2)
    assert d[0] == pytest.approx(0.01, abs=1e-12)
    # Static and moving-away cases: the start is the closest point.
    d = swept_distances(
        np.array([[0.0, 1.0], [0.0, 1.0]]), np.array([[0.0, 0.0], [0.0, 2.0]]), 0.25, R2
    )
    np.testing.assert_allclose(d, [0.4, 0.4])


def test_swept_matches_dense_sampling():
    rng = np.random.default_rng(0)
    p = rng.normal(size=(200, 2)) * 2
    v = rng.normal(size=(200, 2)) * 2
    d = swept_distances(p, v, 0.25, R2)
    s = np.linspace(0, 0.25, 20001)
    dense = np.min(np.linalg.norm(p[:, None, :] + v[:, None, :] * s[None, :, None], axis=2), 1)
    np.testing.assert_allclose(d, dense - R2, atol=1e-6)


def _env(case, **kw):
    env = CrowdNavEnv(obstacles=case.n_obstacles, **kw)
    obs, info = env.reset(options={"case": case})
    return env, obs, info


def test_env_pass_through_between_ticks_is_collision(case_factory):
    # Robot at rest; the (invisible-to-it) obstacle runs through it within one 1-s tick.
    case = case_factory(robot_start=(0, -4), starts=[(0.0, -2.9)], goals=[(0.0, -10.0)])
    env, *_ = _env(case, time_step=1.0)
    _obs, r, term, _tr, info = env.step(np.zeros(2))
    assert info["outcome"] == "collision" and term and r == -0.25
    # ... with CrowdNav's variant the obstacle's *previous* velocity (zero at start) is used.
    env, *_ = _env(case, time_step=1.0, collision_check="crowdnav")
    _obs, r, term, _tr, info = env.step(np.zeros(2))
    assert info["outcome"] is None and not term


def test_env_near_miss_is_discomfort_not_collision(case_factory):
    # Obstacle passes 0.65 m beside the robot (surface 0.05 m): discomfort penalty.
    case = case_factory(
        robot_start=(0, 0), robot_goal=(0, 9), starts=[(0.65, 3.0)], goals=[(0.65, -8.0)]
    )
    env, *_ = _env(case, time_step=1.0)
    rewards = []
    for _ in range(6):
        _obs, r, term, _tr, info = env.step(np.zeros(2))
        rewards.append(r)
        assert not term
    assert info["outcome"] is None
    assert info["min_distance"] == pytest.approx(0.05, abs=1e-4)
    assert min(rewards) == pytest.approx((0.05 - 0.2) * 0.5 * 1.0, abs=1e-4)


def test_success(case_factory):
    env, *_ = _env(case_factory(robot_start=(0, 3.6)))
    _obs, r, term, trunc, info = env.step(np.array([0.0, 1.0]))  # ends 0.15 m from the goal
    assert (info["outcome"], r, term, trunc) == ("success", 1.0, True, False)
    assert info["time"] == pytest.approx(0.25)


def test_collision_and_reward(case_factory):
    env, *_ = _env(case_factory(robot_start=(0, 0), starts=[(0.5, 0.0)]))
    _obs, r, term, _tr, info = env.step(np.zeros(2))
    assert (info["outcome"], r, term) == ("collision", -0.25, True)
    assert info["min_distance"] == pytest.approx(-0.1)


def test_collision_wins_over_success(case_factory):
    env, *_ = _env(case_factory(robot_start=(0, 3.6), starts=[(0.0, 4.2)]))
    _obs, r, _term, _tr, info = env.step(np.array([0.0, 1.0]))
    assert info["outcome"] == "collision" and r == -0.25


def test_discomfort_reward(case_factory):
    env, *_ = _env(case_factory(robot_start=(0, 0), starts=[(0.7, 0.0)]))
    _obs, r, term, _tr, info = env.step(np.zeros(2))
    assert not term and info["outcome"] is None
    assert r == pytest.approx((0.1 - 0.2) * 0.5 * 0.25)
    env, *_ = _env(case_factory(robot_start=(0, 0), starts=[(0.9, 0.0)]))
    assert env.step(np.zeros(2))[1] == 0.0  # surface 0.3 m: no penalty


def test_timeout_at_time_limit_minus_one(case_factory):
    env, *_ = _env(case_factory())
    n = 0
    while True:
        _obs, r, term, trunc, info = env.step(np.zeros(2))
        n += 1
        if term or trunc:
            break
    # CrowdNav: timeout when time >= time_limit - 1 before the step (t = 24 s -> step 97).
    assert (info["outcome"], r, term, trunc, n) == ("timeout", 0.0, False, True, 97)
    assert info["time"] == pytest.approx(24.25)


def test_timeout_is_checked_before_collision(case_factory):
    env, *_ = _env(case_factory(robot_start=(0, 0), starts=[(0.5, 0.0)]), time_limit=1.0)
    _obs, r, _term, trunc, info = env.step(np.zeros(2))
    assert info["outcome"] == "timeout" and r == 0.0 and trunc


def test_reward_constants_are_options(case_factory):
    env, *_ = _env(case_factory(robot_start=(0, 0), starts=[(0.5, 0.0)]), collision_penalty=-1.0)
    assert env.step(np.zeros(2))[1] == -1.0
    env, *_ = _env(case_factory(robot_start=(0, 3.6)), success_reward=10.0)
    assert env.step(np.array([0.0, 1.0]))[1] == 10.0


def test_everyone_moves_p_plus_v_dt(case_factory):
    case = case_factory(robot_start=(0, -4), starts=[(3.0, 0.0)], goals=[(-3.0, 0.0)])
    env, *_ = _env(case)
    p0 = env.crowd.positions.copy()
    _obs, *_ = env.step(np.array([0.0, 0.5]))
    np.testing.assert_allclose(env.robot_pos, [0.0, -3.875])
    np.testing.assert_allclose(env.crowd.positions, p0 + env.crowd.velocities * 0.25)
    np.testing.assert_allclose(env.crowd.velocities, [[-1.0, 0.0]], atol=1e-6)
