"""ReplayMemory: ring-buffer eviction order, sampling shapes and uniformity, errors, round trip."""

from __future__ import annotations

import re

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from cdplan.runtime import state_spec  # noqa: E402
from cdplan.train.causal import CausalArrays  # noqa: E402
from cdplan.train.replay import ReplayMemory  # noqa: E402
from cdplan.train.value import ValueNetwork  # noqa: E402

SPEC = state_spec("causal")  # 2 state lags, 1 action lag
M = 3  # max obstacles


@pytest.fixture(scope="module")
def value_net():
    return ValueNetwork(backbone="lstm-rl", spec=SPEC)


def memory(capacity: int) -> ReplayMemory:
    return ReplayMemory(
        capacity=capacity,
        n_state_lags=len(SPEC.state_lags),
        n_action_lags=len(SPEC.action_lags),
        max_obstacles=M,
    )


def states(first: int, n: int) -> list[CausalArrays]:
    """States labelled k = first .. first + n - 1 (robot entries but the radius, obstacle x)."""
    lags, acts = len(SPEC.state_lags), len(SPEC.action_lags)
    out = []
    for k in range(first, first + n):
        robot = np.full((lags, 8), k, np.float32)
        robot[:, 7] = 0.3  # radius
        obstacles = np.zeros((lags, M, 5), np.float32)
        obstacles[:, 0] = [k, 1.0, 0.0, 0.0, 0.3]
        mask = np.zeros((lags, M), np.float32)
        mask[:, 0] = 1.0
        out.append(CausalArrays(robot, obstacles, mask, np.full((acts, 2), 0.1 * k, np.float32)))
    return out


def push(mem: ReplayMemory, value_net, first: int, n: int) -> torch.Tensor:
    """An episode of n transitions C_k -> C_{k+1}, k = first..first+n-1, with reward r_k = k."""
    rewards = [float(k) for k in range(first, first + n)]
    return mem.push_episode(states(first, n + 1), rewards, False, value_net)


def test_oldest_transitions_are_overwritten_first(value_net):
    mem = memory(5)
    assert push(mem, value_net, 0, 3).tolist() == [0, 1, 2]
    assert (len(mem), mem.pos) == (3, 3)
    # 4 more: two fill the free slots, two overwrite the oldest (rewards 0 and 1).
    assert push(mem, value_net, 3, 4).tolist() == [3, 4, 0, 1]
    assert (len(mem), mem.pos) == (5, 2)
    assert mem.reward.tolist() == [5.0, 6.0, 2.0, 3.0, 4.0]
    # Each slot's next state is its own transition's C_{k+1}.
    assert mem.nxt["robot"][:, 0, 0].tolist() == [6.0, 7.0, 3.0, 4.0, 5.0]
    assert mem.done.tolist() == [0.0] * 5
    push(mem, value_net, 7, 1)
    assert mem.reward.tolist() == [5.0, 6.0, 7.0, 3.0, 4.0]
    assert (len(mem), mem.pos) == (5, 3)


def test_terminal_and_fixed_values_are_stored_per_transition(value_net):
    mem = memory(4)
    mem.push_episode(states(0, 3), [0.0, 1.0], True, value_net, fixed_values=np.array([7, 8]))
    assert mem.done[:2].tolist() == [0.0, 1.0]
    assert mem.fixed[:2].tolist() == [1.0, 1.0] and mem.fixed_value[:2].tolist() == [7.0, 8.0]
    push(mem, value_net, 10, 3)  # slots 2, 3 and, wrapping, 0: TD transitions now
    assert mem.fixed.tolist() == [0.0, 1.0, 0.0, 0.0]
    assert mem.fixed_value.tolist() == [0.0, 8.0, 0.0, 0.0]
    assert mem.done.tolist() == [0.0, 1.0, 0.0, 0.0]


def test_sample_shapes_and_only_filled_slots(value_net):
    mem = memory(10)
    push(mem, value_net, 0, 3)
    batch = mem.sample(64, torch.Generator().manual_seed(0))
    lags, acts = len(SPEC.state_lags), len(SPEC.action_lags)
    assert {k: tuple(v.shape) for k, v in batch.items()} == {
        "rpart": (64, lags, 6),
        "x": (64, lags, M, 14),
        "act": (64, acts, 2),
        "reward": (64,),
        "done": (64,),
        "target_value": (64,),
        "fixed": (64,),
        "fixed_value": (64,),
        "index": (64,),
    }
    assert set(batch["reward"].tolist()) <= {0.0, 1.0, 2.0}
    # An empty slot's reward is 0 too; its prepared state is all zeros, a stored one is not.
    assert batch["rpart"].abs().sum(dim=(1, 2)).gt(0).all()


def test_sampling_is_uniform_and_seeded(value_net):
    mem = memory(8)
    push(mem, value_net, 0, 4)
    batch = mem.sample(4000, torch.Generator().manual_seed(1))
    counts = np.bincount(batch["reward"].numpy().astype(int), minlength=4)
    # 1000 expected per slot, binomial sd ~27: +-120 is a 4.4 sd band.
    assert counts.sum() == 4000 and np.all(np.abs(counts - 1000) <= 120), counts
    again = mem.sample(4000, torch.Generator().manual_seed(1))
    assert torch.equal(batch["reward"], again["reward"])


def test_errors(value_net):
    with pytest.raises(ValueError, match=re.escape("replay capacity: expected >= 1, got 0")):
        memory(0)
    mem = memory(4)
    with pytest.raises(
        ValueError, match=re.escape("replay memory: cannot sample from an empty memory")
    ):
        mem.sample(1, torch.Generator().manual_seed(0))
    with pytest.raises(
        ValueError, match=re.escape("episode: expected 3 causal states for 2 rewards")
    ):
        mem.push_episode(states(0, 2), [0.0, 1.0], False, value_net)
    assert mem.push_episode(states(0, 1), [], False, value_net) is None and len(mem) == 0


def test_state_dict_round_trip_after_wrapping(value_net):
    mem = memory(5)
    push(mem, value_net, 0, 3)
    push(mem, value_net, 3, 4)
    back = memory(5)
    back.load_state_dict(mem.state_dict())
    assert (len(back), back.pos) == (len(mem), mem.pos)
    a = mem.sample(32, torch.Generator().manual_seed(2))
    b = back.sample(32, torch.Generator().manual_seed(2))
    assert all(torch.equal(a[k], b[k]) for k in a)
    with pytest.raises(
        ValueError, match=re.escape("replay memory: checkpoint holds 5 > capacity 4")
    ):
        memory(4).load_state_dict(mem.state_dict())


def random_episode(rng: np.random.Generator, n: int) -> list[CausalArrays]:
    """Random causal states (n + 1 of them), each with 0..M real obstacles."""
    lags, acts = len(SPEC.state_lags), len(SPEC.action_lags)
    out = []
    for _ in range(n + 1):
        robot = rng.uniform(-4, 4, (lags, 8)).astype(np.float32)
        robot[:, 6] = 1.0  # v_pref
        robot[:, 7] = 0.3  # radius
        obstacles = rng.uniform(-4, 4, (lags, M, 5)).astype(np.float32)
        obstacles[..., 4] = 0.3
        mask = (rng.uniform(size=(lags, M)) < 0.7).astype(np.float32)
        actions = rng.uniform(-1, 1, (acts, 2)).astype(np.float32)
        out.append(CausalArrays(robot, obstacles, mask, actions))
    return out


@pytest.mark.parametrize("backbone", ["lstm-rl", "sarl", "crit-lstm"])
def test_full_target_refresh_equals_the_raw_path_after_wrapping(backbone):
    # a target update reads C_{t+1} from slot t + 1's prepared C_t; each episode's last
    # transition from the raw next state: the same values as preparing every raw next state
    net = ValueNetwork(backbone=backbone, spec=SPEC)
    rng = np.random.default_rng(3)
    mem = memory(37)
    for n, terminal in [(9, True), (12, False), (7, True), (11, True), (8, False), (5, True)]:
        episode = random_episode(rng, n)
        mem.push_episode(episode, rng.uniform(-1, 1, n).tolist(), terminal, net)
    assert mem.pos != 0 and len(mem) == 37  # wrapped, an episode split over the ring's end
    mem.refresh_targets(net)  # all: the fast path
    fast = mem.target_value.clone()
    mem.target_value.zero_()
    mem.refresh_targets(net, torch.arange(len(mem)))  # explicit slots: the raw path
    # equal up to float32 batching in the encoder (different batch compositions)
    torch.testing.assert_close(fast, mem.target_value, rtol=0, atol=1e-7)


def chained_episode(rng: np.random.Generator, n: int, spec) -> list[CausalArrays]:
    """The n + 1 causal states of consecutive ticks, as the trainer stores them: state lag k of
    C_t is the tick t - k of one random sequence of raw states."""
    lags, acts = spec.state_lags, len(spec.action_lags)
    ticks = []
    for _ in range(n + 1 + max(lags)):
        robot = rng.uniform(-4, 4, 8).astype(np.float32)
        robot[6], robot[7] = 1.0, 0.3
        obstacles = rng.uniform(-4, 4, (M, 5)).astype(np.float32)
        obstacles[:, 4] = 0.3
        ticks.append((robot, obstacles, (rng.uniform(size=M) < 0.7).astype(np.float32)))
    out = []
    for t in range(max(lags), n + 1 + max(lags)):
        parts = [ticks[t - k] for k in lags]
        out.append(
            CausalArrays(
                np.stack([p[0] for p in parts]),
                np.stack([p[1] for p in parts]),
                np.stack([p[2] for p in parts]),
                rng.uniform(-1, 1, (acts, 2)).astype(np.float32),
            )
        )
    return out


@pytest.mark.parametrize(("backbone", "state"), [("lstm-rl", "causal"), ("sarl", "v6")])
def test_full_refresh_encodes_a_tick_once_and_equals_the_raw_path(backbone, state):
    # consecutive ticks share states: lag k of slot t + 1 is lag k - 1 of slot t, encoded once
    spec = state_spec(state)
    net = ValueNetwork(backbone=backbone, spec=spec)
    rng = np.random.default_rng(5)
    mem = ReplayMemory(
        capacity=41,
        n_state_lags=len(spec.state_lags),
        n_action_lags=len(spec.action_lags),
        max_obstacles=M,
    )
    for n, terminal in [(9, True), (12, False), (7, True), (11, True), (8, False), (5, True)]:
        mem.push_episode(
            chained_episode(rng, n, spec), rng.uniform(-1, 1, n).tolist(), terminal, net
        )
    assert mem.pos != 0 and len(mem) == 41
    rows = []
    encode = net.encoder.encode
    net.encoder.encode = lambda x: rows.append(x.shape[0]) or encode(x)
    mem.refresh_targets(net)
    net.encoder.encode = encode
    fast = mem.target_value.clone()
    # one encoding per slot for lag 0, then for each later lag only the slots that start an
    # episode in the ring (6 episodes, one of them cut by the wrap); then the raw path
    n_lags = len(spec.state_lags)
    assert rows[0] == 41 and all(r <= 6 for r in rows[1:n_lags]), rows
    mem.target_value.zero_()
    mem.refresh_targets(net, torch.arange(len(mem)))
    torch.testing.assert_close(fast, mem.target_value, rtol=0, atol=1e-6)
