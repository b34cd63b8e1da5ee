"""Scenario geometry (CrowdNav spawning) and the seeded, disjoint case sets."""

from __future__ import annotations

import itertools
import math
import re

import numpy as np
import pytest

from cdplan.sim import Case, CrowdNavEnv, make_cases, sample_case

MIN_SEP = 0.3 + 0.3 + 0.2  # radii + discomfort distance


def _dist(a, b):
    return math.hypot(a[0] - b[0], a[1] - b[1])


def _assert_circle_crossing_separation(case):
    """Each new agent vs every earlier agent's position and goal (both directions for
    obstacle pairs, since goals are the mirrored starts)."""
    starts = [case.robot_start, *case.obstacle_starts]
    goals = [case.robot_goal, *case.obstacle_goals]
    for i, j in itertools.combinations(range(case.n_obstacles + 1), 2):
        assert _dist(starts[j], starts[i]) >= MIN_SEP
        assert _dist(starts[j], goals[i]) >= MIN_SEP


@pytest.mark.parametrize("n", [5, 10])
def test_circle_crossing_geometry(n):
    for case in make_cases("circle-crossing", 50, n, "test", 0):
        assert case.robot_start == (0.0, -4.0) and case.robot_goal == (0.0, 4.0)
        assert case.n_obstacles == n
        for p, g in zip(case.obstacle_starts, case.obstacle_goals, strict=True):
            # radius 4 plus noise U(-0.5, 0.5) per axis
            assert 4 - 0.5 * math.sqrt(2) - 1e-9 <= math.hypot(*p) <= 4 + 0.5 * math.sqrt(2) + 1e-9
            assert g == (-p[0], -p[1])  # goal opposite
        _assert_circle_crossing_separation(case)


def test_square_crossing_geometry():
    for case in make_cases("square-crossing", 50, 5, "test", 0):
        assert case.robot_start == (0.0, -4.0) and case.robot_goal == (0.0, 4.0)
        for p, g in zip(case.obstacle_starts, case.obstacle_goals, strict=True):
            assert abs(p[0]) <= 5 and abs(p[1]) <= 5 and abs(g[0]) <= 5 and abs(g[1]) <= 5
            assert p[0] * g[0] <= 0  # goal on the opposite side
        starts = [case.robot_start, *case.obstacle_starts]
        goals = [case.robot_goal, *case.obstacle_goals]
        for i, j in itertools.combinations(range(6), 2):
            assert _dist(starts[i], starts[j]) >= MIN_SEP
            assert _dist(goals[i], goals[j]) >= MIN_SEP


def test_make_cases_reproducible_and_prefix_stable():
    a = make_cases("circle-crossing", 20, (1, 10), "test", 7)
    b = make_cases("circle-crossing", 20, (1, 10), "test", 7)
    assert a == b
    assert make_cases("circle-crossing", 5, (1, 10), "test", 7) == a[:5]
    assert make_cases("circle-crossing", 5, (1, 10), "test", 7, start=15) == a[15:]
    assert a != make_cases("circle-crossing", 20, (1, 10), "test", 8)
    counts = [c.n_obstacles for c in make_cases("circle-crossing", 300, (1, 10), "val", 0)]
    assert min(counts) == 1 and max(counts) == 10


def test_splits_are_disjoint():
    sets = {
        split: {c.obstacle_starts for c in make_cases("circle-crossing", 300, 5, split, 0)}
        for split in ("train", "val", "test")
    }
    assert all(len(s) == 300 for s in sets.values())
    assert not sets["train"] & sets["val"]
    assert not sets["train"] & sets["test"]
    assert not sets["val"] & sets["test"]


def test_case_roundtrip_and_validation():
    case = make_cases("square-crossing", 1, 4, "train", 3)[0]
    assert case.origin == {"seed": 3, "split": "train", "index": 0}
    assert Case.from_dict(case.to_dict()) == case
    hash(case)
    with pytest.raises(ValueError, match=re.escape("obstacle_goals")):
        Case("circle-crossing", (0, 0), (0, 1), ((1.0, 1.0),), (), (0.3,), (1.0,))
    with pytest.raises(ValueError, match=re.escape("split")):
        make_cases("circle-crossing", 1, 5, "holdout", 0)
    with pytest.raises(ValueError, match=re.escape("scenario")):
        make_cases("ballroom", 1, 5, "test", 0)


def test_env_reset_uses_the_same_generator():
    from gymnasium.utils import seeding

    env = CrowdNavEnv(obstacles=(1, 10))
    env.reset(seed=42)
    rng, _ = seeding.np_random(42)  # what gymnasium seeds env.np_random with
    assert sample_case(rng, "circle-crossing", (1, 10)) == env.case


def test_radius_and_v_pref_options_reach_the_case():
    case = make_cases("circle-crossing", 1, 3, "test", 0, obstacle_radius=0.4, robot_radius=0.2)[0]
    assert case.obstacle_radii == (0.4,) * 3 and case.robot_radius == 0.2
    env = CrowdNavEnv(obstacles=3, obstacle_radius=0.4, v_pref=0.8)
    obs, _ = env.reset(seed=0)
    np.testing.assert_allclose(obs["obstacles"][:, 4], 0.4, atol=1e-7)
    np.testing.assert_allclose(obs["v_pref"], [0.8], atol=1e-7)


def test_a_jammed_crowd_is_drawn_again_from_its_own_stream():
    # Case 300031 of the test split under seed 1 draws 20 pedestrians for circle-crossing, and
    # its first draw leaves no free spot for the last one (CrowdNav's spawner would loop
    # forever): the case is drawn again from the same stream, with the same count.
    (case,) = make_cases("circle-crossing", 1, (11, 20), "test", 1, start=300031)
    assert case.n_obstacles == 20
    assert make_cases("circle-crossing", 1, (11, 20), "test", 1, start=300031) == [case]
    _assert_circle_crossing_separation(case)


def test_a_crowd_that_never_fits_is_refused_with_the_count():
    with pytest.raises(
        ValueError,
        match=re.escape(
            "obstacles: cannot place 30 obstacles in circle-crossing (5 draws of the case, "
            "100000 tries per placement)"
        ),
    ):
        sample_case(np.random.default_rng(0), "circle-crossing", 30)
