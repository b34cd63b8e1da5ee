"""Goal rules shared by the planner, the simulator, the MAVLink bridge and the viewer.

* **Arrival** (:func:`goal_reached`): the robot has arrived when its centre is closer than the
  goal tolerance to the goal. The default tolerance is the robot radius, which is CrowdNav's
  success rule and the one every planner was trained with (docs/simulator.md).
* **Far goals** (:func:`intermediate_goal`): a value network only knows the goal distances it
  saw in training (:attr:`cdplan.runtime.ModelSpec.goal_range_m`, R). For a goal at a distance
  d > R, the planner is given a *moving carrot*: the point ``c(d) = max(carrot_m, 2 R - d)`` ahead
  of the robot on the straight line from the robot to the real goal, recomputed every tick. The
  ramp ``2 R - d`` makes the rule continuous at d = R (a robot that drifts just past R sees a
  goal just inside it, not a jump to ``carrot_m``); from d = 2 R - carrot_m on, the carrot sits
  ``carrot_m`` ahead. Goals inside the trained range are passed through untouched (the same
  array), so their commands are bit-identical to a planner without the rule.
  The rule is a few lines of arithmetic, so a C++ caller of the graph can
  apply it too (docs/runtime.md, "Outside the arena").
"""

from __future__ import annotations

import math

import numpy as np


def goal_reached(robot_pos: np.ndarray, goal: np.ndarray, tolerance: float) -> bool:
    """Whether the robot (position, m) is strictly closer than ``tolerance`` (m) to ``goal``."""
    dx = float(goal[0]) - float(robot_pos[0])
    dy = float(goal[1]) - float(robot_pos[1])
    return math.hypot(dx, dy) < tolerance


def intermediate_goal(
    robot_pos: np.ndarray, goal: np.ndarray, *, range_m: float, carrot_m: float
) -> np.ndarray:
    """The goal the planner is given this tick (world frame, m).

    ``goal`` itself when it is at most ``range_m`` (R) away; otherwise the point
    ``max(carrot_m, 2 R - d)`` (<= R) from ``robot_pos`` toward ``goal``, in float64.
    """
    pos = np.asarray(robot_pos, dtype=np.float64)
    delta = np.asarray(goal, dtype=np.float64) - pos
    d = math.hypot(float(delta[0]), float(delta[1]))
    if d <= range_m:
        return goal
    ahead = max(carrot_m, 2.0 * range_m - d)
    return pos + delta * (ahead / d)
