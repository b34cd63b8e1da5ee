"""Static geometry (walls, pillars), standing pedestrians and the geometry scenario families."""

from __future__ import annotations

import re
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from cdplan.sim import (
    ENV_IDS,
    Case,
    CrowdNavEnv,
    ORCAPolicy,
    StraightPolicy,
    make_cases,
    run_episode,
    run_episodes,
)
from cdplan.sim.cases import GEOMETRY_SCENARIOS
from cdplan.sim.geometry import pillar_polygon, segment_distances


def test_segment_distances():
    walls = np.array([[0.0, -1.0, 0.0, 1.0], [2.0, 0.0, 3.0, 0.0], [-1.0, 2.0, 1.0, 2.0]])
    d = segment_distances(np.array([-1.0, 0.0]), np.array([1.0, 0.0]), walls)
    np.testing.assert_allclose(d, [0.0, 1.0, 2.0])
    # a point (no motion) and a touching end point
    d = segment_distances(np.array([0.0, 1.5]), np.array([0.0, 1.5]), walls)
    np.testing.assert_allclose(d, [0.5, np.hypot(2.0, 1.5), 0.5])


def test_pillar_polygons_hold_the_circle_counterclockwise():
    poly = np.array(pillar_polygon(1.0, 2.0, 0.5))
    edges = np.roll(poly, -1, axis=0) - poly
    mid = (np.roll(poly, -1, axis=0) + poly) / 2 - [1.0, 2.0]
    np.testing.assert_allclose(np.hypot(mid[:, 0], mid[:, 1]), 0.5)
    area = 0.5 * np.sum(poly[:, 0] * np.roll(poly[:, 1], -1) - np.roll(poly[:, 0], -1) * poly[:, 1])
    assert area > 0 and len(edges) == 12


@pytest.mark.parametrize("scenario", GEOMETRY_SCENARIOS)
def test_each_family_is_a_checked_gymnasium_id(scenario):
    env = gym.make(ENV_IDS[scenario], obstacles=(0, 20))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the infinite Box bounds are on purpose
        check_env(env.unwrapped)
    obs, _ = env.reset(seed=3)
    assert env.observation_space.contains(obs)
    walls = {"corridor": 2, "doorway": 2}.get(scenario, 0)
    assert ("walls" in obs) == bool(walls)
    if walls:
        assert obs["walls"].shape == (walls, 4) and obs["wall_mask"].tolist() == [1] * walls


@pytest.mark.parametrize("scenario", GEOMETRY_SCENARIOS)
def test_cases_are_deterministic_with_disjoint_splits(scenario):
    a = make_cases(scenario, 20, (0, 20), "test", 0)
    assert a == make_cases(scenario, 20, (0, 20), "test", 0)
    assert a[5:] == make_cases(scenario, 15, (0, 20), "test", 0, start=5)
    for c in a:
        assert Case.from_dict(c.to_dict()) == c
    keys = {
        split: {(c.robot_start, c.obstacle_starts) for c in make_cases(scenario, 50, 5, split, 0)}
        for split in ("train", "val", "test")
    }
    assert all(len(k) == 50 for k in keys.values())
    assert not keys["train"] & keys["val"] and not keys["val"] & keys["test"]
    assert not keys["train"] & keys["test"]


@pytest.mark.parametrize("scenario", GEOMETRY_SCENARIOS)
def test_crowds_of_twenty(scenario):
    for c in make_cases(scenario, 5, 20, "val", 1):
        assert c.n_obstacles == 20
        d = np.hypot(*(np.subtract(c.robot_goal, c.robot_start)))
        assert 4.0 <= d <= 20.0


def test_families_have_their_geometry():
    corridor, doorway, pillars, open_ = (
        make_cases(s, 1, 5, "test", 0)[0] for s in ("corridor", "doorway", "pillars", "open")
    )
    assert len(corridor.walls) == 2 and not corridor.pillars
    w = np.array(corridor.walls)
    width = np.abs(np.cross(w[0, 2:] - w[0, :2], w[1, :2] - w[0, :2])) / np.hypot(
        *(w[0, 2:] - w[0, :2])
    )
    assert 3.0 <= width <= 4.0
    d = np.array(doorway.walls)
    gap = np.hypot(*(d[1, :2] - d[0, 2:]))
    assert 1.2 <= gap <= 1.5
    assert len(pillars.pillars) == 6 and not pillars.walls
    assert not open_.walls and not open_.pillars


def test_standing_pedestrians_stand_and_pillars_are_rows_at_rest():
    cases = make_cases("pillars", 30, 8, "test", 0)
    case = next(c for c in cases if 0.0 in c.obstacle_v_pref)
    env = CrowdNavEnv("pillars", 8)
    obs, _ = env.reset(options={"case": case})
    standing = np.array(case.obstacle_v_pref) == 0.0
    np.testing.assert_array_equal(
        np.array(case.obstacle_starts)[standing], np.array(case.obstacle_goals)[standing]
    )
    start = env.crowd.positions[standing].copy()
    for _ in range(10):
        obs, *_rest = env.step(np.zeros(2))
        if env.outcome:
            break
    np.testing.assert_array_equal(env.crowd.positions[standing], start)
    rows = obs["obstacles"][obs["obstacle_mask"] == 1]
    assert rows.shape[0] == 8 + 6
    np.testing.assert_array_equal(rows[8:, 2:4], 0.0)
    np.testing.assert_allclose(rows[8:, [0, 1, 4]], case.pillars, rtol=1e-6)


def test_driving_into_a_wall_is_a_collision():
    case = Case("corridor", (0.0, 0.0), (0.0, 5.0), (), (), (), (), walls=((-2.0, 1.0, 2.0, 1.0),))
    env = CrowdNavEnv("corridor", 0)
    env.reset(options={"case": case})
    assert env.min_distance == pytest.approx(0.7)
    outcomes = []
    for _ in range(8):
        _obs, reward, terminated, _trunc, info = env.step(np.array([0.0, 1.0]))
        outcomes.append(info["outcome"])
        if terminated:
            break
    # the robot (radius 0.3) reaches y = 0.7 after 0.7 s: the step that ends past it collides
    assert outcomes[-1] == "collision" and len(outcomes) == 3 and reward == -0.25
    assert info["min_distance"] < 0


def test_a_case_with_more_walls_than_the_env_pads_is_refused():
    case = make_cases("corridor", 1, 2, "test", 0)[0]
    with pytest.raises(
        ValueError, match=re.escape("has 2 walls, more than this env's max_walls=0")
    ):
        CrowdNavEnv("open", 2).reset(options={"case": case})
    with pytest.raises(ValueError, match=re.escape("max_walls: expected >= 2 (the walls of a")):
        CrowdNavEnv("corridor", 2, max_walls=1)


@pytest.mark.parametrize("scenario", ["corridor", "doorway", "pillars"])
def test_the_orca_robot_never_hits_the_geometry(scenario):
    records = run_episodes(ORCAPolicy(), make_cases(scenario, 10, 0, "test", 0), progress=False)
    outcomes = [r.outcome for r in records]
    if scenario == "doorway":
        # ORCA is local: a gap off the straight line is a dead end for it (it waits at the wall)
        assert outcomes.count("collision") == 0 and outcomes.count("success") >= 7
    else:
        assert outcomes == ["success"] * 10


@pytest.mark.parametrize("scenario", ["corridor", "doorway", "pillars"])
def test_the_crowd_avoids_walls_and_pillars(scenario):
    env = CrowdNavEnv(scenario, 10)
    for case in make_cases(scenario, 3, 10, "val", 0):
        env.reset(options={"case": case})
        walls, pillars = env.walls, np.array(case.pillars).reshape(-1, 3)
        closest = np.inf
        while env.outcome is None:
            env.step(np.zeros(2))  # a robot that stands still; the crowd does not see it
            for p, r in zip(env.crowd.positions, env.crowd.radii, strict=True):
                if walls.shape[0]:
                    closest = min(closest, float(segment_distances(p, p, walls).min() - r))
                if pillars.shape[0]:
                    d = np.hypot(*(pillars[:, :2] - p).T) - pillars[:, 2] - r
                    closest = min(closest, float(d.min()))
        assert closest > -0.02  # RVO2 keeps its r + 0.01 off up to its own step's rounding


def test_arena_observations_keep_their_layout():
    env = CrowdNavEnv("circle-crossing", 5)
    obs, _ = env.reset(seed=0)
    assert "walls" not in obs and "walls" not in env.observation_space.spaces
    run_episode(env, StraightPolicy(), make_cases("circle-crossing", 1, 5, "test", 0)[0])
