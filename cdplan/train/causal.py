"""Causal states of real ticks (training side), built with the runtime's ``HistoryBuffer``.

At a real tick t the trainer values ``C_t``: state lag k is S_{t-k}, action lag m is v_{t-m}
(world-frame velocity commanded at tick t-m). Both come from
:class:`cdplan.runtime.HistoryBuffer`, so the first-tick rule (repeat the first observation,
zero past actions) is the runtime's own. A transition stores ``(C_t, r_t, C_{t+1}, done)``; the
decision module's ``C_{t+1|a}`` at tick t uses exactly these lags k >= 1 / m >= 1 (lag 0
predicted instead of observed), which ``tests/train/test_causal.py`` checks tick by tick.

Arrays are fixed-size (obstacles padded to ``max_obstacles`` with a mask) so they drop straight
into the replay ring buffer: ``robot`` [L, 8], ``obstacles`` [L, M, 5], ``mask`` [L, M],
``actions`` [A, 2] for L state lags and A action lags, float32.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cdplan.runtime import HistoryBuffer, Observation, StateSpec


@dataclass(frozen=True)
class CausalArrays:
    """One causal state in padded array form (see the module docstring for shapes)."""

    robot: np.ndarray
    obstacles: np.ndarray
    mask: np.ndarray
    actions: np.ndarray


def history_buffer(spec: StateSpec) -> HistoryBuffer:
    """A buffer deep enough for the training-side causal states of ``spec``."""
    return HistoryBuffer(
        max_obs_lag=max(spec.state_lags), max_action_lag=max(spec.action_lags, default=0)
    )


def pad_obstacles(obs: Observation, max_obstacles: int) -> tuple[np.ndarray, np.ndarray]:
    """``(obstacles [M, 5], mask [M])`` float32, real rows first, zero padding after."""
    n = obs.n_obstacles
    if n > max_obstacles:
        raise ValueError(
            f"obstacles: expected at most max_obstacles = {max_obstacles} rows, got {n}"
        )
    o = np.zeros((max_obstacles, 5), dtype=np.float32)
    m = np.zeros((max_obstacles,), dtype=np.float32)
    o[:n] = obs.obstacles
    m[:n] = 1.0
    return o, m


def causal_state(
    spec: StateSpec, obs: Observation, buf: HistoryBuffer, max_obstacles: int
) -> CausalArrays:
    """C_t of the tick whose observation is ``obs``; ``buf`` holds the ticks before it.

    Calls ``buf.begin(obs)`` (first-tick rule); the caller pushes ``(obs, v_t)`` after deciding.
    """
    buf.begin(obs)
    n_l = len(spec.state_lags)
    robot = np.zeros((n_l, 8), dtype=np.float32)
    obst = np.zeros((n_l, max_obstacles, 5), dtype=np.float32)
    mask = np.zeros((n_l, max_obstacles), dtype=np.float32)
    for i, k in enumerate(spec.state_lags):
        s = obs if k == 0 else buf.past_observation(k)
        robot[i] = s.robot_vector()
        obst[i], mask[i] = pad_obstacles(s, max_obstacles)
    actions = np.zeros((len(spec.action_lags), 2), dtype=np.float32)
    for j, m in enumerate(spec.action_lags):
        actions[j] = buf.past_action(m)
    return CausalArrays(robot, obst, mask, actions)


def decision_history(spec: StateSpec, buf: HistoryBuffer, max_obstacles: int) -> list[np.ndarray]:
    """The decision module's history inputs for the current tick (after ``buf.begin(obs)``).

    In ``DecisionModule.input_names`` order, without the batch axis: per
    ``spec.history_obs_lags`` k: robot [8], obstacles [M, 5], mask [M]; then per
    ``spec.history_action_lags`` m: action [2].
    """
    out: list[np.ndarray] = []
    for k in spec.history_obs_lags:
        s = buf.past_observation(k)
        o, m = pad_obstacles(s, max_obstacles)
        out += [s.robot_vector().astype(np.float32), o, m]
    for m in spec.history_action_lags:
        out.append(buf.past_action(m).astype(np.float32))
    return out
