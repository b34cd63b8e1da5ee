"""Observations (with history) for parity checks: random states and simulator rollouts.

A :class:`Sample` is everything one graph row needs: the current observation, the past
observations for ``StateSpec.history_obs_lags`` and the past actions for
``StateSpec.history_action_lags``. Simulator samples take their history from a real
:class:`~cdplan.runtime.HistoryBuffer` (first-tick rule included); random samples draw it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from cdplan.runtime import (
    HistoryBuffer,
    Observation,
    StateSpec,
    action_set,
    history_of,
    pack_inputs,
)


@dataclass(frozen=True)
class Sample:
    """One decision input: ``obs``, ``past_obs[i]`` for ``history_obs_lags[i]``, ``past_actions[j]``
    (m/s, world frame) for ``history_action_lags[j]``; ``source`` is ``"random"`` or ``"sim"``."""

    obs: Observation
    past_obs: tuple[Observation, ...]
    past_actions: tuple[np.ndarray, ...]
    source: str


def _random_obs(rng: np.random.Generator, n: int) -> Observation:
    v_pref = rng.uniform(0.5, 1.5)
    pos = rng.uniform(-5.0, 5.0, 2)
    # a tenth of the states sit within a robot radius of the goal (success branch of R)
    goal = pos + rng.uniform(-0.3, 0.3, 2) if rng.random() < 0.1 else rng.uniform(-5.0, 5.0, 2)
    speed = rng.uniform(0.0, v_pref)
    heading = rng.uniform(0.0, 2.0 * np.pi)
    # half of the obstacles crowd the robot (collision / discomfort branches of R)
    near = rng.random(n) < 0.5
    centre = np.where(near[:, None], pos, 0.0)
    spread = np.where(near[:, None], 1.5, 5.0)
    opos = centre + rng.uniform(-1.0, 1.0, (n, 2)) * spread
    ovel = rng.uniform(-1.0, 1.0, (n, 2))
    orad = rng.uniform(0.2, 0.4, (n, 1))
    return Observation.create(
        robot_pos=pos,
        robot_vel=[speed * np.cos(heading), speed * np.sin(heading)],
        goal=goal,
        v_pref=v_pref,
        radius=rng.uniform(0.2, 0.4),
        obstacles=np.concatenate([opos, ovel, orad], axis=1),
    )


def random_samples(
    spec: StateSpec,
    count: int,
    *,
    seed: int = 0,
    max_obstacles: int = 20,
    n_obstacles: int | None = None,
) -> list[Sample]:
    """``count`` random states with 0..max_obstacles obstacles and random history
    (``n_obstacles``: exactly that many in every observation, history included)."""
    rng = np.random.default_rng(seed)

    def n() -> int:
        return int(rng.integers(0, max_obstacles + 1)) if n_obstacles is None else n_obstacles

    out = []
    for _ in range(count):
        obs = _random_obs(rng, n())
        past = tuple(_random_obs(rng, n()) for _ in spec.history_obs_lags)
        acts = tuple(
            action_set(obs.v_pref)[int(rng.integers(0, 81))] for _ in spec.history_action_lags
        )
        out.append(Sample(obs=obs, past_obs=past, past_actions=acts, source="random"))
    return out


def sim_samples(
    spec: StateSpec,
    count: int,
    *,
    seed: int = 0,
    obstacles: tuple[int, int] = (0, 20),
    scenario: str = "circle-crossing",
    per_episode: int = 25,
) -> list[Sample]:
    """``count`` observations from simulator episodes (random actions, a random obstacle count
    per episode in ``obstacles``, at most ``per_episode`` ticks each so that many scenes are
    seen), with history kept by a :class:`HistoryBuffer` (first-tick rule included)."""
    from cdplan.sim import CrowdNavEnv

    rng = np.random.default_rng(seed)
    hist = HistoryBuffer.for_decisions(spec)
    env = CrowdNavEnv(scenario=scenario, obstacles=obstacles, action_mode="velocity")
    out: list[Sample] = []
    episode = 0
    try:
        while len(out) < count:
            raw, _ = env.reset(seed=seed * 100_003 + episode)
            episode += 1
            hist.reset()
            done = False
            ticks = 0
            while not done and len(out) < count and ticks < per_episode:
                ticks += 1
                obs = Observation.create(**raw)
                hist.begin(obs)
                past_obs, past_act = history_of(spec, hist)
                out.append(Sample(obs=obs, past_obs=past_obs, past_actions=past_act, source="sim"))
                velocity = action_set(obs.v_pref)[int(rng.integers(0, 81))]
                hist.push(obs, velocity)
                raw, _, terminated, truncated, _ = env.step(velocity)
                done = terminated or truncated
    finally:
        env.close()
    return out


def pack(samples: Sequence[Sample], spec: StateSpec, *, rows: int | None = None) -> dict:
    """Graph inputs for a batch of samples: :func:`cdplan.runtime.pack_inputs` (robot-centred,
    obstacles padded to the batch maximum or to ``rows`` for a fixed-shape graph)."""
    return pack_inputs(
        spec,
        [s.obs for s in samples],
        past_observations=[s.past_obs for s in samples],
        past_actions=[s.past_actions for s in samples],
        rows=rows,
    )
