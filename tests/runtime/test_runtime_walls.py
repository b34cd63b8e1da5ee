"""Walls in the observation contract: validation, layouts, wall rows, spec versions 3 and 4."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from cdplan.runtime import (
    NEAREST_POINT,
    OBSERVATION_KEYS,
    WALL_RADIUS,
    ModelSpec,
    Observation,
    Planner,
    WallRows,
    as_observation,
    nearest_wall_points,
    obstacle_rows,
    pack_inputs,
    sampled_wall_points,
    state_spec,
)

#: The previously bundled arena planners (spec format 3: one nearest point per wall).
ARENA = Path(__file__).parent / "data" / "arena"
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


def test_sampled_wall_points_run_along_each_wall_clipped_to_its_ends():
    walls = np.array([[-2.0, 1.0, 2.0, 1.0], [3.0, -3.0, 3.0, 3.0], [1.0, 1.0, 1.0, 1.0]])
    q = sampled_wall_points(np.array([1.9, 0.0]), walls, 5, 0.25).reshape(3, 5, 2)
    np.testing.assert_allclose(q[0], [[1.4, 1], [1.65, 1], [1.9, 1], [2, 1], [2, 1]])
    np.testing.assert_allclose(q[1], [[3, -0.5], [3, -0.25], [3, 0], [3, 0.25], [3, 0.5]])
    np.testing.assert_allclose(q[2], np.ones((5, 2)))  # a zero-length wall: its one point
    np.testing.assert_array_equal(  # the middle point of each wall is its nearest point
        q[:, 2], nearest_wall_points(np.array([1.9, 0.0]), walls)
    )
    np.testing.assert_array_equal(
        sampled_wall_points(np.array([1.9, 0.0]), walls, 1, 0.25),
        nearest_wall_points(np.array([1.9, 0.0]), walls),
    )


def test_wall_rows_fill_k_rows_per_wall_wall_by_wall():
    o = _obs()
    rows = obstacle_rows(o, wall_rows=WallRows(points=3, spacing=0.5, radius=0.1))
    assert rows.shape == (2 + 2 * 3, 5)
    np.testing.assert_allclose(rows[2:5, :2], [[0.0, 1.0], [0.5, 1.0], [1.0, 1.0]])
    assert (rows[2:, 2:4] == 0).all() and (rows[2:, 4] == 0.1).all()
    feed = pack_inputs(state_spec("noncausal"), [o], wall_rows=WallRows(points=3))
    assert feed["obstacles"].shape == (1, 8, 5) and feed["obstacle_mask"].sum() == 8
    assert obstacle_rows(o, wall_rows=NEAREST_POINT).shape == (4, 5)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"points": 4}, "wall_points: expected an odd integer >= 1, got 4"),
        ({"points": 0}, "wall_points: expected an odd integer >= 1, got 0"),
        ({"points": True}, "wall_points: expected an odd integer >= 1, got True"),
        ({"spacing": -0.1}, "wall_spacing: expected a finite number > 0 (m), got -0.1"),
        ({"radius": float("nan")}, "wall_radius: expected a finite number >= 0, got nan"),
    ],
)
def test_bad_wall_rows_are_refused(kwargs, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        WallRows(**kwargs)


def _as_rows(o: Observation, wall_rows: WallRows = NEAREST_POINT) -> Observation:
    """The same tick with the walls written out as obstacle rows (``wall_rows`` per wall)."""
    return Observation.create(
        robot_pos=o.robot_pos,
        robot_vel=o.robot_vel,
        goal=o.goal,
        obstacles=obstacle_rows(o, wall_rows=wall_rows),
    )


@pytest.mark.parametrize("model", ["cd-lstm-rl", "arena", "fixed8"])
def test_walls_decide_like_their_obstacle_rows(model, model_dir):
    """The bundled planner (5 points per wall), a format-3 file and a fixed-shape graph."""
    path = {"cd-lstm-rl": "cd-lstm-rl", "arena": ARENA / "cd-lstm-rl.onnx"}.get(
        model, model_dir / f"{model}.onnx"
    )
    walls, rows = Planner.load(path), Planner.load(path)
    k = walls.spec.wall_rows
    assert k.points == (5 if model == "cd-lstm-rl" else 1)
    ticks = [_obs(n=n) for n in (0, 2, 4)]
    for o in ticks:
        a, b = walls.step(o, return_q=True), rows.step(_as_rows(o, k), return_q=True)
        np.testing.assert_array_equal(a.q, b.q)
    walls.reset()
    rows.reset()
    a_batch = walls.step_batch([o.to_dict(6, max_walls=3) for o in ticks])
    b_batch = rows.step_batch([_as_rows(o, k) for o in ticks])
    assert [c.action for c in a_batch] == [c.action for c in b_batch]


def test_a_fixed_shape_graph_counts_wall_rows(model_dir):
    with pytest.raises(ValueError, match=re.escape("at most 8 obstacles, got 9")):
        Planner.load(model_dir / "fixed8.onnx").step(_obs(n=7))


def _spec_dict(model: str | Path = ARENA / "lstm-rl.onnx") -> dict:
    """A spec as format-4 JSON (default: a format-3 file's, one point per wall)."""
    return json.loads(Planner.load(model).spec.to_json())


@pytest.mark.parametrize("points", [5, 1])
def test_format_4_records_the_wall_encoding(points):
    d = _spec_dict("lstm-rl" if points == 5 else ARENA / "lstm-rl.onnx")
    assert d["format_version"] == 8
    assert d["static_geometry"] == {
        "walls": "nearest-point-rows",
        "wall_radius": 0.0,
        "wall_points": points,
        "wall_spacing": 0.25,
    }
    d["static_geometry"].update(wall_radius=0.05, wall_points=5, wall_spacing=0.3)
    spec = ModelSpec.from_dict(d)
    assert spec.wall_rows == WallRows(radius=0.05, points=5, spacing=0.3)
    assert ModelSpec.from_json(spec.to_json()) == spec


def test_format_3_files_see_one_nearest_point_per_wall():
    d = _spec_dict()
    d["format_version"] = 3
    d["static_geometry"] = {"walls": "nearest-point-rows", "wall_radius": 0.0}
    assert ModelSpec.from_dict(d).wall_rows == NEAREST_POINT
    d["static_geometry"]["wall_points"] = 3
    with pytest.raises(ValueError, match=re.escape("unknown fields ['wall_points']")):
        ModelSpec.from_dict(d)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (
            {"walls": "encoder"},
            "field 'walls' expected one of ['nearest-point-rows'], got 'encoder'",
        ),
        ({"wall_radius": -1.0}, "'wall_radius' expected a finite number >= 0, got -1.0"),
        (
            {"thickness": 1},
            "unknown fields ['thickness'] (known: walls, wall_radius, wall_points, wall_spacing)",
        ),
        ({"wall_points": 2}, "static_geometry: wall_points: expected an odd integer >= 1, got 2"),
        ({"wall_points": 1.0}, "field 'wall_points' expected int, got 1.0"),
        ({"wall_spacing": 0}, "wall_spacing: expected a finite number > 0 (m), got 0.0"),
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
        {**d, "format_version": 5, "static_geometry": block}
    )
    with pytest.raises(ValueError, match=re.escape("unknown fields ['static_geometry']")):
        ModelSpec.from_dict({**d, "static_geometry": block})
