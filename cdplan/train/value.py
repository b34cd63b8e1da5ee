"""The value network V of a causal state: the trainable part of the decision module.

**Causal state layout** (built by :meth:`ValueNetwork.forward`, the ONE function that turns a
list of joint-state lags and a list of action lags into V's input, used by training and by the
decision-time look-ahead alike). For each state lag k of the spec, in spec order: the robot
part [dg, v_pref, theta, radius, vx, vy] and the obstacle encoding of that lag, both in *that
lag's own* robot-centric goal frame (rotation invariant, and lets S_t be encoded once per
decision rather than once per candidate action); then for each action lag m: the world-frame
velocity rotated into the goal frame of the *first* state lag of the spec (the valued state for
every variant except V3, whose first lag is S_{t-1}).

Lags may carry different leading dims as long as they broadcast (e.g. [B, 81] for the
predicted state and [B, 1] for the current observation). The concatenation is never
materialised: V's first linear layer is applied per block (``W x = sum_k W_k x_k``) and the
partial products are broadcast-added, so a block shared by all 81 candidates costs one row.

V = ``evaluate(prepare(states, actions))``: :meth:`ValueNetwork.prepare` is the weight-free
transform (features, rotation, sorting, masking), :meth:`ValueNetwork.evaluate` the network.
"""

from __future__ import annotations

from typing import cast

import torch
import torch.nn.functional as F
from torch import nn

from cdplan.runtime import StateSpec

from .backbones import VALUE_DIMS, make_encoder, mlp, state_block_dim
from .features import ROW_FEATURE_DIM, goal_frame, joint_features, rotate_vectors

#: One joint-state lag: robot [..., 8], obstacles [..., N, 5], mask [..., N] (N >= 1).
StateLag = tuple[torch.Tensor, torch.Tensor, torch.Tensor]


def rotate_actions(robot: torch.Tensor, actions: list[torch.Tensor]) -> list[torch.Tensor]:
    """World-frame velocities [..., 2] -> the goal frame of ``robot`` [..., 8] (the first lag)."""
    if not actions:
        return []
    cos, sin = goal_frame(robot)
    out = []
    for a in actions:
        ax, ay = rotate_vectors(a[..., 0], a[..., 1], cos, sin)
        out.append(torch.stack([ax, ay], dim=-1))
    return out


class ValueNetwork(nn.Module):
    """V(C): shared obstacle encoder for every state lag + value MLP 150-100-100-1."""

    def __init__(self, *, backbone: str, spec: StateSpec) -> None:
        super().__init__()
        self.backbone = backbone
        self.spec = spec
        self.encoder = make_encoder(backbone)
        self.block_dim = state_block_dim(self.encoder)
        in_dim = self.block_dim * len(spec.state_lags) + 2 * len(spec.action_lags)
        self.head = mlp(in_dim, VALUE_DIMS)

    def reapply_constraints(self) -> None:
        """Restore frozen weights (the LSTM ``is_pad`` column); call after each optimizer step."""
        self.encoder.reapply_constraints()

    def prepare(
        self, states: list[StateLag], actions: list[torch.Tensor]
    ) -> tuple[list[tuple[torch.Tensor, torch.Tensor]], list[torch.Tensor]]:
        """The parameter-free half of V: ``([(robot_part, enc_input)], rotated_actions)``.

        Per state lag: its robot part [..., 6] and the encoder's prepared input [..., N, 14]
        (features in the lag's own goal frame, sorted and masked); per action lag: the velocity
        in the first state lag's goal frame [..., 2]. Depends on no weight, so the trainer
        stores it in the replay memory and an SGD step only runs :meth:`evaluate`.
        """
        if len(states) != len(self.spec.state_lags) or len(actions) != len(self.spec.action_lags):
            raise ValueError(
                f"causal state: expected {len(self.spec.state_lags)} state lags and "
                f"{len(self.spec.action_lags)} action lags, got {len(states)} and {len(actions)}"
            )
        prepared = []
        for robot, obstacles, mask in states:
            rows, rpart = joint_features(robot, obstacles, mask)
            n = rows.shape[-2]
            m = mask.expand_as(rows[..., 0])
            x = self.encoder.prepare(rows.reshape(-1, n, ROW_FEATURE_DIM), m.reshape(-1, n))
            prepared.append((rpart, x.reshape(*rows.shape[:-1], x.shape[-1])))
        return prepared, rotate_actions(states[0][0], actions)

    def evaluate(
        self,
        prepared: list[tuple[torch.Tensor, torch.Tensor]],
        rotated_actions: list[torch.Tensor],
        groups: list[list[int]] | None = None,
    ) -> torch.Tensor:
        """The trainable half of V on :meth:`prepare`'s output; returns [...] values.

        ``groups``: indices of lags whose obstacle axes have the same length, each group
        encoded in ONE encoder call (rows of all its lags concatenated along the batch axis;
        default: all lags, as in training where every lag is padded alike). The grouping is
        structural, never inferred from shapes, so a traced graph stays valid for any counts.
        """
        if groups is None:
            groups = [list(range(len(prepared)))]
        encs: dict[int, torch.Tensor] = {}  # lag index -> encoding; every lag is in a group
        for g in groups:
            flat = []
            for i in g:
                x = prepared[i][1]
                flat.append(x.reshape(-1, x.shape[-2], x.shape[-1]))
            if len(flat) == 1:
                parts = [self.encoder.encode(flat[0])]
            else:
                enc = self.encoder.encode(torch.cat(flat, dim=0))
                parts = list(torch.split(enc, [f.shape[0] for f in flat], dim=0))
            for i, e in zip(g, parts, strict=True):
                lead = prepared[i][0].shape[:-1]
                encs[i] = e.reshape(*lead, e.shape[-1])
        blocks = [(rpart, encs[i]) for i, (rpart, _) in enumerate(prepared)]
        return self.head_value(blocks, rotated_actions)

    def head_value(
        self,
        blocks: list[tuple[torch.Tensor, torch.Tensor]],
        rotated_actions: list[torch.Tensor],
    ) -> torch.Tensor:
        """The value MLP on per-lag ``(robot_part, encoding)`` blocks and rotated actions.

        V's first linear layer is applied per block (``W x = sum_k W_k x_k``, added in spec
        order to the bias), so blocks with broadcastable leading dims are never concatenated.
        """
        first = cast(nn.Linear, self.head[0])
        w = first.weight
        acc = first.bias
        col = 0
        for rpart, enc in blocks:
            block = torch.cat([rpart, enc], dim=-1)
            acc = acc + F.linear(block, w[:, col : col + self.block_dim])
            col += self.block_dim
        for a in rotated_actions:
            acc = acc + F.linear(a, w[:, col : col + 2])
            col += 2
        return self.head[1:](acc).squeeze(-1)

    def encode_stacked(
        self,
        robot: torch.Tensor,
        obstacles: torch.Tensor,
        mask: torch.Tensor,
        sizes: list[int],
        *,
        pad_row: bool = False,
    ) -> list[tuple[torch.Tensor, torch.Tensor]]:
        """Several state lags stacked on one axis, featurised and encoded in one pass.

        ``robot`` [B, S, 8], ``obstacles`` [B, S, N, 5] and ``mask`` [B, S, N] (each may be
        broadcast over S), S = sum(sizes): lag i owns the ``sizes[i]`` consecutive entries of
        axis 1. Returns one ``(robot_part [B, s_i, 6], encoding [B, s_i, H])`` per lag, equal
        to :meth:`prepare` + encoder per lag (the transforms are per row), with one feature
        pass, one sort and one encoder call for all of them (the decision graph's hot path).
        ``pad_row``: every sequence holds at least one padding row (see the encoder's
        ``prepare(drop_pad_row=...)``).
        """
        rows, rpart = joint_features(robot, obstacles, mask)
        n = rows.shape[-2]
        m = mask + rows[..., 0] * 0.0  # mask broadcast to the rows' shape (no Expand)
        x = self.encoder.prepare(
            rows.reshape(-1, n, ROW_FEATURE_DIM), m.reshape(-1, n), drop_pad_row=pad_row
        )
        enc = self.encoder.encode(x).reshape(rows.shape[0], -1, self.encoder.out_dim)
        return list(
            zip(torch.split(rpart, sizes, dim=1), torch.split(enc, sizes, dim=1), strict=True)
        )

    def forward(
        self,
        states: list[StateLag],
        actions: list[torch.Tensor],
        groups: list[list[int]] | None = None,
    ) -> torch.Tensor:
        """V of the causal states: ``states`` in ``spec.state_lags`` order, ``actions`` [..., 2]
        (world frame, m/s) in ``spec.action_lags`` order. Returns [...] (broadcast leading dims).
        """
        prepared, rotated = self.prepare(states, actions)
        return self.evaluate(prepared, rotated, groups)
