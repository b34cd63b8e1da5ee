"""Walls in the observation contract: validation, layouts, nearest-point rows, spec version 3."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

from cdplan.runtime import (
    OBSERVATION_KEYS,
    WALL_RADIUS,
    ModelSpec,
    Observation,
    Planner,
    as_observation,
    nearest_wall_points,
    obstacle_rows,
)

WALLS = np.array([[-2.0, 1.0, 2.0, 1.0], [3.0, -3.0, 3.0, 3.0]])


def _obs(walls=WALLS, n=2, **kw):
    rng = np.random.default_rng(1)
    obst = np.concatenate([rng.uniform(-3, 3, (n, 4)), np.full((n, 1), 0.3)], axis=1)
    return Observation.create(
        robot_pos=[0.5, -0.5], robot_vel=[0.1, 0.2], goal=[0.5, 3.5], obstacles=obst, walls=walls
    )


def test_walls_default_to_an_empty_read_only_array():
    o = Observation.create(robot_pos=[0, 0], robot_vel=[0, 0], goal=[1, 1])
    assert o.walls.shape == (0, 4) and o.n_walls == 0 and not o.walls.flags.writeable
    assert tuple(o.to_dict()) == OBSERVATION_KEYS  # the wall-free layout, as before


@pytest.mark.parametrize(
    ("walls", "message"),
    [
        (np.zeros((2, 5)), "walls: expected shape (m, 4) (x1, y1, x2, y2), got (2, 5)"),
        ([[0, 0, np.inf, 1]], "walls: expected finite values, rows [0] hold NaN or inf"),
        ("wall", "walls: expected an (n, 4) array of numbers, got 'wall'"),
    ],
)
def test_bad_walls_are_refused_naming_the_field(walls, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        _obs(walls=walls)


def test_the_mapping_layout_pads_walls_with_a_mask():
    o = _obs()
    d = o.to_dict(4, max_walls=5)
    assert d["walls"].shape == (5, 4) and d["walls"].dtype == np.float32
    assert d["wall_mask"].tolist() == [1, 1, 0, 0, 0]
    back = as_observation(d)
    np.testing.assert_array_equal(back.walls, WALLS)
    assert back.n_obstacles == 2
    with pytest.raises(ValueError, match=re.escape("wall_mask: expected shape (5,) to match")):
        as_observation({**d, "wall_mask": np.ones(3)})
    with pytest.raises(ValueError, match=re.escape("max_walls: expected >= 2 (the wall count)")):
        o.to_dict(max_walls=1)


def test_nearest_points_lie_on_the_segments():
    p = np.array([0.5, -0.5])
    q = nearest_wall_points(p, np.vstack([WALLS, [[1.0, 1.0, 1.0, 1.0]]]))
    np.testing.assert_allclose(q, [[0.5, 1.0], [3.0, -0.5], [1.0, 1.0]])
    rows = obstacle_rows(_obs())
    assert rows.shape == (4, 5)
    np.testing.assert_allclose(rows[2:], [[0.5, 1.0, 0, 0, WALL_RADIUS], [3.0, -0.5, 0, 0, 0]])


def _as_rows(o: Observation) -> Observation:
    """The same tick with the walls written out as nearest-point obstacle rows."""
    return Observation.create(
        robot_pos=o.robot_pos, robot_vel=o.robot_vel, goal=o.goal, obstacles=obstacle_rows(o)
    )


@pytest.mark.parametrize("model", ["cd-lstm-rl", "fixed8"])
def test_walls_decide_like_their_nearest_point_rows(model, model_dir):
    path = model if model == "cd-lstm-rl" else model_dir / f"{model}.onnx"
    walls, rows = Planner.load(path), Planner.load(path)
    ticks = [_obs(n=n) for n in (0, 2, 4)]
    for o in ticks:
        a, b = walls.step(o, return_q=True), rows.step(_as_rows(o), return_q=True)
        np.testing.assert_array_equal(a.q, b.q)
    walls.reset()
    rows.reset()
    a_batch = walls.step_batch([o.to_dict(6, max_walls=3) for o in ticks])
    b_batch = rows.step_batch([_as_rows(o) for o in ticks])
    assert [c.action for c in a_batch] == [c.action for c in b_batch]


def test_a_fixed_shape_graph_counts_wall_rows(model_dir):
    with pytest.raises(ValueError, match=re.escape("at most 8 obstacles, got 9")):
        Planner.load(model_dir / "fixed8.onnx").step(_obs(n=7))


def _spec_dict() -> dict:
    return json.loads(Planner.load("lstm-rl").spec.to_json())


def test_format_3_records_the_wall_encoding():
    d = _spec_dict()
    assert d["format_version"] == 3
    assert d["static_geometry"] == {"walls": "nearest-point-rows", "wall_radius": 0.0}
    d["static_geometry"]["wall_radius"] = 0.05
    assert ModelSpec.from_dict(d).wall_radius == 0.05


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (
            {"walls": "encoder"},
            "field 'walls' expected one of ['nearest-point-rows'], got 'encoder'",
        ),
        ({"wall_radius": -1.0}, "'wall_radius' expected a finite number >= 0, got -1.0"),
        ({"thickness": 1}, "unknown fields ['thickness'] (known: walls, wall_radius)"),
    ],
)
def test_bad_static_geometry_is_refused(change, message):
    d = _spec_dict()
    d["static_geometry"].update(change)
    with pytest.raises(ValueError, match=re.escape(message)):
        ModelSpec.from_dict(d)


def test_format_3_needs_the_block_and_format_2_gets_the_default():
    d = _spec_dict()
    block = d.pop("static_geometry")
    with pytest.raises(ValueError, match=re.escape("model spec: missing field 'static_geometry'")):
        ModelSpec.from_dict(d)
    d["format_version"] = 2
    assert ModelSpec.from_dict(d) == ModelSpec.from_dict(
        {**d, "format_version": 3, "static_geometry": block}
    )
    with pytest.raises(ValueError, match=re.escape("unknown fields ['static_geometry']")):
        ModelSpec.from_dict({**d, "static_geometry": block})
