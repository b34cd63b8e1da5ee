"""Causal states of real ticks (training side), built with the runtime's ``HistoryBuffer``.

At a real tick t the trainer values ``C_t``: state lag k is S_{t-k}, action lag m is v_{t-m}
(world-frame velocity commanded at tick t-m). Both come from
:class:`cdplan.runtime.HistoryBuffer`, so the first-tick rule (repeat the first observation,
zero past actions) is the runtime's own. A transition stores ``(C_t, r_t, C_{t+1}, done)``; the
decision module's ``C_{t+1|a}`` at tick t uses exactly these lags k >= 1 / m >= 1 (lag 0
predicted instead of observed), which ``tests/train/test_train_causal.py`` checks tick by tick.

**Frame.** These states stay in the world frame, while the decision inputs are robot-centred
(:func:`cdplan.runtime.pack_inputs`). The value network only sees translation-invariant
features of them (relative positions, distances), the training arena lies at the world origin
(float32 is exact to ~1e-6 m there), and a per-tick origin would break the tick-by-tick
identity of the stored C_{t+1} and the predicted C_{t+1|a} of the tick before (different
origins).

Arrays are fixed-size (obstacles padded to ``max_obstacles`` with a mask) so they drop straight
into the replay ring buffer: ``robot`` [L, 8], ``obstacles`` [L, M, 5], ``mask`` [L, M],
``actions`` [A, 2] for L state lags and A action lags, float32.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cdplan.runtime import (
    NEAREST_POINT,
    OBSTACLE_DIM,
    ROBOT_DIM,
    HistoryBuffer,
    Observation,
    StateSpec,
    WallRows,
    write_observation,
)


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


def causal_state(
    spec: StateSpec,
    obs: Observation,
    buf: HistoryBuffer,
    max_obstacles: int,
    *,
    wall_rows: WallRows = NEAREST_POINT,
) -> CausalArrays:
    """C_t of the tick whose observation is ``obs``; ``buf`` holds the ticks before it.

    Calls ``buf.begin(obs)`` (first-tick rule); the caller pushes ``(obs, v_t)`` after deciding.
    Rows are written by :func:`cdplan.runtime.write_observation` in the world frame (module
    docstring, "Frame"), walls as ``wall_rows`` says (the decision module's).
    """
    buf.begin(obs)
    n_l = len(spec.state_lags)
    robot = np.zeros((n_l, ROBOT_DIM), dtype=np.float32)
    obst = np.zeros((n_l, max_obstacles, OBSTACLE_DIM), dtype=np.float32)
    mask = np.zeros((n_l, max_obstacles), dtype=np.float32)
    for i, k in enumerate(spec.state_lags):
        s = obs if k == 0 else buf.past_observation(k)
        if s.n_obstacles > max_obstacles:
            raise ValueError(
                f"obstacles: expected at most max_obstacles = {max_obstacles} rows, "
                f"got {s.n_obstacles}"
            )
        write_observation(robot[i], obst[i], mask[i], s, None, wall_rows=wall_rows)
    actions = np.zeros((len(spec.action_lags), 2), dtype=np.float32)
    for j, m in enumerate(spec.action_lags):
        actions[j] = buf.past_action(m)
    return CausalArrays(robot, obst, mask, actions)
