"""Embed the planner in a robot control loop: one ``Planner.step`` per control tick.

What a robot's code does with cdplan, and all it needs: ``numpy``, ``onnxruntime`` and
``cdplan`` itself (no torch, no simulator). Run it with ``python examples/01_embed_planner.py``
(or ``python examples/01_embed_planner.py path/to/model.onnx`` for another planner graph).

The loop below stands in for your robot: each tick (``DT`` = 0.25 s, the period the bundled
planners were trained with) it

1. builds the observation from its own state estimate (position, velocity, goal, preferred speed,
   radius; world frame, metres, m/s) and the obstacles it tracks (``(n, 5)``: px, py, vx, vy,
   radius; n may be 0);
2. calls ``planner.step(obs)``, which returns a :class:`cdplan.Command` whose ``velocity`` is
   the world-frame velocity to hold for the next tick;
3. sends that velocity to its motor controller (here: integrates it, ``p += v * DT``).

Two obstacles cross the robot's path at constant velocity, simulated by hand. Call
``planner.reset()`` whenever a new episode (a new goal) starts: it clears the history that
causal models keep between ticks.
"""

from __future__ import annotations

import sys

import numpy as np

from cdplan import Observation, Planner

DT = 0.25  # s, control period
ROBOT_RADIUS = 0.3  # m
V_PREF = 1.0  # m/s


def main(model: str | None = None) -> int:
    """Run the control loop with ``model`` (None: the bundled causal planner); exit code."""
    planner = Planner.load(model)  # None: the bundled causal planner "cd-lstm-rl"
    print(f"loaded {planner!r}")

    robot_pos = np.array([0.0, -4.0])
    robot_vel = np.zeros(2)
    goal = np.array([0.0, 4.0])
    # two obstacles (px, py, vx, vy, radius), crossing the robot's path at constant velocity
    obstacles = np.array(
        [
            [-3.0, 0.0, 0.8, 0.0, 0.3],  # left to right across the middle
            [2.0, 2.5, -0.5, -0.3, 0.3],  # diagonal, from the upper right
        ]
    )

    planner.reset()
    min_sep = np.inf
    for tick in range(200):
        obs = Observation.create(
            robot_pos=robot_pos,
            robot_vel=robot_vel,
            goal=goal,
            v_pref=V_PREF,
            radius=ROBOT_RADIUS,
            obstacles=obstacles,
        )
        cmd = planner.step(obs)  # one onnxruntime call: ~1 ms on one CPU thread

        # "send" the command: a holonomic robot holds this velocity for one tick
        robot_vel = cmd.velocity
        robot_pos = robot_pos + robot_vel * DT
        obstacles[:, 0:2] += obstacles[:, 2:4] * DT

        sep = np.hypot(*(obstacles[:, 0:2] - robot_pos).T) - ROBOT_RADIUS - obstacles[:, 4]
        min_sep = min(min_sep, float(sep.min()))
        if tick % 4 == 0:
            print(
                f"t={tick * DT:5.2f} s  pos=({robot_pos[0]:+.2f}, {robot_pos[1]:+.2f})  "
                f"cmd=({cmd.velocity[0]:+.2f}, {cmd.velocity[1]:+.2f}) m/s  action {cmd.action}"
            )
        if np.linalg.norm(goal - robot_pos) < ROBOT_RADIUS:
            print(f"goal reached after {(tick + 1) * DT:.2f} s, closest approach {min_sep:.2f} m")
            return 0
    print(f"goal not reached in {200 * DT:.0f} s (closest approach {min_sep:.2f} m)")
    return 1


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1] if len(sys.argv) > 1 else None))
