"""Regenerate ``spawn_reference.npz``: seeded arena cases and their ORCA episodes.

The file pins circle- and square-crossing as they were before the spawn parameters became
``SpawnConfig`` (see ``docs/simulator.md``); ``tests/sim/test_sim_reference.py`` checks that
today's code still gives the same case arrays and the same episodes. Run it only to pin a
deliberate change of the arena scenarios:

    PYTHONPATH=. python tests/sim/data/make_spawn_reference.py

Contents (no pickled objects): per scenario ``<s>`` (``circle`` / ``square``),

* ``<s>_counts`` (C,) int: obstacle count of each case (``make_cases`` cases first, then the
  cases the env draws itself on ``reset(seed=i)``);
* ``<s>_starts``, ``<s>_goals`` (sum(counts), 2): the obstacles' starts and goals, case by case;
* ``<s>_steps`` (C,) int and ``<s>_outcomes`` (C,) int (index into ``OUTCOMES``);
* ``<s>_robot`` (sum(steps + 1), 2): the robot's true position from reset to the end;
* ``<s>_crowd`` (sum((steps + 1) * counts), 2): the obstacles' positions at every tick.
"""

from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path

import numpy as np

from cdplan.sim import CrowdNavEnv, ORCAPolicy, make_cases

SCENARIOS = {"circle": "circle-crossing", "square": "square-crossing"}
OUTCOMES = ("success", "collision", "timeout")
#: make_cases(scenario, N_CASES, OBSTACLES, "test", SEED), then N_RESETS env-drawn cases.
N_CASES = 20
OBSTACLES = (1, 10)
SEED = 0
N_RESETS = 5
RESET_OBSTACLES = 5
PATH = Path(__file__).with_name("spawn_reference.npz")


def episode(env: CrowdNavEnv, options=None, seed=None):
    """Run ORCA to the end; returns (case, outcome index, robot (T+1, 2), crowd (T+1, n, 2))."""
    policy = ORCAPolicy()
    obs, info = env.reset(seed=seed, options=options)
    policy.reset()
    robot = [env.robot_pos.copy()]
    crowd = [env.crowd.positions.copy()]
    while True:
        obs, _r, terminated, truncated, info = env.step(policy(obs))
        robot.append(env.robot_pos.copy())
        crowd.append(env.crowd.positions.copy())
        if terminated or truncated:
            break
    return env.case, OUTCOMES.index(info["outcome"]), np.array(robot), np.array(crowd)


def generate() -> dict[str, np.ndarray]:
    out: dict[str, np.ndarray] = {}
    for key, scenario in SCENARIOS.items():
        runs = []
        env = CrowdNavEnv(scenario, OBSTACLES)
        for case in make_cases(scenario, N_CASES, OBSTACLES, "test", SEED):
            runs.append(episode(env, options={"case": case}))
        env = CrowdNavEnv(scenario, RESET_OBSTACLES)
        for i in range(N_RESETS):
            runs.append(episode(env, seed=i))
        cases = [r[0] for r in runs]
        out[f"{key}_counts"] = np.array([c.n_obstacles for c in cases], dtype=np.int64)
        out[f"{key}_starts"] = np.concatenate([c.obstacle_arrays()[0] for c in cases])
        out[f"{key}_goals"] = np.concatenate([c.obstacle_arrays()[1] for c in cases])
        out[f"{key}_steps"] = np.array([len(r[2]) - 1 for r in runs], dtype=np.int64)
        out[f"{key}_outcomes"] = np.array([r[1] for r in runs], dtype=np.int64)
        out[f"{key}_robot"] = np.concatenate([r[2] for r in runs])
        out[f"{key}_crowd"] = np.concatenate([r[3].reshape(-1, 2) for r in runs])
    return out


def main() -> int:
    data = generate()
    fd, tmp = tempfile.mkstemp(dir=PATH.parent, suffix=".npz")
    os.close(fd)
    try:
        np.savez_compressed(tmp, **data)
        os.replace(tmp, PATH)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    print(f"wrote {PATH} ({PATH.stat().st_size} bytes)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
