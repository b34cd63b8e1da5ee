"""Robot-centric joint-state features, constant-velocity propagation and the look-ahead reward.

The ONE implementation of these transforms: the trainer and the exported ONNX graph both run
this code (the exporter only traces it). All functions are batched over arbitrary leading dims,
use no Python loops over obstacles or actions and no data-dependent shapes.

Inputs use the contract layouts of :mod:`cdplan.runtime`: ``robot`` [..., 8] with columns
``px, py, vx, vy, gx, gy, v_pref, radius`` (world frame, m, m/s) and ``obstacles`` [..., N, 5]
with ``px, py, vx, vy, radius`` plus ``mask`` [..., N] (1 real, 0 padding).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

from cdplan.runtime import (
    DEFAULT_REWARD,
    OBSTACLE_POS,
    OBSTACLE_PX,
    OBSTACLE_PY,
    OBSTACLE_RADIUS,
    OBSTACLE_VX,
    OBSTACLE_VY,
    ROBOT_GOAL,
    ROBOT_POS,
    ROBOT_PX,
    ROBOT_PY,
    ROBOT_RADIUS,
    ROBOT_V_PREF,
    ROBOT_VX,
    RewardConstants,
)

#: Robot-part feature columns (CrowdNav ``rotate``), robot-centric frame, x toward the goal.
ROBOT_FEATURES = ("dg", "v_pref", "theta", "radius", "vx", "vy")
#: Per-obstacle feature columns appended to the robot part (13 features per row in all).
OBSTACLE_FEATURES = ("px", "py", "vx", "vy", "radius", "da", "radius_sum")
ROBOT_FEATURE_DIM = len(ROBOT_FEATURES)
#: Column of ``v_pref`` in the robot part (e.g. the replay memory's ``rpart``).
RPART_V_PREF = ROBOT_FEATURES.index("v_pref")
ROW_FEATURE_DIM = ROBOT_FEATURE_DIM + len(OBSTACLE_FEATURES)  # 13

# Below this goal distance (m) the goal direction is undefined; the frame falls back to world x.
_GOAL_EPS = 1e-6


# Goal-frame rotation as two elementwise products on 4-wide rows (two 2-vectors side by side,
# e.g. relative position and velocity): rot(v) = v * [c, c, c, c] + swap(v) * [s, -s, s, -s]
# with swap = (1, 0, 3, 2). Per component this is x*c + y*s and y*c - x*s, the same roundings
# as CrowdNav's ``rotate`` written column by column, in a handful of graph nodes.
_SWAP = [1, 0, 3, 2]
_SIGN = (1.0, -1.0, 1.0, -1.0)


def _frame(robot: torch.Tensor):
    """``(dg [...], c4 [..., 4], s4 [..., 4])``: goal distance and the rotation factors."""
    d = robot[..., ROBOT_GOAL] - robot[..., ROBOT_POS]
    dg = torch.sqrt((d * d).sum(dim=-1))
    ok = (dg > _GOAL_EPS).unsqueeze(-1)
    safe = torch.where(ok, dg.unsqueeze(-1), 1.0)
    cs = torch.where(ok, d / safe, d.new_tensor([1.0, 0.0]))
    c4 = cs[..., 0:1] * d.new_ones(4)
    s4 = cs[..., 1:2] * d.new_tensor(_SIGN)
    return dg, c4, s4


def _rotate4(v: torch.Tensor, c4: torch.Tensor, s4: torch.Tensor) -> torch.Tensor:
    """[..., 4] rows of two world-frame vectors -> goal frame (factors from ``_frame``)."""
    return v * c4 + v[..., _SWAP] * s4


def goal_frame(robot: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """The cos and sin (each [...]) of the angle from world x to the robot->goal direction.

    Computed as (dx, dy) / |d| rather than ``atan2`` (no ONNX op); |d| = 0 gives the world frame.
    """
    _, c4, s4 = _frame(robot)
    return c4[..., 0], s4[..., 0]


def rotate_vectors(x: torch.Tensor, y: torch.Tensor, cos: torch.Tensor, sin: torch.Tensor):
    """World-frame vector components -> goal-frame components (CrowdNav's ``rotate`` formulas)."""
    return x * cos + y * sin, y * cos - x * sin


def _robot_part(robot: torch.Tensor, dg: torch.Tensor, c4: torch.Tensor, s4: torch.Tensor):
    # [dg, v_pref, theta = 0, radius, vx, vy]: rotate (vx, vy, 0, 0) and pick its first two
    # components; theta = 0 (holonomic robot, as CrowdNav) comes from 0 * v_pref.
    v = _rotate4(
        robot[..., ROBOT_VX : ROBOT_VX + 4] * robot.new_tensor([1.0, 1.0, 0.0, 0.0]), c4, s4
    )
    vp = robot[..., ROBOT_V_PREF : ROBOT_V_PREF + 1]
    radius = robot[..., ROBOT_RADIUS : ROBOT_RADIUS + 1]
    return torch.cat([dg.unsqueeze(-1), vp, vp * 0.0, radius, v[..., 0:2]], dim=-1)


def robot_features(robot: torch.Tensor) -> torch.Tensor:
    """The robot part [dg, v_pref, theta = 0, radius, vx, vy] [..., 6] in its own goal frame."""
    dg, c4, s4 = _frame(robot)
    return _robot_part(robot, dg, c4, s4)


def joint_features(robot: torch.Tensor, obstacles: torch.Tensor, mask: torch.Tensor):
    """CrowdNav's joint-state rows: [..., N, 13] = robot part (6) + per-obstacle part (7).

    Obstacle part: position relative to the robot and velocity, both in the robot's goal
    frame, radius, centre distance ``da`` and ``radius_sum``. Padding rows (``mask`` 0) are all
    zeros so they carry no information. Returns ``(rows, robot_part)`` with robot_part [..., 6].
    Leading dims of ``robot`` [..., 8], ``obstacles`` [..., N, 5] and ``mask`` [..., N] only
    need to broadcast; rows get the broadcast shape.
    """
    dg, c4, s4 = _frame(robot)
    rpart = _robot_part(robot, dg, c4, s4)
    # Per-column [..., N] tensors: each robot quantity broadcasts along the contiguous obstacle
    # axis (onnxruntime's fast broadcast path; 4-wide rows broadcast in spans of 4, slow at
    # large N). Same formulas and roundings as CrowdNav's ``rotate``.
    c = c4[..., 0:1]
    s = s4[..., 0:1]
    rel_x = obstacles[..., OBSTACLE_PX] - robot[..., ROBOT_PX : ROBOT_PX + 1]
    rel_y = obstacles[..., OBSTACLE_PY] - robot[..., ROBOT_PY : ROBOT_PY + 1]
    px, py = rotate_vectors(rel_x, rel_y, c, s)
    vx, vy = rotate_vectors(obstacles[..., OBSTACLE_VX], obstacles[..., OBSTACLE_VY], c, s)
    da = torch.sqrt(rel_x * rel_x + rel_y * rel_y)
    radius = obstacles[..., OBSTACLE_RADIUS] + da * 0.0  # broadcast to the rows' shape (no Expand)
    rsum = robot[..., ROBOT_RADIUS : ROBOT_RADIUS + 1] + obstacles[..., OBSTACLE_RADIUS]
    m = mask.unsqueeze(-1)
    opart = torch.stack([px, py, vx, vy, radius, da, rsum], dim=-1)
    # the robot part is broadcast over the rows by the mask product (no Expand of shapes)
    rows = torch.cat([rpart.unsqueeze(-2) * (m + da.unsqueeze(-1) * 0.0), opart * m], dim=-1)
    return rows, rpart


def propagate(
    robot: torch.Tensor, obstacles: torch.Tensor, velocities: torch.Tensor, dt: float
) -> tuple[torch.Tensor, torch.Tensor]:
    """Constant-velocity one-step prediction for each candidate velocity.

    ``robot`` [B, 8], ``obstacles`` [B, N, 5], ``velocities`` [B, A, 2] (world frame, m/s).
    Returns robot [B, A, 8] (position p + a*dt, velocity a) and obstacles [B, 1, N, 5]
    (p + v*dt; the same for every action, so left broadcastable instead of copied A times).
    """
    r = robot.unsqueeze(1)
    pos = r[..., ROBOT_POS] + velocities * dt
    # goal, v_pref, radius broadcast over the actions (+ 0 * a: a broadcast, not an Expand)
    rest = r[..., ROBOT_GOAL.start :] + velocities[..., 0:1] * 0.0
    robot_next = torch.cat([pos, velocities, rest], dim=-1)
    # (px + vx*dt, py + vy*dt, vx + 0, vy + 0, radius + 0) in one product and sum
    step = obstacles[..., _PROPAGATE_COLS] * obstacles.new_tensor([dt, dt, 0.0, 0.0, 0.0])
    return robot_next, (obstacles + step).unsqueeze(1)


_PROPAGATE_COLS = [2, 3, 2, 3, 2]


def lookahead_reward(
    robot_next: torch.Tensor,
    obstacles_next: torch.Tensor,
    mask: torch.Tensor,
    dt: float,
    *,
    reward: RewardConstants = DEFAULT_REWARD,
) -> torch.Tensor:
    """R(S_t, a) exactly as CrowdNav's ``compute_reward`` on the propagated end points.

    ``robot_next`` [B, A, 8], ``obstacles_next`` [B, 1, N, 5], ``mask`` [B, N]. Surface
    distances d = |p_r - p_o| - r_r - r_o at the end of the step: any d < 0 -> collision
    penalty; else robot within its radius of the goal -> success reward; else d_min <
    discomfort_dist -> (d_min - discomfort_dist) * discomfort_factor * dt; else 0 (constants:
    ``reward``, :class:`cdplan.runtime.RewardConstants`). Padding rows never count. Returns
    [B, A].
    """
    diff = robot_next[..., ROBOT_POS].unsqueeze(-2) - obstacles_next[..., OBSTACLE_POS]
    radius = robot_next[..., ROBOT_RADIUS : ROBOT_RADIUS + 1]
    dist = torch.sqrt((diff * diff).sum(dim=-1)) - radius - obstacles_next[..., OBSTACLE_RADIUS]
    dist = torch.where(mask.unsqueeze(1) > 0.5, dist, 1e9)
    dmin = dist.min(dim=-1).values  # N >= 1 guaranteed by the caller's pad row
    g = robot_next[..., ROBOT_POS] - robot_next[..., ROBOT_GOAL]
    reached = torch.sqrt((g * g).sum(dim=-1)) < robot_next[..., ROBOT_RADIUS]
    near = reward.discomfort_dist
    discomfort = torch.where(dmin < near, (dmin - near) * reward.discomfort_factor * dt, 0.0)
    r = torch.where(reached, reward.success_reward, discomfort)
    return torch.where(dmin < 0, reward.collision_penalty, r)


def goal_distance(robot: torch.Tensor) -> torch.Tensor:
    """The robot's distance to its goal (m), ``robot`` [..., 8] -> [...]."""
    g = robot[..., ROBOT_POS] - robot[..., ROBOT_GOAL]
    return torch.sqrt((g * g).sum(dim=-1))


def append_pad_row(robot: torch.Tensor, obstacles: torch.Tensor, mask: torch.Tensor):
    """Append one always-masked zero row so every obstacle axis has length >= 1 (n = 0 legal).

    ``robot`` [B, 8], ``obstacles`` [B, N, 5], ``mask`` [B, N]. One constant ``Pad`` each in
    the exported graph (valid for N = 0 too); padding rows change no result.
    """
    return F.pad(obstacles, (0, 0, 0, 1)), F.pad(mask, (0, 1))
