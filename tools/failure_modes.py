"""Why a planner fails: every timeout and collision of a test set, classified from its last ticks.

    python tools/failure_modes.py [MODEL ...] [--cases 500] [--obstacles 1-10] [--seed 0]

MODEL as for ``cdplan eval`` (default: both bundled planners). Runs the test cases (split
``test``, circle-crossing) and, for each failed episode, looks at the last ``--window`` seconds
(default 5 s):

* timeout, **stalled in open space**: every obstacle static (speed < 0.05 m/s) and at least
  1 m (surface to surface) from the robot during the whole window: the crowd has passed and the
  robot dithers although nothing is in its way;
* timeout, **stalled at a static obstacle**: every obstacle static, one closer than 1 m;
* timeout, **among moving obstacles**: some obstacle still moves;
* collision with a **moving** or a **static** obstacle (the one closest at the end).

Prints counts per class and per obstacle count, plus the mean distance to the goal at a
timeout. One process, no cache: ~0.1 s per episode.
"""

from __future__ import annotations

import argparse
import collections

import numpy as np

from cdplan.sim import make_cases, resolve_model, run_episode
from cdplan.sim.cases import parse_obstacle_count
from cdplan.sim.env import CrowdNavEnv

STATIC_SPEED = 0.05  # m/s
NEAR = 1.0  # m, surface to surface


def classify(policy, case, window_ticks: int) -> tuple[str, float]:
    """(class, final goal distance in m) of one episode; class "success" when it succeeds."""
    env = CrowdNavEnv(obstacles=case.n_obstacles, max_obstacles=max(case.n_obstacles, 1))
    # per tick (the observation each action was chosen from): closest surface distance,
    # fastest obstacle speed, speed of the closest obstacle
    ticks: list[tuple[float, float, float]] = []

    def on_step(obs, action, reward, info) -> None:
        ob = np.asarray(obs["obstacles"], dtype=np.float64)[: case.n_obstacles]
        if not len(ob):
            ticks.append((np.inf, 0.0, 0.0))
            return
        gap = np.hypot(*(ob[:, :2] - np.asarray(obs["robot_pos"])).T) - ob[:, 4] - case.robot_radius
        speed = np.hypot(ob[:, 2], ob[:, 3])
        ticks.append((float(gap.min()), float(speed.max()), float(speed[np.argmin(gap)])))

    record = run_episode(env, policy, case, on_step=on_step)
    goal_distance = float(np.hypot(*(env.robot_pos - np.asarray(case.robot_goal))))
    if record.outcome == "success":
        return "success", goal_distance
    if record.outcome == "collision":
        moving = ticks[-1][2] >= STATIC_SPEED
        return ("collision, moving" if moving else "collision, static"), 0.0
    last = ticks[-window_ticks:]
    if max(s for _, s, _ in last) >= STATIC_SPEED:
        return "timeout, among moving obstacles", goal_distance
    if min(g for g, _, _ in last) >= NEAR:
        return "timeout, stalled in open space", goal_distance
    return "timeout, stalled at a static obstacle", goal_distance


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("models", nargs="*", default=["cd-lstm-rl", "lstm-rl"])
    p.add_argument("--cases", type=int, default=500)
    p.add_argument("--obstacles", default="1-10")
    p.add_argument("--seed", type=int, default=0, help="test-case seed (split 'test')")
    p.add_argument("--window", type=float, default=5.0, help="seconds looked at (s)")
    args = p.parse_args()
    cases = make_cases(
        "circle-crossing", args.cases, parse_obstacle_count(args.obstacles), "test", args.seed
    )
    window_ticks = max(1, round(args.window / 0.25))
    for name in args.models:
        policy = resolve_model(name).load()
        counts: collections.Counter[str] = collections.Counter()
        by_n: dict[str, collections.Counter[int]] = collections.defaultdict(collections.Counter)
        goal_d: list[float] = []
        for case in cases:
            kind, d = classify(policy, case, window_ticks)
            counts[kind] += 1
            by_n[kind][case.n_obstacles] += 1
            if kind.startswith("timeout"):
                goal_d.append(d)
        print(f"{name}: {len(cases)} cases, success {counts['success'] / len(cases):.3f}")
        for kind in sorted(k for k in counts if k != "success"):
            per_n = " ".join(f"{n}:{c}" for n, c in sorted(by_n[kind].items()))
            print(f"  {kind:40s} {counts[kind]:4d} ({counts[kind] / len(cases):.3f})  by n {per_n}")
        if goal_d:
            print(f"  mean goal distance at a timeout: {np.mean(goal_d):.2f} m")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
