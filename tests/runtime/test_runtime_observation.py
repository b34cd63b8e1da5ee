"""``Observation(...)`` validates like ``Observation.create`` and owns read-only copies."""

from __future__ import annotations

import re

import numpy as np
import pytest

from cdplan.runtime import Observation

_GOOD = {
    "robot_pos": [0.0, 0.0],
    "robot_vel": [0.0, 0.0],
    "goal": [0.0, 4.0],
    "v_pref": 1.0,
    "radius": 0.3,
    "obstacles": np.zeros((0, 5)),
}


@pytest.mark.parametrize(
    ("field", "bad", "message"),
    [
        ("robot_pos", [np.nan, 0.0], "robot_pos: expected finite values, got [nan, 0.0]"),
        ("robot_vel", [0.0, 1.0, 2.0], "robot_vel: expected shape (2,), got (3,)"),
        ("goal", "north", "goal: expected 2 numbers, got 'north'"),
        ("v_pref", -1.0, "v_pref: expected a value >= 0, got -1.0"),
        ("radius", np.inf, "radius: expected a finite number, got inf"),
        ("obstacles", np.zeros((3, 4)), "obstacles: expected shape (n, 5)"),
        ("obstacles", [[0, np.nan, 0, 0, 0.3]], "obstacles: expected finite values, rows [0]"),
    ],
)
def test_direct_construction_validates(field, bad, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        Observation(**{**_GOOD, field: bad})
    with pytest.raises(ValueError, match=re.escape(message)):
        Observation.create(**{**_GOOD, field: bad})


def test_arrays_are_read_only_copies():
    pos = np.array([1.0, 2.0])
    obstacles = np.array([[1.0, 0.0, 0.0, 0.0, 0.3]])
    o = Observation(**{**_GOOD, "robot_pos": pos, "obstacles": obstacles})
    pos[0] = 99.0  # the caller reuses its buffers: the observation must not change
    obstacles[0, 0] = 99.0
    assert o.robot_pos.tolist() == [1.0, 2.0] and o.obstacles[0, 0] == 1.0
    for arr in (o.robot_pos, o.robot_vel, o.goal, o.obstacles):
        assert not arr.flags.writeable and arr.dtype == np.float64
    assert isinstance(o.v_pref, float) and isinstance(o.radius, float)


def test_mask_shape_is_checked():
    with pytest.raises(ValueError, match=re.escape("obstacle_mask: expected shape (2,)")):
        Observation.create(**{**_GOOD, "obstacles": np.zeros((2, 5)), "obstacle_mask": [1]})
