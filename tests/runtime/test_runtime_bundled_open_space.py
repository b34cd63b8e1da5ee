"""The bundled planners drive an 8 m goal in open space at full speed (issue "Train for the
world": within 8.3 s from any heading), from rest, at the origin and far from it.

Exact holonomic kinematics (``p += v dt``, the command is the next velocity), no obstacles;
arrival is ``Command.reached``. Base install only.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from cdplan.runtime import Planner, bundled_model_path

HEADINGS_RAD = (0.3, 2.0, 4.4)  # none on an action-set direction
OFFSETS_M = ((0.0, 0.0), (4.5e5, 5.2e6))


@pytest.mark.parametrize("name", ["cd-lstm-rl", "lstm-rl"])
def test_an_8m_open_goal_takes_at_most_8_3s_from_every_heading(name, open_goal_time):
    if not bundled_model_path(name).is_file():
        pytest.skip(f"bundled model {name!r} not installed")
    planner = Planner.load(name)
    times = [
        open_goal_time(
            planner, np.asarray(off) + 8.0 * np.array([math.cos(h), math.sin(h)]), start=off
        )
        for off in OFFSETS_M
        for h in HEADINGS_RAD
    ]
    assert max(times) <= 8.3, times
