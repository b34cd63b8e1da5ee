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


def arrival_time_s(planner: Planner, start: np.ndarray, goal: np.ndarray) -> float:
    dt = planner.spec.dt
    planner.reset()
    pos, vel, t = start.astype(np.float64), np.zeros(2), 0.0
    while not (cmd := planner.step({"robot_pos": pos, "robot_vel": vel, "goal": goal})).reached:
        vel = np.asarray(cmd.velocity)
        pos, t = pos + vel * dt, t + dt
        if t > 30.0:
            return math.inf
    return t


@pytest.mark.parametrize("name", ["cd-lstm-rl", "lstm-rl"])
def test_an_8m_open_goal_takes_at_most_8_3s_from_every_heading(name):
    if not bundled_model_path(name).is_file():
        pytest.skip(f"bundled model {name!r} not installed")
    planner = Planner.load(name)
    times = [
        arrival_time_s(
            planner, np.asarray(off), np.asarray(off) + 8.0 * np.array([math.cos(h), math.sin(h)])
        )
        for off in OFFSETS_M
        for h in HEADINGS_RAD
    ]
    assert max(times) <= 8.3, times
