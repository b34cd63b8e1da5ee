"""Quick latency figure for an exported graph: median ``Planner.step`` time at a given n."""

from __future__ import annotations

import os
import time

import numpy as np

from cdplan.runtime import Observation, Planner


def latency_scene(n_obstacles: int, *, seed: int = 0) -> Observation:
    """A circle-crossing-like tick: robot at (0, -4) heading to (0, 4), n obstacles around."""
    rng = np.random.default_rng(seed)
    ang = rng.uniform(0.0, 2.0 * np.pi, n_obstacles)
    pos = 4.0 * np.stack([np.cos(ang), np.sin(ang)], axis=1) + rng.uniform(
        -0.5, 0.5, (n_obstacles, 2)
    )
    vel = -0.8 * pos / np.maximum(np.linalg.norm(pos, axis=1, keepdims=True), 1e-9)
    obstacles = np.concatenate([pos, vel, np.full((n_obstacles, 1), 0.3)], axis=1)
    return Observation.create(
        robot_pos=[0.0, -4.0], robot_vel=[0.0, 0.5], goal=[0.0, 4.0], obstacles=obstacles
    )


def step_latency_ms(
    model: str | os.PathLike[str] | Planner, *, n_obstacles: int = 10, repeats: int = 300
) -> tuple[float, float]:
    """(median, p99) milliseconds of ``Planner.step`` on one thread, after a warm-up."""
    planner = model if isinstance(model, Planner) else Planner.load(model, threads=1)
    obs = latency_scene(n_obstacles)
    for _ in range(min(50, repeats)):
        planner.step(obs)
    times = np.empty(repeats)
    for i in range(repeats):
        t0 = time.perf_counter()
        planner.step(obs)
        times[i] = time.perf_counter() - t0
    return float(np.median(times) * 1e3), float(np.percentile(times, 99) * 1e3)
