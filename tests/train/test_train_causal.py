"""Training-side causal states agree with the decision module's, tick by tick.

A recorded episode with constant-velocity obstacles and a robot that moves exactly by the
chosen action: then the decision module's predicted C_{t+1|a_t} must equal the trainer's real
C_{t+1} in every lag (lag 0 included), and V of both must be the same number.
"""

from __future__ import annotations

import re

import numpy as np
import pytest
import torch
from decision_reference import lookahead

from cdplan.runtime import (
    OBSTACLE_POS,
    ROBOT_GOAL,
    ROBOT_POS,
    Observation,
    pack_inputs,
    state_spec,
    unit_action_set,
)
from cdplan.train import DecisionModule
from cdplan.train.causal import causal_state, history_buffer

DT = 0.25
M = 4


def _episode(n_ticks: int = 7, seed: int = 0) -> tuple[list[Observation], list[int]]:
    """Observations S_0..S_T and the action indices a_0..a_{T-1} that produced them."""
    rng = np.random.default_rng(seed)
    acts = unit_action_set()
    pos = np.array([0.0, -4.0])
    vel = np.zeros(2)
    obst = np.array([[1.0, 1.0, -0.5, 0.2, 0.3], [-2.0, 0.5, 0.3, -0.1, 0.3]])
    seq, idx = [], []
    for t in range(n_ticks + 1):
        seq.append(
            Observation.create(robot_pos=pos, robot_vel=vel, goal=(0.0, 4.0), obstacles=obst.copy())
        )
        if t == n_ticks:
            break
        a = int(rng.integers(0, 81))
        idx.append(a)
        vel = acts[a].copy()
        pos = pos + vel * DT
        obst[:, 0:2] += obst[:, 2:4] * DT
    return seq, idx


@pytest.mark.parametrize("state", ["noncausal", "causal", "v1", "v3", "v5", "v6"])
def test_trainer_and_decision_causal_states_agree(state):
    torch.manual_seed(0)
    module = DecisionModule(backbone="lstm-rl", state=state, dt=DT).eval()
    spec = state_spec(state)
    seq, actions = _episode()
    train_buf = history_buffer(spec)  # the trainer's buffer (C_t of real ticks)
    decide_buf = history_buffer(spec)  # the runtime-side buffer (decision inputs)
    trainer_states = []
    decision_states = []
    for t, obs in enumerate(seq):
        trainer_states.append(causal_state(spec, obs, train_buf, M))
        if t == len(actions):
            break
        decide_buf.begin(obs)
        feed = pack_inputs(spec, [obs], histories=[decide_buf], rows=M)
        with torch.no_grad():
            states, acts, _, _, groups = lookahead(
                module, *(torch.from_numpy(x) for x in feed.values())
            )
            v_all = module.value(states, acts, groups).expand(1, 81)
        a = actions[t]
        picked = []
        for r, ob, m in states:  # the taken candidate's causal state C_{t+1|a_t}
            r = r[0, a] if r.shape[1] == 81 else r[0, 0]
            picked.append((r, ob[0, 0], m[0, 0]))
        picked_acts = [x[0, a] if x.shape[1] == 81 else x[0, 0] for x in acts]
        decision_states.append((picked, picked_acts, float(v_all[0, a]), obs.robot_pos))
        v = unit_action_set()[a]
        train_buf.push(obs, v)
        decide_buf.push(obs, v)
    for t, (picked, picked_acts, v_dec, origin) in enumerate(decision_states):
        real = trainer_states[t + 1]  # C_{t+1} as the trainer stores it (world frame)
        for i, (r, ob, m) in enumerate(picked):
            # the decision inputs are centred on the deciding tick's robot position
            r, ob = r.numpy().astype(np.float64), ob.numpy().astype(np.float64)
            r[ROBOT_POS] += origin
            r[ROBOT_GOAL] += origin
            ob[:, OBSTACLE_POS] += origin
            np.testing.assert_allclose(r, real.robot[i], atol=1e-5, err_msg=f"t={t} lag={i}")
            n = int(m.sum())
            assert n == int(real.mask[i].sum())
            np.testing.assert_allclose(ob[:n], real.obstacles[i, :n], atol=1e-5)
        for j, x in enumerate(picked_acts):
            np.testing.assert_allclose(x.numpy(), real.actions[j], atol=1e-6)
        states = [
            (
                torch.from_numpy(real.robot[i])[None],
                torch.from_numpy(real.obstacles[i])[None],
                torch.from_numpy(real.mask[i])[None],
            )
            for i in range(len(spec.state_lags))
        ]
        acts = [torch.from_numpy(real.actions[j])[None] for j in range(len(spec.action_lags))]
        with torch.no_grad():
            v_train = float(module.value(states, acts)[0])
        assert v_train == pytest.approx(v_dec, abs=1e-5)


def test_first_tick_rule_repeats_the_first_observation():
    spec = state_spec("v6")
    seq, _ = _episode(1)
    buf = history_buffer(spec)
    c0 = causal_state(spec, seq[0], buf, M)
    assert np.array_equal(c0.robot[0], c0.robot[1]) and np.array_equal(c0.robot[1], c0.robot[2])
    assert np.all(c0.actions == 0)


def test_too_many_obstacles_for_the_padding_is_an_error():
    obs = Observation.create(
        robot_pos=(0, 0), robot_vel=(0, 0), goal=(0, 4), obstacles=np.zeros((5, 5))
    )
    with pytest.raises(
        ValueError, match=re.escape("expected at most max_obstacles = 4 rows, got 5")
    ):
        causal_state(state_spec("causal"), obs, history_buffer(state_spec("causal")), 4)
