"""Episode runner and the paper's metrics (CrowdNav ``Explorer.run_k_episodes``).

Per episode: outcome, time (s; the env time at the end), discounted reward
``sum_t gamma^(t * dt * v_pref) * r_t`` (t = 0, 1, ... the step index, gamma 0.9), the episode's
minimum surface-to-surface separation, the obstacle count, the robot's path length, and the
straight-line start-to-goal distance and preferred speed (their ratio is the time a straight
drive would take: the path-efficiency reference of ``cdplan eval --suite``).
:func:`summarize`: success / collision / timeout rates, ``nav_time`` (mean time over successful
episodes; None when there are none) and ``reward`` (mean discounted reward over all episodes).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from ..runtime import discount
from .attack import Attack, PositionAttack, attack_episode_seed
from .cases import Case
from .env import CrowdNavEnv, padding_for
from .policies import ORCAPolicy, Policy

GAMMA = 0.9


@dataclass(frozen=True)
class EpisodeRecord:
    """One episode's result. ``min_distance`` is inf for an episode without obstacles.

    ``straight_distance`` (m, ``|goal - start|``) and ``v_pref`` (m/s, the robot's) default to
    None so that records written before they existed still load.
    """

    case_index: int
    outcome: str
    time: float
    reward: float
    min_distance: float
    n_obstacles: int
    path_length: float
    steps: int
    straight_distance: float | None = None
    v_pref: float | None = None

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready (an infinite ``min_distance`` becomes None)."""
        d = asdict(self)
        if not math.isfinite(d["min_distance"]):
            d["min_distance"] = None
        return d


def discounted_return(rewards: Sequence[float], dt: float, v_pref: float, gamma: float = GAMMA):
    """``sum_t gamma^(t * dt * v_pref) * r_t`` with t from 0 (CrowdNav's cumulative reward)."""
    r = np.asarray(rewards, dtype=np.float64)
    return float(np.sum(discount(gamma, np.arange(r.size) * dt, v_pref) * r))


def _env_for(cases: Sequence[Case], env_kwargs: Mapping[str, Any] | None) -> CrowdNavEnv:
    kw = dict(env_kwargs or {})
    n_max = max((c.n_obstacles + c.n_pillars for c in cases), default=0)
    kw.setdefault("scenario", cases[0].scenario if cases else "circle-crossing")
    # Every episode replays a case: the obstacle spec only sets the padding.
    kw.setdefault("obstacles", 0)
    pad = padding_for(kw["scenario"], kw["obstacles"], kw.get("spawn"))
    kw.setdefault("max_obstacles", max(n_max, pad))
    walls = max((len(c.walls) for c in cases), default=0)
    if walls:
        kw.setdefault("max_walls", walls)
    return CrowdNavEnv(**kw)


def run_episode(
    env: CrowdNavEnv | PositionAttack,
    policy: Policy,
    case: Case | None = None,
    *,
    case_index: int = -1,
    seed: int | None = None,
    gamma: float = GAMMA,
    on_step: Callable[[dict[str, np.ndarray], np.ndarray, float, dict[str, Any]], None]
    | None = None,
) -> EpisodeRecord:
    """Run one episode of ``policy`` in ``env`` (a CrowdNavEnv, possibly wrapped) to its end.

    ``on_step(obs, action, reward, info)`` is called after each step (obs = what the policy
    saw for that action).
    """
    base: CrowdNavEnv = env.unwrapped  # type: ignore[assignment]
    planning_dt = getattr(policy, "time_step", None)
    if isinstance(policy, ORCAPolicy) and planning_dt != base.time_step:
        raise ValueError(
            f"policy: ORCAPolicy(time_step={planning_dt}) must match the env's "
            f"time_step={base.time_step}"
        )
    spec = getattr(getattr(policy, "planner", policy), "spec", None)  # a runtime Planner's
    model_dt = getattr(spec, "dt", None)
    if model_dt is not None and abs(float(model_dt) - base.time_step) > 1e-9:
        raise ValueError(
            f"policy: the model's dt {float(model_dt):g} s (its spec) differs from the env's "
            f"time_step {base.time_step:g} s; a model plans at the tick it was trained at"
        )
    options = None if case is None else {"case": case}
    obs, info = env.reset(seed=seed, options=options)
    policy.reset()
    rewards: list[float] = []
    path = 0.0
    dt = base.time_step
    while True:
        action = policy(obs)
        start = base.robot_pos
        next_obs, reward, terminated, truncated, info = env.step(action)
        reward = float(reward)  # the env's float; gymnasium types a wrapper's as SupportsFloat
        path += float(np.hypot(*(base.robot_pos - start)))
        rewards.append(reward)
        if on_step is not None:
            on_step(obs, action, reward, info)
        obs = next_obs
        if terminated or truncated:
            break
    assert base.case is not None
    return EpisodeRecord(
        case_index=int(case_index),
        outcome=str(info["outcome"]),
        time=float(info["time"]),
        reward=discounted_return(rewards, dt, base.case.robot_v_pref, gamma),
        min_distance=float(info["min_distance"]),
        n_obstacles=base.case.n_obstacles,
        path_length=path,
        steps=len(rewards),
        straight_distance=float(
            np.hypot(*np.subtract(base.case.robot_goal, base.case.robot_start))
        ),
        v_pref=float(base.case.robot_v_pref),
    )


def run_episodes(
    policy: Policy,
    cases: Sequence[Case],
    *,
    env_kwargs: Mapping[str, Any] | None = None,
    attack: Attack | None = None,
    attack_seed: int = 0,
    gamma: float = GAMMA,
    progress: bool = True,
    description: str = "episodes",
) -> list[EpisodeRecord]:
    """Run ``policy`` once on every case, in order; returns one record per case.

    ``env_kwargs``: :class:`~cdplan.sim.env.CrowdNavEnv` options (scenario and obstacle counts
    default to the cases'). ``attack``: disturb what the policy sees (:class:`PositionAttack`);
    episode ``i`` resets with ``attack_episode_seed(attack_seed, i)``, so its attack stream is
    reproducible and independent of the other episodes. ``progress``: show a
    rich progress bar.
    """
    cases = list(cases)
    env: CrowdNavEnv | PositionAttack = _env_for(cases, env_kwargs)
    if attack is not None:
        env = PositionAttack(env, attack)
    records: list[EpisodeRecord] = []

    def one(i: int, case: Case) -> None:
        seed = None if attack is None else attack_episode_seed(attack_seed, i)
        records.append(run_episode(env, policy, case, case_index=i, seed=seed, gamma=gamma))

    if progress and cases:
        from .._progress import progress_bar

        with progress_bar() as bar:
            task = bar.add_task(description, total=len(cases))
            for i, case in enumerate(cases):
                one(i, case)
                bar.advance(task)
    else:
        for i, case in enumerate(cases):
            one(i, case)
    env.close()
    return records


def summarize(records: Iterable[EpisodeRecord | Mapping[str, Any]]) -> dict[str, Any]:
    """Rates, ``nav_time`` (mean time over successes, None if none) and mean ``reward``."""
    rows = [r.to_dict() if isinstance(r, EpisodeRecord) else dict(r) for r in records]
    n = len(rows)
    if n == 0:
        return {
            "cases": 0,
            "success_rate": None,
            "collision_rate": None,
            "timeout_rate": None,
            "nav_time": None,
            "reward": None,
        }
    outcomes = [r["outcome"] for r in rows]
    success_times = [r["time"] for r in rows if r["outcome"] == "success"]
    return {
        "cases": n,
        "success_rate": outcomes.count("success") / n,
        "collision_rate": outcomes.count("collision") / n,
        "timeout_rate": outcomes.count("timeout") / n,
        "nav_time": float(np.mean(success_times)) if success_times else None,
        "reward": float(np.mean([r["reward"] for r in rows])),
    }
