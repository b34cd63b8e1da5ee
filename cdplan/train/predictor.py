"""A learned one-step obstacle model for the look-ahead: (S_{t-1}, S_t) -> each obstacle's
velocity over the coming step (the causal question, part (c): docs/reproduction.md).

The decision module's look-ahead assumes constant velocity: obstacle i moves with its current
velocity v_i over the next step. :class:`ObstaclePredictor` replaces that guess with
``v_i + delta_i`` learned from ORCA crowds, from what a state with one observation lag holds:

* **its own last two velocities.** The lag-1 row of obstacle i is found by position, not by row
  order: the lag-1 row nearest to ``p_i - v_i dt`` (where i was one step ago, since an
  observed velocity is the velocity of the last move), accepted within ``match_radius_m``;
  otherwise, or at a first tick, v_{t-1} = v_t. So the model needs no stable obstacle ids and
  is unaffected by rows that come and go;
* **its ``neighbours`` nearest other obstacles** at t: their relative positions and velocities.

The model starts as constant velocity (its last layer is zero) and learns the correction.
Everything is expressed in the obstacle's heading frame (x along v_t), so the model is
rotation-equivariant, and obstacles at rest in both ticks (pillars, wall rows, standing
pedestrians) keep velocity 0. Shapes are dynamic and N = 0 is legal (pad rows), so the model
traces into the exported graph inside :class:`~cdplan.train.decision.DecisionModule` (its
``predictor``); only states with an observation lag 1 (``v6``, ``v1``-``v3``, ``v5``) carry
S_{t-1} in the graph.

:func:`crowd_transitions` draws training data from :class:`cdplan.sim.ObstacleCrowd` (the
obstacles do not see the robot, so no planner is needed) and :func:`fit_predictor` fits it.
Weights are stored as ``.npz`` (arrays plus a JSON config; no pickles): :func:`save_predictor`,
:func:`load_predictor`.
"""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from cdplan.runtime import OBSTACLE_POS, OBSTACLE_RADIUS, OBSTACLE_VEL

#: Speed (m/s) below which an obstacle counts as at rest (its heading frame is the world's).
_REST = 1e-3
#: Distance that marks a missing row in the nearest-row searches (m).
_FAR = 1e6


def _rotate(x: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
    """``x`` [..., 2] into the frame with x along the unit vector ``u`` [..., 2]."""
    x0, x1, u0, u1 = x[..., 0], x[..., 1], u[..., 0], u[..., 1]
    return torch.stack([x0 * u0 + x1 * u1, x1 * u0 - x0 * u1], dim=-1)


def _unrotate(x: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
    """The inverse of :func:`_rotate`."""
    x0, x1, u0, u1 = x[..., 0], x[..., 1], u[..., 0], u[..., 1]
    return torch.stack([x0 * u0 - x1 * u1, x0 * u1 + x1 * u0], dim=-1)


def _distances(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Pairwise distances [B, N, M] of points ``a`` [B, N, 2] and ``b`` [B, M, 2] (written out:
    the exporter has no ``cdist``)."""
    diff = a.unsqueeze(2) - b.unsqueeze(1)
    return torch.sqrt((diff * diff).sum(-1) + 1e-12)


def _row_index(mask: torch.Tensor) -> torch.Tensor:
    """0, 1, ... along the rows of ``mask`` [B, N] (a dynamic-shape ``arange``)."""
    return torch.cumsum(torch.ones_like(mask), dim=1) - 1.0


def _gather_rows(x: torch.Tensor, index: torch.Tensor) -> torch.Tensor:
    """``x`` [B, M, C] rows picked by ``index`` [B, N, K] -> [B, N, K, C]."""
    b, n, k = index.shape
    flat = index.reshape(b, n * k, 1).expand(b, n * k, x.shape[-1])
    return torch.gather(x, 1, flat).reshape(b, n, k, x.shape[-1])


class ObstaclePredictor(nn.Module):
    """Each obstacle's next velocity (m/s, the input's frame) from the obstacles at t and t-1.

    Keyword-only: ``neighbours`` (nearest other obstacles seen), ``hidden`` (MLP width), ``dt``
    (s, the control period: matching of the lag-1 rows), ``match_radius_m`` (m).
    :meth:`forward`: ``obstacles`` [B, N, 5], ``mask`` [B, N], ``obstacles_prev`` [B, M, 5],
    ``mask_prev`` [B, M] (the graph's rows and masks) -> [B, N, 2].
    """

    def __init__(
        self,
        *,
        neighbours: int = 4,
        hidden: int = 64,
        dt: float = 0.25,
        match_radius_m: float = 0.5,
    ) -> None:
        super().__init__()
        if neighbours < 1 or hidden < 1:
            raise ValueError(f"neighbours, hidden: expected >= 1, got {neighbours}, {hidden}")
        if not dt > 0 or not match_radius_m > 0:
            raise ValueError(f"dt, match_radius_m: expected > 0, got {dt}, {match_radius_m}")
        self.neighbours = int(neighbours)
        self.hidden = int(hidden)
        self.dt = float(dt)
        self.match_radius_m = float(match_radius_m)
        first, middle, last = (
            nn.Linear(self.feature_dim, hidden),
            nn.Linear(hidden, hidden),
            nn.Linear(hidden, 2),
        )
        # start as constant velocity (delta 0): fitting learns the correction to it
        nn.init.zeros_(last.weight)
        nn.init.zeros_(last.bias)
        self.net = nn.Sequential(first, nn.ReLU(), middle, nn.ReLU(), last)

    @property
    def feature_dim(self) -> int:
        """Own speed, own v_{t-1} (2), own radius; per neighbour relative position (2),
        relative velocity (2), radius sum and a presence flag."""
        return 4 + 6 * self.neighbours

    def config(self) -> dict[str, Any]:
        """Plain config that rebuilds this model."""
        return {
            "neighbours": self.neighbours,
            "hidden": self.hidden,
            "dt": self.dt,
            "match_radius_m": self.match_radius_m,
        }

    def features(
        self,
        obstacles: torch.Tensor,
        mask: torch.Tensor,
        obstacles_prev: torch.Tensor,
        mask_prev: torch.Tensor,
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """``(features [B, N, F], heading u [B, N, 2], at rest [B, N] bool)``."""
        p = obstacles[..., OBSTACLE_POS]
        v = obstacles[..., OBSTACLE_VEL]
        r = obstacles[..., OBSTACLE_RADIUS]
        speed = torch.sqrt((v * v).sum(-1) + 1e-12)
        moving = speed > _REST
        ux = torch.where(moving, v[..., 0] / speed, torch.ones_like(speed))
        uy = torch.where(moving, v[..., 1] / speed, torch.zeros_like(speed))
        u = torch.stack([ux, uy], dim=-1)
        # v_{t-1}: the lag-1 row nearest to where each obstacle was one step ago
        prev, pmask = F.pad(obstacles_prev, (0, 0, 0, 1)), F.pad(mask_prev, (0, 1))
        back = p - v * self.dt
        d_prev = _distances(back, prev[..., OBSTACLE_POS]) + (1.0 - pmask).unsqueeze(1) * _FAR
        d_min, j = torch.min(d_prev, dim=-1)
        v_prev = _gather_rows(prev[..., OBSTACLE_VEL], j.unsqueeze(-1)).squeeze(2)
        v_prev = torch.where((d_min < self.match_radius_m).unsqueeze(-1), v_prev, v)
        at_rest = ~moving & ((v_prev * v_prev).sum(-1) < _REST * _REST)
        # neighbours: the K nearest other real rows (K missing rows appended, so N < K is fine)
        k = self.neighbours
        pos_k, vel_k = F.pad(p, (0, 0, 0, k)), F.pad(v, (0, 0, 0, k))
        rad_k, mask_k = F.pad(r, (0, k)), F.pad(mask, (0, k))
        self_hit = _row_index(mask).unsqueeze(-1) == _row_index(mask_k).unsqueeze(1)
        d = _distances(p, pos_k) + (self_hit.to(p.dtype) + (1.0 - mask_k).unsqueeze(1)) * _FAR
        d_k, idx = torch.topk(d, k, dim=-1, largest=False)
        present = (d_k < _FAR / 2).to(p.dtype).unsqueeze(-1)
        rel_p = (_gather_rows(pos_k, idx) - p.unsqueeze(2)) * present
        rel_v = (_gather_rows(vel_k, idx) - v.unsqueeze(2)) * present
        r_sum = (_gather_rows(rad_k.unsqueeze(-1), idx) + r.unsqueeze(-1).unsqueeze(-1)) * present
        uk = u.unsqueeze(2)
        per_nb = torch.cat([_rotate(rel_p, uk), _rotate(rel_v, uk), r_sum, present], dim=-1)
        own = torch.cat([speed.unsqueeze(-1), _rotate(v_prev, u), r.unsqueeze(-1)], dim=-1)
        # explicit sizes, not flatten's -1: ONNX cannot infer -1 when N = 0
        flat = per_nb.reshape(per_nb.shape[0], per_nb.shape[1], 6 * k)
        feats = torch.cat([own, flat], dim=-1)
        return feats, u, at_rest

    def forward(
        self,
        obstacles: torch.Tensor,
        mask: torch.Tensor,
        obstacles_prev: torch.Tensor,
        mask_prev: torch.Tensor,
    ) -> torch.Tensor:
        """Next velocities [B, N, 2]: v_t plus the learned correction (0 for rows at rest and
        padding rows)."""
        feats, u, at_rest = self.features(obstacles, mask, obstacles_prev, mask_prev)
        delta = _unrotate(self.net(feats), u)
        keep = (at_rest | (mask < 0.5)).unsqueeze(-1)
        return obstacles[..., OBSTACLE_VEL] + torch.where(keep, torch.zeros_like(delta), delta)


# -- data and fitting -----------------------------------------------------------------------------


def crowd_transitions(
    cases: Sequence[Any], *, steps: int = 60, time_step: float = 0.25, rows: int | None = None
) -> dict[str, np.ndarray]:
    """Ticks of the cases' ORCA crowds as predictor samples: ``obstacles`` / ``obstacles_prev``
    [S, rows, 5] (world frame; at tick 0 the previous tick is tick 0 itself, as
    :class:`cdplan.runtime.HistoryBuffer` repeats a first observation), ``mask`` [S, rows] and
    ``target`` [S, rows, 2], the velocity of each obstacle's next move. ``steps`` ticks per
    case; ``rows``: padding (default: the largest obstacle count)."""
    from cdplan.sim import ObstacleCrowd

    width = rows if rows is not None else max((c.n_obstacles for c in cases), default=0)
    cur, prev, mask, target = [], [], [], []
    for case in cases:
        crowd = ObstacleCrowd.from_case(case, time_step=time_step)
        n = crowd.n
        if n == 0:
            continue
        row = np.zeros((width, 5))
        row[:n, 4] = crowd.radii
        last = None
        for _ in range(steps):
            now = row.copy()
            now[:n, 0:2] = crowd.positions
            now[:n, 2:4] = crowd.velocities
            crowd.step(case.robot_start, np.zeros(2))
            nxt = np.zeros((width, 2))
            nxt[:n] = crowd.velocities
            m = np.zeros(width)
            m[:n] = 1.0
            cur.append(now)
            prev.append(now if last is None else last)
            mask.append(m)
            target.append(nxt)
            last = now
    stack = {
        "obstacles": cur,
        "obstacles_prev": prev,
        "mask": mask,
        "target": target,
    }
    return {k: np.asarray(v, dtype=np.float32) for k, v in stack.items()}


def prediction_errors(model: ObstaclePredictor, data: dict[str, np.ndarray]) -> dict[str, float]:
    """Mean squared error of the next velocity ((m/s)^2 per real obstacle row, both axes
    summed) of ``model``, of constant velocity and of linear extrapolation ``2 v_t - v_{t-1}``
    (which reads v_{t-1} from the aligned rows of ``data``; the model matches rows itself)."""
    t = {k: torch.from_numpy(v) for k, v in data.items()}
    m = t["mask"]
    with torch.no_grad():
        pred = model(t["obstacles"], m, t["obstacles_prev"], t["mask"])
    v, v_prev = t["obstacles"][..., 2:4], t["obstacles_prev"][..., 2:4]
    out = {}
    for name, guess in (("learned", pred), ("constant_velocity", v), ("linear", 2 * v - v_prev)):
        err = ((guess - t["target"]) ** 2).sum(-1)
        out[name] = float((err * m).sum() / m.sum().clamp(min=1.0))
    return out


def fit_predictor(
    data: dict[str, np.ndarray],
    *,
    epochs: int = 20,
    batch: int = 512,
    lr: float = 1e-3,
    seed: int = 0,
    model: ObstaclePredictor | None = None,
    log: Any = None,
) -> ObstaclePredictor:
    """Fit (Adam, masked MSE on the next velocity) ``model`` (default a new
    :class:`ObstaclePredictor`) to ``data`` from :func:`crowd_transitions`."""
    torch.manual_seed(seed)
    model = model if model is not None else ObstaclePredictor()
    t = {k: torch.from_numpy(v) for k, v in data.items()}
    n = t["mask"].shape[0]
    if n == 0:
        raise ValueError("data: expected at least one sample, got none")
    opt = torch.optim.Adam(model.parameters(), lr=lr)
    gen = torch.Generator().manual_seed(seed)
    for epoch in range(epochs):
        order = torch.randperm(n, generator=gen)
        total = 0.0
        for s in range(0, n, batch):
            i = order[s : s + batch]
            m = t["mask"][i]
            pred = model(t["obstacles"][i], m, t["obstacles_prev"][i], m)
            err = ((pred - t["target"][i]) ** 2).sum(-1)
            loss = (err * m).sum() / m.sum().clamp(min=1.0)
            opt.zero_grad()
            loss.backward()
            opt.step()
            total += float(loss.detach()) * len(i)
        if log is not None:
            log(f"epoch {epoch + 1}/{epochs}: train mse {total / n:.5f}")
    model.eval()
    return model


def save_predictor(model: ObstaclePredictor, path: str | os.PathLike[str]) -> None:
    """Write ``model`` to ``path`` (.npz: its weights and ``config`` as JSON), atomically."""
    import io

    from cdplan.files import atomic_write

    arrays = {k: v.detach().numpy() for k, v in model.state_dict().items()}
    buf = io.BytesIO()
    np.savez(buf, __config__=np.array(json.dumps(model.config())), **arrays)
    atomic_write(path, buf.getvalue())


def load_predictor(path: str | os.PathLike[str]) -> ObstaclePredictor:
    """The model :func:`save_predictor` wrote to ``path`` (eval mode)."""
    if not os.path.isfile(path):
        raise ValueError(f"predictor: no such file {str(path)!r}")
    with np.load(path, allow_pickle=False) as z:
        if "__config__" not in z.files:
            raise ValueError(f"predictor: {str(path)!r} is not a saved ObstaclePredictor")
        model = ObstaclePredictor(**json.loads(str(z["__config__"])))
        state = {k: torch.from_numpy(z[k]) for k in z.files if k != "__config__"}
    model.load_state_dict(state)
    model.eval()
    return model
