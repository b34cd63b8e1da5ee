"""The obstacle range (spec format 5): far obstacles and walls are left out of the inputs."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

from cdplan.runtime import ModelSpec, Observation, Planner, within_range

ARENA = Path(__file__).parent / "data" / "arena"
NEAR = [[1.0, 0.5, -0.5, 0.0, 0.3], [-1.5, 2.0, 0.3, -0.4, 0.3]]
FAR = [[14.0, 3.0, -1.0, 0.0, 0.3]]  # 14.3 m from the robot
WALLS = [[-3.0, 1.0, 3.0, 1.0], [30.0, -5.0, 30.0, 5.0]]  # 1 m and 30 m away


def _obs(rows, walls=()):
    return Observation.create(
        robot_pos=[0.0, 0.0], robot_vel=[0.2, 0.1], goal=[0.0, 6.0], obstacles=rows, walls=walls
    )


def test_within_range_keeps_the_near_and_drops_the_far():
    o = _obs(NEAR + FAR, WALLS)
    kept = within_range(o, 10.0)
    np.testing.assert_array_equal(kept.obstacles, np.array(NEAR))
    np.testing.assert_array_equal(kept.walls, np.array(WALLS[:1]))
    assert within_range(o, 50.0) is o  # nothing that far: the same object, no copy


def test_the_bundled_planners_leave_far_obstacles_out():
    planner = Planner.load("cd-lstm-rl")
    assert planner.obstacle_range_m == planner.spec.obstacle_range_m
    assert 5.0 < planner.obstacle_range_m < planner.spec.goal_range_m
    plain = Planner.load("cd-lstm-rl")
    for _ in range(3):  # with history: the far row never reaches the graph
        a = planner.step(_obs(NEAR + FAR, WALLS), return_q=True)
        b = plain.step(_obs(NEAR, WALLS[:1]), return_q=True)
        assert a.action == b.action and np.array_equal(a.q, b.q)
    batch = Planner.load("cd-lstm-rl").step_batch([_obs(NEAR + FAR), _obs(FAR)])
    ref = Planner.load("cd-lstm-rl").step_batch([_obs(NEAR), _obs([])])
    assert [c.action for c in batch] == [c.action for c in ref]


def test_math_inf_keeps_every_obstacle():
    everything = Planner.load("cd-lstm-rl", obstacle_range_m=math.inf)
    plain = Planner.load("cd-lstm-rl", obstacle_range_m=math.inf)
    a = everything.step(_obs(NEAR + FAR), return_q=True)
    b = plain.step(_obs(NEAR), return_q=True)
    assert not np.array_equal(a.q, b.q)  # the far obstacle was seen


def test_files_before_format_5_see_everything():
    planner = Planner.load(ARENA / "cd-lstm-rl.onnx")
    assert planner.spec.obstacle_range_m is None and planner.obstacle_range_m == math.inf


@pytest.mark.parametrize("value", [0.0, -1.0, math.nan])
def test_a_bad_obstacle_range_is_refused(value):
    message = f"obstacle_range_m: expected a distance > 0 m (math.inf: every obstacle), got {value}"
    with pytest.raises(ValueError, match=re.escape(message)):
        Planner.load("cd-lstm-rl", obstacle_range_m=value)


def _spec_dict() -> dict:
    return json.loads(Planner.load("lstm-rl").spec.to_json())


def test_format_5_records_the_obstacle_range_and_format_4_may_not():
    d = _spec_dict()
    assert d["format_version"] == 8 and d["ranges"]["obstacle_distance_m"] > 0
    assert ModelSpec.from_dict(d).obstacle_range_m == d["ranges"]["obstacle_distance_m"]
    none = {**d, "ranges": {k: v for k, v in d["ranges"].items() if k != "obstacle_distance_m"}}
    assert ModelSpec.from_dict(none).obstacle_range_m is None
    with pytest.raises(
        ValueError, match=re.escape("ranges: unknown fields ['obstacle_distance_m']")
    ):
        v4 = {k: v for k, v in d.items() if k != "safety"}  # the bundled files' format-6 block
        ModelSpec.from_dict({**v4, "format_version": 4})
    d["ranges"]["obstacle_distance_m"] = -2.0
    with pytest.raises(
        ValueError,
        match=re.escape("model spec: ranges 'obstacle_distance_m' expected a number > 0, got -2.0"),
    ):
        ModelSpec.from_dict(d)
