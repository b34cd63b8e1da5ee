"""Record the golden fixture: the bundled planners' decisions on recorded simulator ticks.

``tests/runtime/test_runtime_golden.py`` replays these ticks through ``Planner.step`` (reset at
each episode start) and requires the same action and velocity on every tick and q within 1e-5.
The fixture was recorded once, before the runtime's input packing was rewritten, so the test
pins down that a refactor of the runtime changes no decision of the shipped models.

Episodes: circle-crossing, seeded, obstacle counts 0..10 (open space included), at most
``--ticks-per-episode`` ticks each, the robot driven by the causal bundled planner with a share
of random actions (so the scenes are varied, not only the planner's own path). The observations
are the simulator's float32 arrays, stored as they came (``Observation.create`` widens them to
float64 exactly, so the replay sees identical inputs).

File layout (``np.savez_compressed``, loaded with ``allow_pickle=False``):

=====================  ==========  =========================================================
key                    shape       meaning
=====================  ==========  =========================================================
robot_pos, robot_vel   (T, 2)      float32, world frame (m, m/s)
goal                   (T, 2)      float32 (m)
v_pref, radius         (T,)        float32 (m/s, m)
n_obstacles            (T,)        int64, obstacle rows of tick t
obstacles              (R, 5)      float32, the rows of all ticks concatenated (R = sum n)
episode_start          (T,)        bool, True at the first tick of each episode
<model>/action         (T,)        int64, per bundled model (``cd-lstm-rl``, ``lstm-rl``)
<model>/velocity       (T, 2)      float64, m/s, world frame
<model>/q              (T, 81)     float32
=====================  ==========  =========================================================

Usage (needs the ``[sim]`` extra; writes atomically)::

    python tools/record_golden.py                       # tests/runtime/data/golden_bundled.npz
    python tools/record_golden.py --out other.npz --episodes 10
"""

from __future__ import annotations

import argparse
import io
import sys
from pathlib import Path

import numpy as np

DEFAULT_OUT = Path("tests/runtime/data/golden_bundled.npz")
MODELS = ("cd-lstm-rl", "lstm-rl")
#: Obstacle count of each episode (0 = open space), cycled over the episodes.
OBSTACLE_COUNTS = (0, 1, 3, 5, 7, 10, 2, 10, 4)


def record(*, episodes: int, ticks_per_episode: int, seed: int, explore: float) -> dict:
    """Run the episodes and return the fixture's arrays (see the module docstring)."""
    from cdplan.runtime import Observation, Planner, action_set
    from cdplan.sim import CrowdNavEnv

    planners = {m: Planner.load(m) for m in MODELS}
    rng = np.random.default_rng(seed)
    cols: dict[str, list] = {
        k: [] for k in ("robot_pos", "robot_vel", "goal", "v_pref", "radius", "n_obstacles")
    }
    obstacle_rows: list[np.ndarray] = []
    starts: list[bool] = []
    out: dict[str, list] = {f"{m}/{k}": [] for m in MODELS for k in ("action", "velocity", "q")}
    for e in range(episodes):
        n = OBSTACLE_COUNTS[e % len(OBSTACLE_COUNTS)]
        env = CrowdNavEnv(scenario="circle-crossing", obstacles=(n, n), max_obstacles=10)
        raw, _ = env.reset(seed=seed * 1000 + e)
        for p in planners.values():
            p.reset()
        for t in range(ticks_per_episode):
            mask = raw["obstacle_mask"].astype(bool)
            for k in ("robot_pos", "robot_vel", "goal"):
                cols[k].append(np.asarray(raw[k], np.float32))
            cols["v_pref"].append(np.float32(raw["v_pref"].reshape(())))
            cols["radius"].append(np.float32(raw["radius"].reshape(())))
            cols["n_obstacles"].append(int(mask.sum()))
            obstacle_rows.append(np.asarray(raw["obstacles"], np.float32)[mask])
            starts.append(t == 0)
            obs = Observation.create(**raw)
            cmds = {m: p.step(obs, return_q=True) for m, p in planners.items()}
            for m, c in cmds.items():
                out[f"{m}/action"].append(c.action)
                out[f"{m}/velocity"].append(c.velocity)
                out[f"{m}/q"].append(c.q)
            velocity = cmds["cd-lstm-rl"].velocity
            if rng.random() < explore:
                velocity = action_set(obs.v_pref)[int(rng.integers(0, 81))]
            raw, _, terminated, truncated, _ = env.step(velocity)
            if terminated or truncated:
                break
        env.close()
    arrays = {k: np.asarray(v) for k, v in cols.items()}
    arrays["n_obstacles"] = arrays["n_obstacles"].astype(np.int64)
    arrays["obstacles"] = np.concatenate(obstacle_rows, axis=0).reshape(-1, 5)
    arrays["episode_start"] = np.asarray(starts, bool)
    for k, v in out.items():
        arrays[k] = np.asarray(v)
    for m in MODELS:
        arrays[f"{m}/action"] = arrays[f"{m}/action"].astype(np.int64)
        arrays[f"{m}/velocity"] = arrays[f"{m}/velocity"].astype(np.float64)
        arrays[f"{m}/q"] = arrays[f"{m}/q"].astype(np.float32)
    return arrays


def save(path: Path, arrays: dict) -> None:
    """``np.savez_compressed`` to ``path`` atomically (:func:`cdplan.files.atomic_write`)."""
    from cdplan.files import atomic_write

    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write(path, buf.getvalue())


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT, help=f"default {DEFAULT_OUT}")
    ap.add_argument("--episodes", type=int, default=9, help="episodes (default 9)")
    ap.add_argument("--ticks-per-episode", type=int, default=40, help="at most (default 40)")
    ap.add_argument("--seed", type=int, default=0, help="episode and exploration seed")
    ap.add_argument("--explore", type=float, default=0.25, help="share of random actions")
    args = ap.parse_args(argv)
    arrays = record(
        episodes=args.episodes,
        ticks_per_episode=args.ticks_per_episode,
        seed=args.seed,
        explore=args.explore,
    )
    save(args.out, arrays)
    t = arrays["episode_start"].size
    print(
        f"{args.out}: {t} ticks, {int(arrays['episode_start'].sum())} episodes, "
        f"obstacles per tick {int(arrays['n_obstacles'].min())}..{int(arrays['n_obstacles'].max())}"
        f", {args.out.stat().st_size / 1024:.0f} KiB"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
