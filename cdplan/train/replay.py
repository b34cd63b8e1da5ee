"""Replay memory: a preallocated ring buffer of transitions (C_t, r_t, C_{t+1}, done).

Stored per transition, in one preallocated tensor per field (no Python object per sample):

* C_t *prepared* (:meth:`ValueNetwork.prepare`: robot parts [L, 6], encoder inputs
  [L, M, 14], rotated action lags [A, 2]), so an SGD step runs only the network;
* C_{t+1} raw (robot [L, 8], obstacles [L, M, 5], mask [L, M], actions [A, 2]), from which the
  target network's value is computed;
* ``fixed`` / ``fixed_value``: demonstration transitions may carry a fixed regression target
  (their Monte-Carlo return; CrowdNav keeps its imitation samples with those values in memory);
* ``steps_left``: transitions from this one to its episode's end (1 for the last), so an
  n-step target reads r_t .. r_{t+n-1} from the following slots (an episode is stored in
  consecutive slots, and the ring overwrites a transition only after every earlier one);
* r_t, done, and ``target_value`` = V_target(C_{t+1}) under the *current* target network,
  refreshed for the whole memory whenever the target net changes and for each new episode as it
  is stored. A sampled TD target ``r + gamma^(dt v_pref) * target_value`` therefore equals
  evaluating the target network at sample time, at a fraction of the cost (it changes only
  every ``target_update`` episodes).

The whole memory round-trips through :meth:`state_dict` / :meth:`load_state_dict` (plain
tensors), which is what makes ``--resume`` exact.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import torch

from .causal import CausalArrays
from .features import joint_features

_RAW = ("robot", "obstacles", "mask", "actions")
_PREP = ("rpart", "x", "act")


def stack_raw(states: list[CausalArrays]) -> dict[str, torch.Tensor]:
    """Causal states -> batched raw ``robot`` [n, L, 8], ``obstacles``, ``mask``, ``actions``."""
    return {f: torch.from_numpy(np.stack([getattr(s, f) for s in states])) for f in _RAW}


def raw_value_input(raw: dict[str, torch.Tensor]):
    """Batched raw tensors -> ``(states, actions)`` in :meth:`ValueNetwork.forward` layout."""
    robot, obst, mask, acts = (raw[f] for f in _RAW)
    states = [(robot[:, i], obst[:, i], mask[:, i]) for i in range(robot.shape[1])]
    actions = [acts[:, j] for j in range(acts.shape[1])]
    return states, actions


@torch.no_grad()
def prepare_raw(value_net, raw: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    """Raw batched causal states -> prepared tensors ``rpart`` [n, L, 6], ``x``, ``act``."""
    states, actions = raw_value_input(raw)
    prepared, rotated = value_net.prepare(states, actions)
    n = raw["robot"].shape[0]
    return {
        "rpart": torch.stack([p[0] for p in prepared], dim=1),
        "x": torch.stack([p[1] for p in prepared], dim=1),
        "act": torch.stack(rotated, dim=1) if rotated else torch.zeros(n, 0, 2),
    }


@torch.no_grad()
def sort_orders(value_net, raw: dict[str, torch.Tensor]) -> torch.Tensor:
    """[n, L, M] int64: for each state lag, the raw obstacle index of each row of the prepared
    encoder input (``encoder.sort_order``), so a drop of raw obstacle i hits the same obstacle
    in every lag (OREA, docs/training.md)."""
    robot, obst, mask = raw["robot"], raw["obstacles"], raw["mask"]
    out = []
    for i in range(robot.shape[1]):
        rows, _ = joint_features(robot[:, i], obst[:, i], mask[:, i])
        out.append(value_net.encoder.sort_order(rows, mask[:, i]))
    return torch.stack(out, dim=1)


def prepared_value_input(prep: dict[str, torch.Tensor]):
    """Prepared batched tensors -> ``(prepared, rotated)`` for :meth:`ValueNetwork.evaluate`."""
    rpart, x, act = prep["rpart"], prep["x"], prep["act"]
    prepared = [(rpart[:, i], x[:, i]) for i in range(rpart.shape[1])]
    rotated = [act[:, j] for j in range(act.shape[1])]
    return prepared, rotated


class ReplayMemory:
    """Ring buffer of ``capacity`` transitions; the oldest are overwritten first."""

    def __init__(
        self,
        *,
        capacity: int,
        n_state_lags: int,
        n_action_lags: int,
        max_obstacles: int,
        enc_dim: int = 14,
        track_order: bool = False,
    ) -> None:
        if capacity < 1:
            raise ValueError(f"replay capacity: expected >= 1, got {capacity}")
        self.capacity = int(capacity)
        c, n_l, n_a, m = self.capacity, n_state_lags, n_action_lags, max_obstacles
        self.nxt = {
            "robot": torch.zeros(c, n_l, 8),
            "obstacles": torch.zeros(c, n_l, m, 5),
            "mask": torch.zeros(c, n_l, m),
            "actions": torch.zeros(c, n_a, 2),
        }
        self.cur = {
            "rpart": torch.zeros(c, n_l, 6),
            "x": torch.zeros(c, n_l, m, enc_dim),
            "act": torch.zeros(c, n_a, 2),
        }
        self.reward = torch.zeros(c)
        self.done = torch.zeros(c)
        self.target_value = torch.zeros(c)
        #: 1 where the transition's regression target is fixed (a demonstration's Monte-Carlo
        #: return, as CrowdNav keeps its imitation samples in memory), 0 for a TD target.
        self.fixed = torch.zeros(c)
        self.fixed_value = torch.zeros(c)
        self.steps_left = torch.ones(c, dtype=torch.int64)
        #: with ``track_order``: :func:`sort_orders` of each stored C_t (sampled as ``order``)
        self.order = torch.zeros(c, n_l, m, dtype=torch.int64) if track_order else None
        self.size = 0
        self.pos = 0

    def __len__(self) -> int:
        return self.size

    def push_episode(
        self,
        states: list[CausalArrays],
        rewards: list[float],
        terminal: bool,
        value_net,
        fixed_values: np.ndarray | None = None,
    ) -> torch.Tensor | None:
        """Store an episode: ``states`` C_0..C_T (T + 1 entries), ``rewards`` r_0..r_{T-1}.

        ``terminal``: the last transition ends the episode (success or collision, so its TD
        target is the reward alone). ``value_net`` prepares C_t (weight-free).
        ``fixed_values`` (n,): regress these instead of TD targets (demonstrations' returns).
        Returns the slots written; refresh their ``target_value`` before sampling them.
        """
        n = len(rewards)
        if len(states) != n + 1:
            raise ValueError(f"episode: expected {n + 1} causal states for {n} rewards")
        if n == 0:
            return None
        raw = stack_raw(states)
        prep = prepare_raw(value_net, {f: v[:-1] for f, v in raw.items()})
        done = torch.zeros(n)
        done[-1] = 1.0 if terminal else 0.0
        idx = (self.pos + torch.arange(n)) % self.capacity
        for f in _RAW:
            self.nxt[f][idx] = raw[f][1:]
        for f in _PREP:
            self.cur[f][idx] = prep[f]
        if self.order is not None:
            self.order[idx] = sort_orders(value_net, {f: v[:-1] for f, v in raw.items()})
        self.reward[idx] = torch.as_tensor(rewards, dtype=torch.float32)
        self.done[idx] = done
        self.steps_left[idx] = torch.arange(n, 0, -1)
        if fixed_values is None:
            self.fixed[idx] = 0.0
            self.fixed_value[idx] = 0.0
        else:
            self.fixed[idx] = 1.0
            self.fixed_value[idx] = torch.as_tensor(np.asarray(fixed_values), dtype=torch.float32)
        self.pos = int((self.pos + n) % self.capacity)
        self.size = min(self.size + n, self.capacity)
        return idx

    @torch.no_grad()
    def refresh_targets(
        self, value_fn: Callable, idx: torch.Tensor | None = None, chunk: int = 1024
    ) -> None:
        """Recompute :attr:`target_value` at ``idx`` (default: all stored) with ``value_fn``.

        ``value_fn(states, actions) -> [b]`` is the target network. Refreshing all of them (a
        target update) reads C_{t+1} of a transition that is not its episode's last from the
        next slot's prepared C_t, which holds the same state already prepared, so only the
        encoder and the MLP run (:meth:`refresh_all_targets`).
        """
        if idx is None:
            self.refresh_all_targets(value_fn, chunk)
            return
        self._refresh_raw(value_fn, idx, chunk)

    def _refresh_raw(self, value_fn: Callable, idx: torch.Tensor, chunk: int) -> None:
        for s in range(0, idx.numel(), chunk):
            part = idx[s : s + chunk]
            raw = {f: self.nxt[f][part] for f in _RAW}
            self.target_value[part] = value_fn(*raw_value_input(raw))

    @torch.no_grad()
    def refresh_all_targets(self, value_net, chunk: int = 1024) -> None:
        """:meth:`refresh_targets` of every stored transition whose target is not fixed,
        ``value_net`` a :class:`~cdplan.train.value.ValueNetwork` (it needs ``encoder`` and
        ``head_value``).

        An episode is stored in consecutive slots (mod ``capacity``) and the ring overwrites a
        slot only after every earlier one, so for a transition with ``steps_left > 1`` slot
        t + 1 holds C_{t+1} as its own prepared C_t (prepared from the same raw state, and
        preparation is weight-free and per row). Those targets are V(prepared C_t of slot t + 1)
        (:meth:`_slot_values`); each episode's last transition (a terminal or a stored timeout)
        still goes through the raw path. Transitions with a ``fixed`` target (demonstrations
        regressed on their returns) are skipped: nothing reads their cached value, and their
        episodes never share slots with one that is not fixed. The values are the raw path's
        up to float32 rounding from the encoder's batching (tests/train/test_train_replay.py).
        """
        n = self.size
        if n == 0:
            return
        live = self.fixed[:n] < 0.5
        inner = self.steps_left[:n] > 1
        v_cur = self._slot_values(value_net, torch.nonzero(live).squeeze(1), inner, chunk)
        refresh = torch.nonzero(live & inner).squeeze(1)
        self.target_value[refresh] = v_cur[(refresh + 1) % self.capacity]
        self._refresh_raw(value_net, torch.nonzero(live & ~inner).squeeze(1), chunk)

    def _slot_values(
        self, value_net, slots: torch.Tensor, inner: torch.Tensor, chunk: int
    ) -> torch.Tensor:
        """V of the prepared C_t of ``slots`` (increasing slot indices), each distinct state lag
        encoded once; returned per slot [size] (0 at slots not asked for).

        State lag k >= 1 of slot s is S_{t-k}, which is state lag k - 1 of slot s - 1 when
        that slot is the tick before in the same episode (its transition is ``inner``): the
        same raw state, prepared alike (the trainer's causal states are built so,
        :mod:`cdplan.train.causal`). Where slot s - 1 is among ``slots`` and the two prepared
        lags are equal, checked element by element, the encoding is reused instead of run
        through the encoder again (the causal state's S_t is encoded once, not twice);
        anything else is encoded. Equal to ``evaluate`` slot by slot up to the float32
        rounding of the encoder's batching.
        """
        n, m = self.size, slots.numel()
        lags = list(value_net.spec.state_lags)
        rpart, x, act = (self.cur[f] for f in _PREP)
        at = torch.full((n,), -1, dtype=torch.int64)  # slot -> its row among ``slots``
        at[slots] = torch.arange(m)
        prev = (slots - 1) % self.capacity
        src_row = torch.full((m,), -1, dtype=torch.int64)  # row of slot s - 1, if chained
        known = prev < n
        chained = torch.zeros(m, dtype=torch.bool)
        chained[known] = inner[prev[known]]
        src_row[chained] = at[prev[chained]]
        encs: list[torch.Tensor] = []
        for i, k in enumerate(lags):
            reuse = torch.zeros(m, dtype=torch.bool)
            if k - 1 in lags:
                j = lags.index(k - 1)
                for c in range(0, m, chunk):
                    rows = slice(c, min(m, c + chunk))
                    s, p = slots[rows], prev[rows]
                    same = (x[s, i] == x[p, j]).flatten(1).all(1)
                    same &= (rpart[s, i] == rpart[p, j]).all(1)
                    reuse[rows] = (src_row[rows] >= 0) & same
            enc = torch.empty(m, int(value_net.encoder.out_dim))
            if bool(reuse.any()):
                enc[reuse] = encs[lags.index(k - 1)][src_row[reuse]]
            todo = torch.nonzero(~reuse).squeeze(1)
            for c in range(0, todo.numel(), chunk):
                rows_t = todo[c : c + chunk]
                enc[rows_t] = value_net.encoder.encode(x[slots[rows_t], i])
            encs.append(enc)
        v = torch.zeros(n)
        for c in range(0, m, chunk):
            rows = slice(c, min(m, c + chunk))
            s = slots[rows]
            blocks = [(rpart[s, i], encs[i][rows]) for i in range(len(lags))]
            v[s] = value_net.head_value(blocks, [act[s, j] for j in range(act.shape[1])])
        return v

    def sample(self, batch_size: int, generator: torch.Generator) -> dict[str, torch.Tensor]:
        """A uniform batch (with replacement): prepared ``rpart``/``x``/``act`` of C_t,
        ``reward``, ``done``, ``target_value``, ``fixed``/``fixed_value`` and the slots
        ``index`` (for :meth:`n_step_targets`); with ``track_order`` also ``order``."""
        if self.size == 0:
            raise ValueError("replay memory: cannot sample from an empty memory")
        idx = torch.randint(0, self.size, (batch_size,), generator=generator)
        out = {f: self.cur[f].index_select(0, idx) for f in _PREP}
        out["reward"] = self.reward.index_select(0, idx)
        out["done"] = self.done.index_select(0, idx)
        out["target_value"] = self.target_value.index_select(0, idx)
        out["fixed"] = self.fixed.index_select(0, idx)
        out["fixed_value"] = self.fixed_value.index_select(0, idx)
        out["index"] = idx
        if self.order is not None:
            out["order"] = self.order.index_select(0, idx)
        return out

    def n_step_targets(self, idx: torch.Tensor, n: int, discount: torch.Tensor) -> torch.Tensor:
        """n-step TD targets of the transitions in slots ``idx`` [b].

        ``y_t = sum_{k<m} g^k r_{t+k} + g^m (1 - done_{t+m-1}) V_target(C_{t+m})`` with
        ``m = min(n, steps_left_t)``: cut at the episode's end, bootstrapped there only when
        the episode was truncated (a stored timeout), not after a terminal step.
        ``discount`` [b]: g = gamma^(dt v_pref) of each row. Uses the cached ``target_value``
        of slot t + m - 1 (= V_target(C_{t+m})), so it is exact under the current target net.
        """
        if n < 1:
            raise ValueError(f"n_step: expected >= 1, got {n}")
        m = torch.clamp(self.steps_left.index_select(0, idx), max=n)
        y = torch.zeros(idx.shape, dtype=self.reward.dtype)
        weight = torch.ones_like(discount)
        for k in range(n):
            r_k = self.reward.index_select(0, (idx + k) % self.capacity)
            y = y + torch.where(m > k, weight * r_k, 0.0)
            weight = weight * discount
        last = (idx + m - 1) % self.capacity
        boot = (1.0 - self.done.index_select(0, last)) * self.target_value.index_select(0, last)
        return y + discount**m * boot

    def state_dict(self) -> dict[str, torch.Tensor]:
        """The filled part only (plain tensors), for checkpoints."""
        n = self.size
        d = {f"nxt_{f}": self.nxt[f][:n].clone() for f in _RAW}
        d.update({f"cur_{f}": self.cur[f][:n].clone() for f in _PREP})
        d["reward"] = self.reward[:n].clone()
        d["done"] = self.done[:n].clone()
        d["target_value"] = self.target_value[:n].clone()
        d["fixed"] = self.fixed[:n].clone()
        d["fixed_value"] = self.fixed_value[:n].clone()
        d["steps_left"] = self.steps_left[:n].clone()
        d["pos_size"] = torch.tensor([self.pos, self.size], dtype=torch.int64)
        if self.order is not None:
            d["order"] = self.order[:n].clone()
        return d

    def load_state_dict(self, d: dict[str, torch.Tensor]) -> None:
        """Refill the memory from :meth:`state_dict`'s tensors; more rows than ``capacity`` raise
        ``ValueError``.
        """
        pos, size = (int(x) for x in d["pos_size"])
        if size > self.capacity:
            raise ValueError(f"replay memory: checkpoint holds {size} > capacity {self.capacity}")
        for f in _RAW:
            self.nxt[f][:size] = d[f"nxt_{f}"]
        for f in _PREP:
            self.cur[f][:size] = d[f"cur_{f}"]
        self.reward[:size] = d["reward"]
        self.done[:size] = d["done"]
        self.target_value[:size] = d["target_value"]
        self.fixed[:size] = d["fixed"]
        self.fixed_value[:size] = d["fixed_value"]
        # checkpoints from before n-step targets lack it: one-step only (n_step = 1 ignores it)
        self.steps_left[:size] = d.get("steps_left", torch.ones(size, dtype=torch.int64))
        if self.order is not None:
            if "order" not in d:
                raise ValueError("replay memory: checkpoint holds no obstacle orders (OREA)")
            self.order[:size] = d["order"]
        self.pos, self.size = pos, size
