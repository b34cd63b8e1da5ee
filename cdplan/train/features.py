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

#: Robot-part feature columns (CrowdNav ``rotate``), robot-centric frame, x toward the goal.
ROBOT_FEATURES = ("dg", "v_pref", "theta", "radius", "vx", "vy")
#: Per-obstacle feature columns appended to the robot part (13 features per row in all).
OBSTACLE_FEATURES = ("px", "py", "vx", "vy", "radius", "da", "radius_sum")
ROBOT_FEATURE_DIM = len(ROBOT_FEATURES)
ROW_FEATURE_DIM = ROBOT_FEATURE_DIM + len(OBSTACLE_FEATURES)  # 13

# Below this goal distance (m) the goal direction is undefined; the frame falls back to world x.
_GOAL_EPS = 1e-6


def goal_frame(robot: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """cos and sin (each [...]) of the angle from world x to the robot->goal direction.

    Computed as (dx, dy) / |d| rather than ``atan2`` (no ONNX op); |d| = 0 gives the world frame.
    """
    dx = robot[..., 4] - robot[..., 0]
    dy = robot[..., 5] - robot[..., 1]
    dg = torch.sqrt(dx * dx + dy * dy)
    ok = dg > _GOAL_EPS
    safe = torch.where(ok, dg, torch.ones_like(dg))
    cos = torch.where(ok, dx / safe, torch.ones_like(dg))
    sin = torch.where(ok, dy / safe, torch.zeros_like(dg))
    return cos, sin


def rotate_vectors(x: torch.Tensor, y: torch.Tensor, cos: torch.Tensor, sin: torch.Tensor):
    """World-frame vector components -> goal-frame components (CrowdNav's ``rotate`` formulas)."""
    return x * cos + y * sin, y * cos - x * sin


def robot_features(robot: torch.Tensor) -> torch.Tensor:
    """The robot part [dg, v_pref, theta = 0, radius, vx, vy] [..., 6] in its own goal frame."""
    cos, sin = goal_frame(robot)
    dx = robot[..., 4] - robot[..., 0]
    dy = robot[..., 5] - robot[..., 1]
    dg = torch.sqrt(dx * dx + dy * dy)
    vx, vy = rotate_vectors(robot[..., 2], robot[..., 3], cos, sin)
    theta = torch.zeros_like(dg)  # holonomic robot: CrowdNav sets theta = 0
    return torch.stack([dg, robot[..., 6], theta, robot[..., 7], vx, vy], dim=-1)


def joint_features(robot: torch.Tensor, obstacles: torch.Tensor, mask: torch.Tensor):
    """CrowdNav's joint-state rows: [..., N, 13] = robot part (6) + per-obstacle part (7).

    Obstacle part: position relative to the robot and velocity, both in the robot's goal
    frame, radius, centre distance ``da`` and ``radius_sum``. Padding rows (``mask`` 0) are all
    zeros so they carry no information. Returns ``(rows, robot_part)`` with robot_part [..., 6].
    """
    cos, sin = goal_frame(robot)
    rpart = robot_features(robot)
    c = cos.unsqueeze(-1)
    s = sin.unsqueeze(-1)
    rel_x = obstacles[..., 0] - robot[..., 0:1]
    rel_y = obstacles[..., 1] - robot[..., 1:2]
    px, py = rotate_vectors(rel_x, rel_y, c, s)
    vx, vy = rotate_vectors(obstacles[..., 2], obstacles[..., 3], c, s)
    radius = obstacles[..., 4].expand_as(px)
    da = torch.sqrt(rel_x * rel_x + rel_y * rel_y)
    rsum = robot[..., 7:8] + radius
    opart = torch.stack([px, py, vx, vy, radius, da, rsum], dim=-1)
    rexp = rpart.unsqueeze(-2).expand(*opart.shape[:-1], ROBOT_FEATURE_DIM)
    rows = torch.cat([rexp, opart], dim=-1) * mask.unsqueeze(-1)
    return rows, rpart


def propagate(
    robot: torch.Tensor, obstacles: torch.Tensor, velocities: torch.Tensor, dt: float
) -> tuple[torch.Tensor, torch.Tensor]:
    """Constant-velocity one-step prediction for each candidate velocity.

    ``robot`` [B, 8], ``obstacles`` [B, N, 5], ``velocities`` [B, A, 2] (world frame, m/s).
    Returns robot [B, A, 8] (position p + a*dt, velocity a) and obstacles [B, 1, N, 5]
    (p + v*dt; the same for every action, so left broadcastable instead of copied A times).
    """
    n_act = velocities.shape[1]
    r = robot.unsqueeze(1).expand(-1, n_act, -1)
    pos = r[..., 0:2] + velocities * dt
    robot_next = torch.cat([pos, velocities, r[..., 4:8]], dim=-1)
    obst_pos = obstacles[..., 0:2] + obstacles[..., 2:4] * dt
    obst_next = torch.cat([obst_pos, obstacles[..., 2:5]], dim=-1).unsqueeze(1)
    return robot_next, obst_next


def lookahead_reward(
    robot_next: torch.Tensor,
    obstacles_next: torch.Tensor,
    mask: torch.Tensor,
    dt: float,
    *,
    collision_penalty: float = -0.25,
    success_reward: float = 1.0,
    discomfort_dist: float = 0.2,
    discomfort_factor: float = 0.5,
) -> torch.Tensor:
    """R(S_t, a) exactly as CrowdNav's ``compute_reward`` on the propagated end points.

    ``robot_next`` [B, A, 8], ``obstacles_next`` [B, 1, N, 5], ``mask`` [B, N]. Surface
    distances d = |p_r - p_o| - r_r - r_o at the end of the step: any d < 0 -> collision
    penalty; else robot within its radius of the goal -> success reward; else d_min < 0.2 ->
    (d_min - 0.2) * 0.5 * dt; else 0. Padding rows never count. Returns [B, A].
    """
    dx = robot_next[..., 0:1] - obstacles_next[..., 0]
    dy = robot_next[..., 1:2] - obstacles_next[..., 1]
    dist = torch.sqrt(dx * dx + dy * dy) - robot_next[..., 7:8] - obstacles_next[..., 4]
    m = mask.unsqueeze(1) > 0.5
    big = torch.full_like(dist, 1e9)
    dist = torch.where(m, dist, big)
    dmin = dist.min(dim=-1).values  # N >= 1 guaranteed by the caller's pad row
    gdx = robot_next[..., 0] - robot_next[..., 4]
    gdy = robot_next[..., 1] - robot_next[..., 5]
    reached = torch.sqrt(gdx * gdx + gdy * gdy) < robot_next[..., 7]
    zero = torch.zeros_like(dmin)
    discomfort = torch.where(
        dmin < discomfort_dist, (dmin - discomfort_dist) * discomfort_factor * dt, zero
    )
    r = torch.where(reached, torch.full_like(dmin, success_reward), discomfort)
    return torch.where(dmin < 0, torch.full_like(dmin, collision_penalty), r)


def append_pad_row(robot: torch.Tensor, obstacles: torch.Tensor, mask: torch.Tensor):
    """Append one always-masked zero row so every obstacle axis has length >= 1 (n = 0 legal).

    ``robot`` [B, 8], ``obstacles`` [B, N, 5], ``mask`` [B, N]. The pad row is built from
    ``robot`` (never empty) rather than from ``obstacles``, which may have N = 0; this keeps the
    exported graph free of zero-size reductions. Padding rows change no result.
    """
    pad_o = (robot[:, :5] * 0.0).unsqueeze(1)
    pad_m = robot[:, :1] * 0.0
    return torch.cat([obstacles, pad_o], dim=1), torch.cat([mask, pad_m], dim=1)
