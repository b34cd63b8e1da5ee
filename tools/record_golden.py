"""Record a golden fixture: the bundled planners' decisions on recorded simulator ticks.

``tests/runtime/test_runtime_golden.py`` replays these ticks through ``Planner.step`` (reset at
each episode start) and requires the same action and velocity on every tick and q within 1e-5,
so a refactor of the runtime cannot silently change a decision of a shipped model. Five
fixtures exist:

* ``tests/runtime/data/golden_bundled.npz``: the bundled planners of today (scenario mix with
  the 1.5 s safety layer and its tie-break, spec format 7, walls), recorded with
  ``python tools/record_golden.py``;
* ``tests/runtime/data/mix4-tie01/golden.npz``: ``golden_bundled.npz`` as recorded in
  session 15, kept with the causal file it pinned (``tests/runtime/data/mix4-tie01/
  cd-lstm-rl.onnx``, the ``mix4`` network at 8000 episodes, bundled in sessions 15-17);
* ``tests/runtime/data/mix3-safety1/golden.npz``: the planners bundled before those (the
  ``mix3`` networks with the 1 s layer, spec format 6), recorded the same way when bundled;
* ``tests/runtime/data/mix3/golden.npz``: the same planners before the safety layer
  (``tests/runtime/data/mix3/*.onnx``), recorded the same way when they were bundled;
* ``tests/runtime/data/arena/golden.npz``: the previously bundled arena planners
  (``tests/runtime/data/arena/*.onnx``, circle-crossing only), recorded once before the
  runtime's input packing was rewritten; it has no wall keys.

Episodes: seeded, at most ``--ticks-per-episode`` ticks each, cycling over
:data:`EPISODES` (circle-crossing at 0..10 obstacles, then one of each geometry family: open,
pillars, corridor, doorway), the robot driven by the first model with a share of random actions
(so the scenes are varied, not only the planner's own path). The observations are the
simulator's float32 arrays, stored as they came (``Observation.create`` widens them to float64
exactly, so the replay sees identical inputs).

File layout (``np.savez_compressed``, loaded with ``allow_pickle=False``):

=====================  ==========  =========================================================
key                    shape       meaning
=====================  ==========  =========================================================
robot_pos, robot_vel   (T, 2)      float32, world frame (m, m/s)
goal                   (T, 2)      float32 (m)
v_pref, radius         (T,)        float32 (m/s, m)
n_obstacles            (T,)        int64, obstacle rows of tick t
obstacles              (R, 5)      float32, the rows of all ticks concatenated (R = sum n)
n_walls                (T,)        int64, wall segments of tick t (absent: none)
walls                  (W, 4)      float32, ``x1, y1, x2, y2`` of all ticks concatenated
episode_start          (T,)        bool, True at the first tick of each episode
<model>/action         (T,)        int64, per model name
<model>/velocity       (T, 2)      float64, m/s, world frame
<model>/q              (T, 81)     float32
=====================  ==========  =========================================================

Usage (needs the ``[sim]`` extra; writes atomically)::

    python tools/record_golden.py                       # tests/runtime/data/golden_bundled.npz
    python tools/record_golden.py --out other.npz --episodes 10 --model NAME=PATH ...
"""

from __future__ import annotations

import argparse
import io
import sys
from pathlib import Path

import numpy as np

DEFAULT_OUT = Path("tests/runtime/data/golden_bundled.npz")
MODELS = ("cd-lstm-rl", "lstm-rl")
#: ``(scenario, obstacle count)`` of each episode (0 = open space), cycled over the episodes.
EPISODES = (
    *(("circle-crossing", n) for n in (0, 1, 3, 5, 7, 10, 2, 10, 4)),
    ("open", 4),
    ("pillars", 5),
    ("corridor", 6),
    ("doorway", 5),
)


def record(
    *,
    models: dict[str, str],
    episodes: int,
    ticks_per_episode: int,
    seed: int,
    explore: float,
) -> dict:
    """Run the episodes and return the fixture's arrays (see the module docstring).

    ``models`` maps the fixture's model name to what ``Planner.load`` takes (a bundled name or
    a path); the first one drives the robot.
    """
    from cdplan.runtime import Observation, Planner, action_set
    from cdplan.sim import CrowdNavEnv

    planners = {m: Planner.load(src) for m, src in models.items()}
    driver = next(iter(planners))
    rng = np.random.default_rng(seed)
    cols: dict[str, list] = {
        k: []
        for k in ("robot_pos", "robot_vel", "goal", "v_pref", "radius", "n_obstacles", "n_walls")
    }
    obstacle_rows: list[np.ndarray] = []
    wall_rows: list[np.ndarray] = []
    starts: list[bool] = []
    out: dict[str, list] = {f"{m}/{k}": [] for m in planners for k in ("action", "velocity", "q")}
    for e in range(episodes):
        scenario, n = EPISODES[e % len(EPISODES)]
        env = CrowdNavEnv(scenario=scenario, obstacles=(n, n), max_obstacles=20)
        raw, _ = env.reset(seed=seed * 1000 + e)
        for p in planners.values():
            p.reset()
        for t in range(ticks_per_episode):
            mask = raw["obstacle_mask"].astype(bool)
            walls = np.asarray(raw.get("walls", np.zeros((0, 4))), np.float32)
            walls = walls[np.asarray(raw.get("wall_mask", np.ones(len(walls))), bool)]
            for k in ("robot_pos", "robot_vel", "goal"):
                cols[k].append(np.asarray(raw[k], np.float32))
            cols["v_pref"].append(np.float32(raw["v_pref"].reshape(())))
            cols["radius"].append(np.float32(raw["radius"].reshape(())))
            cols["n_obstacles"].append(int(mask.sum()))
            cols["n_walls"].append(len(walls))
            obstacle_rows.append(np.asarray(raw["obstacles"], np.float32)[mask])
            wall_rows.append(walls)
            starts.append(t == 0)
            obs = Observation.create(**raw)
            cmds = {m: p.step(obs, return_q=True) for m, p in planners.items()}
            for m, c in cmds.items():
                out[f"{m}/action"].append(c.action)
                out[f"{m}/velocity"].append(c.velocity)
                out[f"{m}/q"].append(c.q)
            velocity = cmds[driver].velocity
            if rng.random() < explore:
                velocity = action_set(obs.v_pref)[int(rng.integers(0, 81))]
            raw, _, terminated, truncated, _ = env.step(velocity)
            if terminated or truncated:
                break
        env.close()
    arrays = {k: np.asarray(v) for k, v in cols.items()}
    arrays["n_obstacles"] = arrays["n_obstacles"].astype(np.int64)
    arrays["n_walls"] = arrays["n_walls"].astype(np.int64)
    arrays["obstacles"] = np.concatenate(obstacle_rows, axis=0).reshape(-1, 5)
    arrays["walls"] = np.concatenate(wall_rows, axis=0).reshape(-1, 4)
    arrays["episode_start"] = np.asarray(starts, bool)
    for m in planners:
        arrays[f"{m}/action"] = np.asarray(out[f"{m}/action"], np.int64)
        arrays[f"{m}/velocity"] = np.asarray(out[f"{m}/velocity"], np.float64)
        arrays[f"{m}/q"] = np.asarray(out[f"{m}/q"], np.float32)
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
    ap.add_argument(
        "--episodes", type=int, default=len(EPISODES), help=f"episodes (default {len(EPISODES)})"
    )
    ap.add_argument("--ticks-per-episode", type=int, default=40, help="at most (default 40)")
    ap.add_argument("--seed", type=int, default=0, help="episode and exploration seed")
    ap.add_argument("--explore", type=float, default=0.25, help="share of random actions")
    ap.add_argument(
        "--model",
        action="append",
        metavar="NAME=MODEL",
        help="a model to record (repeatable; MODEL a bundled name or a path; the first drives); "
        f"default: the bundled {', '.join(MODELS)}",
    )
    args = ap.parse_args(argv)
    models = {m: m for m in MODELS}
    if args.model:
        pairs = [m.partition("=") for m in args.model]
        if any(not name or not src for name, _, src in pairs):
            ap.error(f"--model: expected NAME=MODEL, got {args.model}")
        models = {name: src for name, _, src in pairs}
    arrays = record(
        models=models,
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
        f", walls per tick up to {int(arrays['n_walls'].max())}"
        f", {args.out.stat().st_size / 1024:.0f} KiB"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
