"""The decision module: observation (+ history) -> q [B, 81], action, velocity.

This exact module is what the exporter traces into the single ONNX graph (docs/runtime.md, Graph
interface), so everything a deployed robot needs happens in :meth:`DecisionModule.forward`: pad row
(n = 0 legal), action velocities scaled by each row's ``v_pref``, constant-velocity propagation, the
look-ahead reward, the causal states of the predicted next tick, V, q and the argmax.

**Where the lags come from** (lags are relative to the valued tick, see
:mod:`cdplan.runtime._spec`). A candidate ``a`` at tick t is scored with
``q(a) = R(S_t, a) + gamma^(dt * v_pref) * V(C_{t+1|a})``; inside ``C_{t+1|a}``:

* state lag 0 = S_{t+1|a}: robot at p + a*dt with velocity a, obstacles p + v*dt ([B, 81]),
* state lag 1 = S_t, the current observation: encoded once per row ([B, 1], broadcast),
* state lag k >= 2 = S_{t+1-k} = history input ``*_lag{k-1}``,
* action lag 1 = a itself, action lag m >= 2 = v_{t+1-m} = history input ``action_lag{m-1}``.

The trainer values real ticks with the same :class:`~cdplan.train.value.ValueNetwork`, its
lags taken from :class:`cdplan.runtime.HistoryBuffer` (see :mod:`cdplan.train.causal`).
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

import torch
import torch.nn.functional as F
from torch import nn

from cdplan.runtime import (
    DEFAULT_REWARD,
    NEAREST_POINT,
    OUTPUT_NAMES,
    ROBOT_V_PREF,
    RewardConstants,
    WallRows,
    discount,
    graph_input_names,
    state_spec,
    unit_action_set,
)

from .features import append_pad_row, goal_distance, lookahead_reward, propagate
from .value import ValueNetwork, rotate_actions

if TYPE_CHECKING:
    from .predictor import ObstaclePredictor

#: ``robot[:, V_PREF]`` keeps the column axis ([B, 1]) for broadcasting.
V_PREF = slice(ROBOT_V_PREF, ROBOT_V_PREF + 1)


class DecisionModule(nn.Module):
    """One-step look-ahead planner around a trainable :class:`ValueNetwork`.

    Keyword-only: ``backbone`` (``lstm-rl`` | ``sarl`` | ``crit-lstm``), ``state`` (a variant
    name of :func:`cdplan.runtime.state_spec`), ``dt`` (s, the control period), ``gamma``
    (discount per second of travel at v_pref; q uses ``gamma ** (dt * v_pref)``), ``reward``
    (the look-ahead's :class:`cdplan.runtime.RewardConstants`, default the paper's; recorded in
    the exported model spec).
    """

    # buffers registered in __init__ (declared here: nn.Module's attribute lookup is untyped)
    unit_actions: torch.Tensor
    stack_is_candidate: torch.Tensor

    def __init__(
        self,
        *,
        backbone: str,
        state: str,
        dt: float = 0.25,
        gamma: float = 0.9,
        reward: RewardConstants | dict | None = None,
        wall_rows: WallRows | dict | None = None,
    ):
        super().__init__()
        if not dt > 0:
            raise ValueError(f"dt: expected a positive time step (s), got {dt}")
        if not 0 < gamma <= 1:
            raise ValueError(f"gamma: expected 0 < gamma <= 1, got {gamma}")
        self.backbone = backbone
        self.state = state
        self.spec = state_spec(state)
        self.dt = float(dt)
        self.gamma = float(gamma)
        if reward is None:
            reward = DEFAULT_REWARD
        elif isinstance(reward, dict):
            reward = RewardConstants.from_dict(reward)
        elif not isinstance(reward, RewardConstants):
            raise ValueError(
                f"reward: expected a RewardConstants, a dict or None, got {type(reward).__name__}"
            )
        self.reward = reward
        if wall_rows is None:
            wall_rows = NEAREST_POINT
        elif isinstance(wall_rows, dict):
            wall_rows = WallRows(**wall_rows)
        elif not isinstance(wall_rows, WallRows):
            raise ValueError(
                f"wall_rows: expected a WallRows, a dict or None, got {type(wall_rows).__name__}"
            )
        #: How the module's inputs show walls (packing only: the graph sees obstacle rows).
        self.wall_rows = wall_rows
        self.value = ValueNetwork(backbone=backbone, spec=self.spec)
        #: Learned one-step obstacle model of the look-ahead (:mod:`cdplan.train.predictor`),
        #: or None for constant velocity; see :meth:`set_predictor`.
        self.predictor: ObstaclePredictor | None = None
        self.input_names = list(graph_input_names(self.spec))
        self.output_names = list(OUTPUT_NAMES)
        self.register_buffer(
            "unit_actions",
            torch.as_tensor(unit_action_set(), dtype=torch.float32),
            persistent=False,
        )
        # which entries of the stacked (S_{t+1|a} x 81, S_t) axis are candidates (see forward)
        n_act = self.unit_actions.shape[0]
        self.register_buffer(
            "stack_is_candidate", torch.arange(n_act + 1) < n_act, persistent=False
        )

    def config(self) -> dict:
        """Plain config that rebuilds this module (stored in checkpoints and ONNX metadata)."""
        return {
            "backbone": self.backbone,
            "state": self.state,
            "dt": self.dt,
            "gamma": self.gamma,
            "reward": self.reward.to_dict(),
            # only when not the default, so configs of earlier modules read as before
            **(
                {"wall_rows": dataclasses.asdict(self.wall_rows)}
                if self.wall_rows != NEAREST_POINT
                else {}
            ),
        }

    def set_predictor(self, predictor: ObstaclePredictor | None) -> None:
        """Propagate the look-ahead's obstacles with ``predictor`` (an
        :class:`~cdplan.train.predictor.ObstaclePredictor`: (S_{t-1}, S_t) -> next velocities)
        instead of constant velocity; None restores constant velocity. The state must carry
        S_{t-1} (observation lag 1: the graph input ``obstacles_lag1``). Not part of
        :meth:`config`: ``model.pt`` keeps a trained-with model's weights beside it
        (:func:`~cdplan.train.checkpoint.model_payload`) and an export records it in its
        provenance."""
        if predictor is not None and 1 not in self.spec.history_obs_lags:
            raise ValueError(
                f"predictor: state {self.state!r} has no observation lag 1 (S_{{t-1}}) to predict "
                "from; use a state with obstacles_lag1, e.g. 'v6'"
            )
        self.predictor = predictor

    def reapply_constraints(self) -> None:
        """Restore the encoder's frozen weights (the LSTM ``is_pad`` column); call after each
        optimizer step.
        """
        self.value.reapply_constraints()

    def action_velocities(self, robot: torch.Tensor) -> torch.Tensor:
        """The 81 world-frame action velocities of each row, [B, 81, 2], scaled by v_pref."""
        return self.unit_actions.unsqueeze(0) * robot[:, V_PREF].unsqueeze(-1)

    def _propagated(
        self,
        robot: torch.Tensor,
        obstacles: torch.Tensor,
        obstacle_mask: torch.Tensor,
        history: tuple[torch.Tensor, ...],
        next_obstacle_velocity: torch.Tensor | None = None,
    ) -> tuple[torch.Tensor, ...]:
        """Start of the decision (and of the tests' per-lag reference): check the history count,
        append the pad row, the 81 candidate velocities, constant-velocity propagation and
        R(S_t, a) (plus the progress term when ``reward.progress_kappa`` > 0).

        ``next_obstacle_velocity`` [B, N, 2] (training only, ``TrainConfig.oracle_lookahead``):
        the obstacles' true velocities over the next step, used instead of their current ones
        to propagate them (the exported graph never gets it: constant velocity, or the
        :attr:`predictor`'s velocities when one is set).
        Returns ``(obstacles, mask, velocities, robot_next, obstacles_next, reward)``.
        """
        spec = self.spec
        n_hist = 3 * len(spec.history_obs_lags) + len(spec.history_action_lags)
        if len(history) != n_hist:
            raise ValueError(
                f"history: state {self.state!r} expects {n_hist} history tensors "
                f"{self.input_names[3:]}, got {len(history)}"
            )
        if next_obstacle_velocity is None and self.predictor is not None:
            j = 3 * spec.history_obs_lags.index(1)  # robot, obstacles, mask of S_{t-1}
            next_obstacle_velocity = self.predictor(
                obstacles, obstacle_mask, history[j + 1], history[j + 2]
            )
        obst, mask = append_pad_row(robot, obstacles, obstacle_mask)
        vel = self.action_velocities(robot)
        moving = obst
        if next_obstacle_velocity is not None:
            if next_obstacle_velocity.shape != (*obstacles.shape[:-1], 2):
                raise ValueError(
                    "next_obstacle_velocity: expected shape "
                    f"{[*obstacles.shape[:-1], 2]}, got {list(next_obstacle_velocity.shape)}"
                )
            nxt = F.pad(next_obstacle_velocity, (0, 0, 0, 1))  # the pad row, as append_pad_row
            moving = torch.cat([obst[..., :2], nxt, obst[..., 4:]], dim=-1)
        robot_next, obst_next = propagate(robot, moving, vel, self.dt)
        reward = lookahead_reward(robot_next, obst_next, mask, self.dt, reward=self.reward)
        if self.reward.progress_kappa > 0:  # a Python branch: kappa 0 leaves the graph as it was
            d_now = goal_distance(robot).unsqueeze(1)  # [B, 1]
            g = discount(self.gamma, self.dt, robot[:, V_PREF])
            reward = reward + self.reward.progress(d_now, goal_distance(robot_next), g)
        return obst, mask, vel, robot_next, obst_next, reward

    def forward(
        self,
        robot: torch.Tensor,
        obstacles: torch.Tensor,
        obstacle_mask: torch.Tensor,
        *history: torch.Tensor,
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """``(q [B, 81] float32, action [B] int64, velocity [B, 2] float32)``; see the class."""
        return self.decide(robot, obstacles, obstacle_mask, *history)

    def decide(
        self,
        robot: torch.Tensor,
        obstacles: torch.Tensor,
        obstacle_mask: torch.Tensor,
        *history: torch.Tensor,
        next_obstacle_velocity: torch.Tensor | None = None,
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """:meth:`forward`, optionally with the training-time oracle look-ahead
        (``next_obstacle_velocity``, see :meth:`_propagated`). Kept out of ``forward``'s
        signature: the exporter traces ``forward``, so the graph never has that input."""
        spec = self.spec
        # The causal states C_{t+1|a} of the module docstring, built for a lean graph (tested
        # equal to a per-lag reference, tests/train/decision_reference.py): the
        # lags S_{t+1|a} (81 candidates) and S_t (1) are stacked on one axis and go through
        # ONE feature pass, ONE sort and ONE encoder call; the obstacles of the stack are
        # picked per entry by a constant selector (propagated for candidates, current for S_t).
        obst, mask, vel, robot_next, obst_next, reward = self._propagated(
            robot, obstacles, obstacle_mask, history, next_obstacle_velocity
        )
        shared = [k for k in spec.state_lags if k <= 1]
        robots = {0: robot_next, 1: robot.unsqueeze(1)}
        if shared == [0, 1]:
            pick = self.stack_is_candidate.view(-1, 1, 1)
            obst_s = torch.where(pick, obst_next, obst.unsqueeze(1))
            robot_s = torch.cat([robot_next, robots[1]], dim=1)
        elif shared:
            obst_s = obst_next if shared == [0] else obst.unsqueeze(1)
            robot_s = robots[shared[0]]
        blocks: dict[int, tuple[torch.Tensor, torch.Tensor]] = {}
        if shared:
            sizes = [int(vel.shape[1]) if k == 0 else 1 for k in shared]
            parts = self.value.encode_stacked(
                robot_s, obst_s, mask.unsqueeze(1), sizes, pad_row=True
            )
            blocks.update(zip(shared, parts, strict=True))
        i = 0
        first_robot = {}
        for k in spec.history_obs_lags:  # S_{t-k} = history input *_lag{k}: state lag k + 1
            r_k, o_k, m_k = history[i : i + 3]
            o_k, m_k = append_pad_row(r_k, o_k, m_k)
            (blocks[k + 1],) = self.value.encode_stacked(
                r_k.unsqueeze(1), o_k.unsqueeze(1), m_k.unsqueeze(1), [1], pad_row=True
            )
            first_robot[k + 1] = r_k.unsqueeze(1)
            i += 3
        past_act = {m: history[i + j].unsqueeze(1) for j, m in enumerate(spec.history_action_lags)}
        actions = [vel if m == 1 else past_act[m - 1] for m in spec.action_lags]
        k0 = spec.state_lags[0]
        rotated = rotate_actions(robots[k0] if k0 <= 1 else first_robot[k0], actions)
        v = self.value.head_value([blocks[k] for k in spec.state_lags], rotated)
        v_pref = robot[:, V_PREF]
        q = reward + discount(self.gamma, self.dt, v_pref) * v  # v: [B, 81] (or [B, 1], broadcast)
        action = torch.argmax(q, dim=1)
        # = vel[b, action[b]]: the same product, picked from the constant unit set (one Gather,
        # no batch-dependent gather/squeeze chain in the graph)
        velocity = self.unit_actions[action] * v_pref
        return q, action, velocity
