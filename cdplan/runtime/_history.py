"""History buffer shared by the runtime and the trainer (one implementation of the first-tick rule).

**First-tick rule** (docs/runtime.md, History): right after :meth:`HistoryBuffer.reset`, missing
past observations are filled by repeating the first observation seen, and missing past actions are
zero velocities. The trainer builds its causal states with this same class, so training and
deployment see identical history.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from ._observation import Observation
from ._spec import StateSpec


class HistoryBuffer:
    """Keeps the last ``max_obs_lag`` observations and ``max_action_lag`` actions of one robot.

    Usage each tick: ``past = buf.past_observation(k)`` / ``buf.past_action(m)`` for the lags
    the model needs, decide, then ``buf.push(obs, velocity)``. ``obs`` is the observation of the
    tick just decided and ``velocity`` the world-frame command (m/s) sent for it.
    """

    __slots__ = ("_actions", "_first", "_obs", "max_action_lag", "max_obs_lag")

    def __init__(self, *, max_obs_lag: int = 0, max_action_lag: int = 0) -> None:
        if max_obs_lag < 0 or max_action_lag < 0:
            raise ValueError(
                f"history lags: expected >= 0, got obs {max_obs_lag}, action {max_action_lag}"
            )
        self.max_obs_lag = int(max_obs_lag)
        self.max_action_lag = int(max_action_lag)
        self._obs: deque[Observation] = deque(maxlen=max(self.max_obs_lag, 1))
        self._actions: deque[np.ndarray] = deque(maxlen=max(self.max_action_lag, 1))
        self._first: Observation | None = None

    @classmethod
    def for_decisions(cls, spec: StateSpec) -> HistoryBuffer:
        """A buffer exactly deep enough for the decision-time history inputs of ``spec``."""
        return cls(
            max_obs_lag=max(spec.history_obs_lags, default=0),
            max_action_lag=max(spec.history_action_lags, default=0),
        )

    def reset(self) -> None:
        """Forget everything: the next tick is a first tick."""
        self._obs.clear()
        self._actions.clear()
        self._first = None

    def begin(self, obs: Observation) -> None:
        """Call with each tick's observation before reading lags (remembers the first one)."""
        if self._first is None:
            self._first = obs

    def past_observation(self, lag: int) -> Observation:
        """S_{t-lag} for lag >= 1; the first observation of the episode when not seen yet."""
        if not 1 <= lag <= self.max_obs_lag:
            raise ValueError(f"lag: expected 1..{self.max_obs_lag}, got {lag}")
        if lag <= len(self._obs):
            return self._obs[-lag]
        if self._first is None:
            raise ValueError("history: call begin(obs) before reading past observations")
        return self._first

    def past_action(self, lag: int) -> np.ndarray:
        """v_{t-lag} (m/s, world frame) for lag >= 1; zeros when not taken yet."""
        if not 1 <= lag <= self.max_action_lag:
            raise ValueError(f"lag: expected 1..{self.max_action_lag}, got {lag}")
        if lag <= len(self._actions):
            return self._actions[-lag]
        return np.zeros(2, dtype=np.float64)

    def push(self, obs: Observation, velocity: np.ndarray) -> None:
        """Record the tick just decided: its observation and the velocity commanded."""
        self.begin(obs)
        if self.max_obs_lag:
            self._obs.append(obs)
        if self.max_action_lag:
            self._actions.append(np.asarray(velocity, dtype=np.float64).reshape(2).copy())
