"""Training on a scenario mix: each episode's family and obstacle count, its case and limits.

With ``TrainConfig.scenario == "mix"`` (docs/training.md, "Training on the mix"), case ``i`` of
split ``s`` first draws its entry of ``scenario_mix`` (probability proportional to the weight)
and then its obstacle count (uniform in the entry's inclusive range) from its own stream,
``np.random.default_rng(np.random.SeedSequence([seed, SPLIT_IDS[s], i, MIX_STREAM]))``, and is
then case ``i`` of that family with that count (:func:`cdplan.sim.make_cases`, whose stream
for case ``i`` is a different one). The draw is a function of (seed, split, index) only: a
resumed run draws what the unbroken one drew, and the validation set (split ``val``) is the
same fixed, seeded mixed set at every validation. Other scenarios are unchanged: one family,
the config's obstacle range.

Lockstep groups mix families freely: every env of a mix run pads its observation to the mix's
largest row count (:func:`mix_rows`: pedestrians + pillars + wall rows) and wall
count (:func:`mix_walls`), so every state of a group has one shape. Imports the simulator
(numpy, gymnasium, RVO2), not torch.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from .config import MIX, MixEntry, TrainConfig

if TYPE_CHECKING:
    from cdplan.sim import Case

#: Last entropy word of the mix draw's stream (nonzero, so never a case's own stream).
MIX_STREAM = 0x6D6978


def mix_walls(mix: Sequence[MixEntry]) -> int:
    """The most wall segments a case of any entry of ``mix`` has."""
    from cdplan.sim.env import WALLS_PER_SCENARIO

    return max((WALLS_PER_SCENARIO.get(name, 0) for name, *_ in mix), default=0)


def mix_rows(mix: Sequence[MixEntry], *, wall_points: int = 1) -> int:
    """The most obstacle rows an observation of any entry fills (>= 1): its largest count
    (times the patches in long-route), plus pillars, plus ``wall_points`` rows per wall
    (:func:`cdplan.runtime.pack_inputs`). 20 for :data:`cdplan.train.config.DEFAULT_MIX`
    with one row per wall."""
    from cdplan.sim.env import WALLS_PER_SCENARIO, padding_for

    rows = [
        padding_for(name, (low, high)) + wall_points * WALLS_PER_SCENARIO.get(name, 0)
        for name, _w, low, high in mix
    ]
    return max([1, *rows])


def draw_entry(mix: Sequence[MixEntry], seed: int, split: str, index: int) -> tuple[str, int]:
    """Case ``index`` of ``split``'s (family, obstacle count) under ``seed`` (module docstring)."""
    from cdplan.sim import SPLIT_IDS

    if split not in SPLIT_IDS:
        raise ValueError(f"split: expected one of {list(SPLIT_IDS)}, got {split!r}")
    rng = np.random.default_rng(
        np.random.SeedSequence([int(seed), SPLIT_IDS[split], int(index), MIX_STREAM])
    )
    weights = np.array([w for _n, w, _lo, _hi in mix], dtype=np.float64)
    cum = np.cumsum(weights / weights.sum())
    k = min(int(np.searchsorted(cum, rng.random(), side="right")), len(mix) - 1)
    name, _w, low, high = mix[k]
    return name, int(rng.integers(low, high + 1))


def training_cases(cfg: TrainConfig, split: str, start: int, n: int) -> list[Case]:
    """Cases ``start .. start + n - 1`` of ``split`` under ``cfg.seed``: of ``cfg.scenario``
    with the config's obstacle range, or, with scenario mix, each of its drawn family and
    count (module docstring)."""
    from cdplan.sim import make_cases

    if cfg.scenario != MIX:
        obstacles = (cfg.obstacles_low, cfg.obstacles_high)
        return make_cases(cfg.scenario, n, obstacles, split, cfg.seed, start=start)
    out = []
    for i in range(start, start + n):
        name, count = draw_entry(cfg.scenario_mix, cfg.seed, split, i)
        out += make_cases(name, 1, count, split, cfg.seed, start=i)
    return out


def case_time_limit(cfg: TrainConfig, case: Case) -> float:
    """The time limit (s) of a mix episode on ``case``: ``cfg.time_limit`` in the arena
    families; in the route families (long-route, the geometry families) the simulator's
    rule on top of it, ``cfg.time_limit + ROUTE_TIME_FACTOR * |goal - start| / v_pref``
    (with the default 25 s exactly :func:`cdplan.sim.env.route_time_limit`)."""
    from cdplan.sim.env import ARENA_TIME_LIMIT, ROUTE_SCENARIOS, route_time_limit

    if case.scenario not in ROUTE_SCENARIOS:
        return cfg.time_limit
    route = float(np.hypot(*np.subtract(case.robot_goal, case.robot_start)))
    return cfg.time_limit - ARENA_TIME_LIMIT + route_time_limit(route, case.robot_v_pref)
