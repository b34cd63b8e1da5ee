"""Position attack statistics, the episode runner, metrics, observation validation and the CLI."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from cdplan.cli import main
from cdplan.runtime import as_observation
from cdplan.sim import (
    Attack,
    CrowdNavEnv,
    ORCAPolicy,
    PositionAttack,
    StraightPolicy,
    discounted_return,
    make_cases,
    run_episodes,
    summarize,
)


def test_attack_statistics_and_true_state(case_factory):
    p_d, delta = 0.3, 0.5
    case = case_factory(
        robot_start=(0, -4), robot_goal=(0, 4), starts=[(3.0, 0.0)], goals=[(-3.0, 0.0)]
    )
    env = PositionAttack(CrowdNavEnv(obstacles=1, time_limit=1e6), p_d=p_d, delta=delta)
    clean = CrowdNavEnv(obstacles=1, time_limit=1e6)
    obs, _ = env.reset(seed=1, options={"case": case})
    clean.reset(options={"case": case})
    rng = np.random.default_rng(0)
    n, hits = 4000, 0
    for _ in range(n):
        true = env.unwrapped.robot_pos.astype(np.float32)
        diff = obs["robot_pos"] - true
        if env.attacked:
            hits += 1
            assert np.all(np.abs(diff) <= delta + 1e-6) and np.any(diff != 0)
        else:
            assert np.all(diff == 0)
        assert np.array_equal(obs["obstacles"], clean._observation()["obstacles"])
        v = rng.uniform(-0.05, 0.05, 2)  # wander a little, same command in both envs
        obs, *_ = env.step(v)
        clean.step(v)
        # physics untouched: the attacked env's true state follows the clean env exactly
        assert np.array_equal(env.unwrapped.robot_pos, clean.robot_pos)
        assert np.array_equal(env.unwrapped.crowd.positions, clean.crowd.positions)
    rate = hits / n
    assert abs(rate - p_d) < 4 * math.sqrt(p_d * (1 - p_d) / n)
    assert env.n_ticks == n + 1 and env.n_attacked >= hits


def test_attack_displacement_uniform_and_seeded():
    rng = np.random.default_rng(3)
    atk = Attack(1.0, 1.0)
    d = np.array([atk.disturb(np.zeros(2), rng)[0] for _ in range(5000)])
    assert np.all(np.abs(d) <= 1.0)
    np.testing.assert_allclose(d.mean(0), 0, atol=0.05)
    np.testing.assert_allclose(d.var(0), 1 / 3, atol=0.03)  # U(-1, 1) variance

    def seen(seed):
        env = PositionAttack(CrowdNavEnv(obstacles=0), Attack(0.5, 1.0))
        obs, _ = env.reset(seed=seed)
        out = [obs["robot_pos"]]
        for _ in range(20):
            out.append(env.step(np.zeros(2))[0]["robot_pos"])
        return np.array(out)

    assert np.array_equal(seen(5), seen(5)) and not np.array_equal(seen(5), seen(6))
    with pytest.raises(ValueError, match=re.escape("p_d")):
        Attack(1.5, 0.5)
    with pytest.raises(ValueError, match=re.escape("delta")):
        Attack(0.1, -1.0)


def test_discounted_return():
    # gamma^(t * dt * v_pref), t from 0
    assert discounted_return([0, 0, 1.0], 0.25, 1.0) == pytest.approx(0.9**0.5)
    assert discounted_return([-0.25], 0.25, 1.0) == -0.25


def test_run_episodes_records_and_summary():
    cases = make_cases("circle-crossing", 30, 5, "test", 0)
    recs = run_episodes(ORCAPolicy(), cases, progress=False)
    assert [r.case_index for r in recs] == list(range(30))
    for r in recs:
        assert r.outcome in ("success", "collision", "timeout")
        assert r.time == pytest.approx(r.steps * 0.25)
        assert r.n_obstacles == 5 and 0 < r.path_length <= r.steps * 0.25 + 1e-9
        if r.outcome == "collision":
            assert r.min_distance < 0 and r.reward < 0
        else:
            assert r.min_distance >= 0
    s = summarize(recs)
    assert s["cases"] == 30
    assert s["success_rate"] + s["collision_rate"] + s["timeout_rate"] == pytest.approx(1)
    succ = [r.time for r in recs if r.outcome == "success"]
    assert s["nav_time"] == pytest.approx(np.mean(succ))
    assert s["reward"] == pytest.approx(np.mean([r.reward for r in recs]))
    assert summarize([r.to_dict() for r in recs]) == s
    # deterministic
    assert run_episodes(ORCAPolicy(), cases, progress=False) == recs


def test_run_episodes_straight_no_obstacles_and_attack():
    cases = make_cases("circle-crossing", 3, 0, "test", 0)
    recs = run_episodes(StraightPolicy(), cases, progress=False)
    s = summarize(recs)
    assert s["success_rate"] == 1.0 and s["nav_time"] == pytest.approx(recs[0].time)
    assert recs[0].to_dict()["min_distance"] is None  # inf -> None in JSON
    cases = make_cases("circle-crossing", 10, (1, 10), "val", 0)
    a = run_episodes(ORCAPolicy(), cases, attack=Attack(0.4, 1.0), progress=False)
    b = run_episodes(ORCAPolicy(), cases, attack=Attack(0.4, 1.0), progress=False)
    assert a == b
    assert summarize([])["success_rate"] is None
    with pytest.raises(ValueError, match=re.escape("time_step")):
        run_episodes(ORCAPolicy(), cases, env_kwargs={"time_step": 0.5}, progress=False)
    recs = run_episodes(
        ORCAPolicy(time_step=0.5), cases, env_kwargs={"time_step": 0.5}, progress=False
    )
    assert all(r.time == pytest.approx(r.steps * 0.5) for r in recs)


def test_observation_validation_via_runtime():
    env = CrowdNavEnv(obstacles=3)
    obs, _ = env.reset(seed=0)
    as_observation(obs)
    bad = dict(obs, robot_pos=np.array([np.nan, 0.0], np.float32))
    with pytest.raises(ValueError, match=re.escape("robot_pos")):
        as_observation(bad)
    bad = dict(obs, goal=np.zeros(3, np.float32))
    with pytest.raises(ValueError, match=re.escape("goal")):
        as_observation(bad)
    bad = dict(obs, obstacles=obs["obstacles"][:, :4])
    with pytest.raises(ValueError, match=re.escape("obstacles")):
        as_observation(bad)
    o = obs["obstacles"].copy()
    o[1, 4] = -0.3
    with pytest.raises(ValueError, match=re.escape("radius")):
        as_observation(dict(obs, obstacles=o))
    with pytest.raises(ValueError, match=re.escape("radius")):
        as_observation(dict(obs, radius=np.array([-1.0], np.float32)))
    with pytest.raises(ValueError, match=re.escape("obstacle_mask")):
        as_observation(dict(obs, obstacle_mask=np.ones(2, np.int8)))


def test_cli_json(tmp_path, capsys, summary_keys, cli_json):
    path = tmp_path / "out" / "sim.json"
    data = cli_json(
        [
            *("sim", "--policy", "orca", "--obstacles", "1-4", "--cases", "6"),
            *("--json", str(path), "--no-progress", "--seed", "3"),
        ],
        path,
    )
    assert summary_keys | {"settings"} <= set(data)
    assert data["cases"] == 6 and len(data["episodes"]) == 6
    assert data["settings"]["obstacles"] == [1, 4] and data["settings"]["seed"] == 3
    assert {
        "case_index",
        "outcome",
        "time",
        "reward",
        "min_distance",
        "n_obstacles",
        "path_length",
    } <= set(data["episodes"][0])
    assert "success rate" in capsys.readouterr().out
    assert not list(path.parent.glob("*.tmp"))


def test_cli_rejects_bad_input(capsys):
    assert main(["sim", "--obstacles", "ten", "--cases", "2", "--no-progress"]) == 2
    assert "--obstacles" in capsys.readouterr().err
    assert main(["sim", "--cases", "0", "--no-progress"]) == 2
