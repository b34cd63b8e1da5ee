"""State specs: which history a model's value network consumes (docs/runtime.md, History).

A spec lists *joint-state lags* (0 = S_t, 1 = S_{t-1}, 2 = S_{t-2}) and *action lags*
(1 = v_{t-1}, 2 = v_{t-2}). **Lags are relative to the tick whose state is valued.** The value
network V is trained on causal states C_t of real ticks. At decision time a candidate action ``a``
at tick t is scored as ``q(a) = R(S_t, a) + gamma^(dt * v_pref) * V(C_{t+1|a})``, so inside
``C_{t+1|a}``:

* state lag 0 is the predicted joint state S_{t+1|a} (obstacles propagated at constant velocity),
* state lag k >= 1 is S_{t+1-k}: lag 1 is the *current* observation, lag 2 needs S_{t-1}
  from the history buffer,
* action lag 1 is the candidate ``a`` itself, action lag m >= 2 is v_{t+1-m} from the history.

Hence :attr:`StateSpec.history_obs_lags` / :attr:`StateSpec.history_action_lags`: what the
runtime's history buffer must hold, and exactly the history inputs of the exported graph.
"""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True, slots=True)
class StateSpec:
    """Lags consumed by a value network; see the module docstring for their meaning."""

    state_lags: tuple[int, ...]
    action_lags: tuple[int, ...] = ()
    # derived once (read on every planner tick); not part of equality or repr
    _history_obs: tuple[int, ...] = field(init=False, repr=False, compare=False)
    _history_actions: tuple[int, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not self.state_lags:
            raise ValueError("state_lags: expected at least one joint-state lag, got ()")
        if any(k < 0 for k in self.state_lags) or list(self.state_lags) != sorted(
            set(self.state_lags)
        ):
            raise ValueError(
                f"state_lags: expected distinct increasing lags >= 0, got {self.state_lags}"
            )
        if any(m < 1 for m in self.action_lags) or list(self.action_lags) != sorted(
            set(self.action_lags)
        ):
            raise ValueError(
                f"action_lags: expected distinct increasing lags >= 1, got {self.action_lags}"
            )
        object.__setattr__(self, "_history_obs", tuple(k - 1 for k in self.state_lags if k >= 2))
        object.__setattr__(
            self, "_history_actions", tuple(m - 1 for m in self.action_lags if m >= 2)
        )

    @property
    def history_obs_lags(self) -> tuple[int, ...]:
        """Past observations needed at decision time, as lags from now (1 = S_{t-1})."""
        return self._history_obs

    @property
    def history_action_lags(self) -> tuple[int, ...]:
        """Past actions needed at decision time, as lags from the current tick (1 = v_{t-1})."""
        return self._history_actions

    def to_dict(self) -> dict[str, list[int]]:
        return {"state_lags": list(self.state_lags), "action_lags": list(self.action_lags)}

    @classmethod
    def from_dict(cls, d: dict) -> StateSpec:
        try:
            return cls(
                tuple(int(x) for x in d["state_lags"]), tuple(int(x) for x in d["action_lags"])
            )
        except (KeyError, TypeError) as exc:
            raise ValueError(
                f"state_spec: expected {{'state_lags': [...], 'action_lags': [...]}}, got {d!r}"
            ) from exc


#: The paper's state variants (Table 7 names v1..v6; v4 is the non-causal model).
STATE_VARIANTS: dict[str, StateSpec] = {
    "noncausal": StateSpec((0,), ()),
    "causal": StateSpec((0, 1), (1,)),
    "v1": StateSpec((0,), (1,)),
    "v2": StateSpec((0, 1), ()),
    "v3": StateSpec((1,), (1,)),
    "v4": StateSpec((0,), ()),
    "v5": StateSpec((0, 1), (1, 2)),
    "v6": StateSpec((0, 1, 2), (1,)),
}


def state_spec(name: str) -> StateSpec:
    """Look up a named variant (``noncausal``, ``causal``, ``v1``..``v6``)."""
    try:
        return STATE_VARIANTS[name]
    except KeyError:
        raise ValueError(f"state: expected one of {sorted(STATE_VARIANTS)}, got {name!r}") from None
