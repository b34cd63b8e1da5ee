"""Test-only per-lag reference of the decision module's causal states C_{t+1|a}.

``DecisionModule.forward`` builds the states of its 81 candidates in a lean stacked form (one
feature pass, one sort, one encoder call); this is the same construction written lag by lag
(module docstring of ``cdplan.train.decision``), against which the tests check the fast path
and the trainer's real C_{t+1}.
"""

from __future__ import annotations

import torch

from cdplan.train import DecisionModule
from cdplan.train.features import append_pad_row


def lookahead(
    module: DecisionModule,
    robot: torch.Tensor,
    obstacles: torch.Tensor,
    obstacle_mask: torch.Tensor,
    *history: torch.Tensor,
):
    """Everything before V: ``(states, actions, velocities, reward, groups)``.

    ``states`` / ``actions`` are the causal states C_{t+1|a} of all 81 candidates in
    ``ValueNetwork.forward``'s layout (leading dims [B, 81] or broadcastable [B, 1]),
    ``velocities`` [B, 81, 2] the candidates (world frame, m/s), ``reward`` [B, 81] = R(S_t, a),
    ``groups`` the encoder-call grouping for ``ValueNetwork.forward``.
    """
    spec = module.spec
    obst, mask, vel, robot_next, obst_next, reward = module._propagated(
        robot, obstacles, obstacle_mask, history
    )
    past_obs: dict[int, tuple[torch.Tensor, torch.Tensor, torch.Tensor]] = {}
    i = 0
    for k in spec.history_obs_lags:
        r_k, o_k, m_k = history[i : i + 3]
        o_k, m_k = append_pad_row(r_k, o_k, m_k)
        past_obs[k] = (r_k.unsqueeze(1), o_k.unsqueeze(1), m_k.unsqueeze(1))
        i += 3
    past_act = {m: history[i + j].unsqueeze(1) for j, m in enumerate(spec.history_action_lags)}
    states = []
    for k in spec.state_lags:
        if k == 0:  # S_{t+1|a}: the predicted joint state, one per candidate
            states.append((robot_next, obst_next, mask.unsqueeze(1)))
        elif k == 1:  # S_t: the current observation, shared by all candidates
            states.append((robot.unsqueeze(1), obst.unsqueeze(1), mask.unsqueeze(1)))
        else:  # S_{t+1-k}: history input *_lag{k-1}
            states.append(past_obs[k - 1])
    # action lag 1 is the candidate itself; lag m >= 2 is v_{t+1-m} = action_lag{m-1}
    actions = [vel if m == 1 else past_act[m - 1] for m in spec.action_lags]
    # S_{t+1|a} and S_t share the obstacle axis (N + 1): one encoder call for both.
    shared = [i for i, k in enumerate(spec.state_lags) if k <= 1]
    groups = [shared] if shared else []
    groups += [[i] for i, k in enumerate(spec.state_lags) if k >= 2]
    return states, actions, vel, reward, groups
