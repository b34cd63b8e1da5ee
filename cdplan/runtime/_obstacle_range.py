"""The obstacle range: what lies farther from the robot than a model's range is left out.

A value network knows the distances it saw in training. Obstacles tens of metres away (a long
route's next crowd, far traffic) are outside that experience and were measured to unsettle the
decision in open space: on 120 m routes through three crowd patches the bundled planners
arrived in 1 of 6 (causal) and 0 of 6 (non-causal) seeded cases with every obstacle in view, and
in 9 of 12 and 12 of 12 with those beyond 10.4 m left out (docs/runtime.md, "Far obstacles"). So
:class:`cdplan.runtime.Planner` hands the graph only the obstacles whose centre, and the walls
whose nearest point, is within ``ModelSpec.obstacle_range_m`` of the robot (format 5; written by
``cdplan export --obstacle-range``). Files without a range see everything, as before.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ._layout import OBSTACLE_POS, nearest_wall_points
from ._observation import Observation


def within_range(obs: Observation, range_m: float) -> Observation:
    """``obs`` without the obstacles whose centre and the walls whose nearest point is farther
    than ``range_m`` (m) from the robot; ``obs`` itself when nothing is that far."""
    pos = obs.robot_pos
    keep_o = np.hypot(*(obs.obstacles[:, OBSTACLE_POS] - pos).T) <= range_m
    keep_w = np.hypot(*(nearest_wall_points(pos, obs.walls) - pos).T) <= range_m
    if keep_o.all() and keep_w.all():
        return obs
    return dataclasses.replace(obs, obstacles=obs.obstacles[keep_o], walls=obs.walls[keep_w])
