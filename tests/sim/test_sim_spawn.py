"""SpawnConfig: validation, the per-field options that build it, and the env's Observation."""

from __future__ import annotations

import itertools
import re

import numpy as np
import pytest

from cdplan.runtime import as_observation
from cdplan.sim import CrowdNavEnv, SpawnConfig, make_cases


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("robot_radius", -0.1, "robot_radius: expected a finite value >= 0, got -0.1"),
        ("obstacle_v_pref", float("nan"), "obstacle_v_pref: expected a finite value >= 0, got nan"),
        ("circle_radius", 0.0, "circle_radius: expected a finite value > 0, got 0.0"),
        ("square_width", "wide", "square_width: expected a number, got 'wide'"),
        ("route_length", 250.0, "route_length: expected 20 to 200 m, got 250.0"),
        ("route_patches", 0, "route_patches: expected an int >= 1, got 0"),
        ("route_patches", 2.0, "route_patches: expected an int >= 1, got 2.0"),
    ],
)
def test_spawn_config_validates_each_field(field, value, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        SpawnConfig(**{field: value})


def test_spawn_config_is_frozen_keyword_only_and_builds_from_options():
    with pytest.raises(TypeError):
        SpawnConfig(0.3)  # keyword-only
    cfg = SpawnConfig(circle_radius=5)
    assert cfg.circle_radius == 5.0 and isinstance(cfg.circle_radius, float)
    with pytest.raises(AttributeError):
        cfg.circle_radius = 3.0  # frozen
    assert SpawnConfig.build(cfg, circle_radius=None, robot_radius=0.2) == SpawnConfig(
        circle_radius=5.0, robot_radius=0.2
    )
    assert SpawnConfig.build(None) == SpawnConfig()
    with pytest.raises(ValueError, match=re.escape("spawn options: unknown ['radius']")):
        SpawnConfig.build(radius=1.0)
    with pytest.raises(ValueError, match=re.escape("spawn: expected a SpawnConfig, got dict")):
        SpawnConfig.build({"robot_radius": 0.3})


def test_the_old_keyword_options_and_spawn_give_the_same_cases_and_env():
    old = make_cases("circle-crossing", 5, 5, "test", 3, circle_radius=5.0, obstacle_radius=0.25)
    new = make_cases(
        "circle-crossing",
        5,
        5,
        "test",
        3,
        spawn=SpawnConfig(circle_radius=5.0, obstacle_radius=0.25),
    )
    assert old == new
    a = CrowdNavEnv(v_pref=0.8, discomfort_dist=0.3)
    b = CrowdNavEnv(spawn=SpawnConfig(robot_v_pref=0.8, discomfort_dist=0.3))
    assert a.spawn == b.spawn and a.v_pref == 0.8 and a.discomfort_dist == 0.3
    assert a.case_params() == b.spawn.to_dict()
    with pytest.raises(ValueError, match=re.escape("robot_v_pref: expected a finite value >= 0")):
        CrowdNavEnv(v_pref=-1.0)


def test_env_observation_is_the_runtime_observation_layout():
    env = CrowdNavEnv("circle-crossing", (1, 10), max_obstacles=12)
    obs, _ = env.reset(seed=4)
    for _ in range(3):
        expected = env.observation().to_dict(12)
        assert list(obs) == list(expected)
        for key, value in expected.items():
            assert obs[key].dtype == value.dtype
            np.testing.assert_array_equal(obs[key], value)
        o = as_observation(obs)
        np.testing.assert_array_equal(o.obstacles, env.observation().obstacles.astype(np.float32))
        obs, *_ = env.step(np.array([0.0, 0.5]))


# -- long-route ---------------------------------------------------------------------------------


def test_long_route_geometry():
    spawn = SpawnConfig(route_length=60.0, route_patches=4)
    headings = []
    for case in make_cases("long-route", 30, 3, "test", 0, spawn=spawn):
        s, g = np.array(case.robot_start), np.array(case.robot_goal)
        np.testing.assert_allclose(s, -g)  # centred on the origin
        assert np.hypot(*(g - s)) == pytest.approx(60.0)
        u = (g - s) / 60.0
        headings.append(np.arctan2(u[1], u[0]))
        assert case.n_obstacles == 12  # 3 per patch
        starts, goals, _r, _v = case.obstacle_arrays()
        for k in range(4):
            centre = s + (k + 1) / 5 * 60.0 * u
            p, q = starts[3 * k : 3 * k + 3], goals[3 * k : 3 * k + 3]
            np.testing.assert_allclose((p + q) / 2, np.broadcast_to(centre, p.shape), atol=1e-9)
            d = np.hypot(*(p - centre).T)
            assert np.all(d <= 4 + 0.5 * np.sqrt(2) + 1e-9) and np.all(d >= 4 - 0.5 * np.sqrt(2))
        agents = np.concatenate([s[None], starts])
        sep = np.hypot(*(agents[:, None] - agents[None]).transpose(2, 0, 1))
        assert np.all(sep[np.triu_indices(13, 1)] >= 0.8)
    assert np.ptp(headings) > 3.0  # random heading


def test_long_route_splits_are_disjoint_and_seeded():
    sets = {s: make_cases("long-route", 50, (1, 5), s, 0) for s in ("train", "val", "test")}
    keys = {s: {c.robot_goal for c in cases} for s, cases in sets.items()}
    assert not keys["train"] & keys["val"] and not keys["val"] & keys["test"]
    assert not keys["train"] & keys["test"]
    assert make_cases("long-route", 10, (1, 5), "test", 0, start=40) == sets["test"][40:]


def test_long_route_time_limit_rule_and_padding():
    from cdplan.sim.env import route_time_limit

    assert route_time_limit(40.0, 1.0) == 85.0 and route_time_limit(200.0, 0.5) == 625.0
    env = CrowdNavEnv("long-route", (1, 5), spawn=SpawnConfig(route_length=100.0))
    assert env.max_obstacles == 15 and env.time_limit == 175.0
    case = make_cases("long-route", 1, 2, "test", 0, route_length=20.0)[0]
    env.reset(options={"case": case})
    assert env.time_limit == pytest.approx(55.0)  # from the case's route
    assert CrowdNavEnv("long-route", time_limit=30.0).time_limit == 30.0
    assert CrowdNavEnv("circle-crossing").time_limit == 25.0
    with pytest.raises(ValueError, match=re.escape("max_obstacles: expected >= 15")):
        CrowdNavEnv("long-route", 5, max_obstacles=10)


def test_long_route_pedestrians_walk_back_and_forth():
    from cdplan.sim import ObstacleCrowd

    case = make_cases("long-route", 1, 1, "test", 0, route_patches=1, route_length=20.0)[0]
    crowd = ObstacleCrowd.from_case(case)
    assert crowd.round_trip
    goal = np.array(case.obstacle_goals[0])
    targets = []
    for _ in range(160):  # 40 s: about 7.5 m at 1 m/s each way, a slow last metre each time
        crowd.step()
        targets.append("goal" if np.array_equal(crowd.goals[0], goal) else "start")
        if targets[-1] == "start" and len(targets) > 1 and targets[-2] == "goal":
            # It turned around at its goal: within its radius of it.
            assert np.hypot(*(crowd.positions[0] - goal)) < 0.3
    turns = sum(a != b for a, b in itertools.pairwise(targets))
    assert targets[0] == "goal" and turns >= 3  # there, back, there again
    arena = ObstacleCrowd.from_case(make_cases("circle-crossing", 1, 1, "test", 0)[0])
    assert not arena.round_trip


def test_commands_list_the_registered_scenarios():
    import argparse

    from cdplan.cli import build_parser
    from cdplan.sim import ENV_IDS, SCENARIOS

    assert SCENARIOS == tuple(ENV_IDS) and "long-route" in SCENARIOS
    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    for command in ("sim", "eval", "view"):
        (scenario,) = [a for a in sub.choices[command]._actions if a.dest == "scenario"]
        assert tuple(scenario.choices) == SCENARIOS and scenario.default == "circle-crossing"
