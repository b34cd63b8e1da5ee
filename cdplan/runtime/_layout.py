"""The planner graph's input layout: names, column indices and the ONE input packer.

Everything that feeds a planner graph (or the torch decision module it is traced from) packs its
inputs here: :class:`cdplan.runtime.Planner`, the exporters' parity checks and the trainer's
rollouts all call :func:`pack_inputs`. numpy only.

**Names.** Inputs (:func:`graph_input_names`): ``robot`` [B, 8], ``obstacles`` [B, N, 5],
``obstacle_mask`` [B, N] (float32, 1 = real row); then per history observation lag k of the
state spec ``robot_lag{k}``, ``obstacles_lag{k}``, ``obstacle_mask_lag{k}``; then per history
action lag m ``action_lag{m}`` [B, 2]. Outputs (:data:`OUTPUT_NAMES`): ``q`` [B, 81] float32,
``action`` [B] int64, ``velocity`` [B, 2] float32 (m/s, world frame).

**Columns.** ``robot`` rows follow :data:`ROBOT_COLUMNS` (indices :data:`ROBOT_PX` ..
:data:`ROBOT_RADIUS`, slices :data:`ROBOT_POS`, :data:`ROBOT_VEL`, :data:`ROBOT_GOAL`),
``obstacles`` rows :data:`OBSTACLE_COLUMNS` (:data:`OBSTACLE_POS`, :data:`OBSTACLE_VEL`,
:data:`OBSTACLE_RADIUS`).

**Frame** (docs/runtime.md, "Outside the arena"): the packed inputs are *robot-centred*. For
each robot, the current tick's ``robot_pos`` is subtracted in float64 from every position of
its row (robot, goal, obstacles, and the same origin for the history lags' positions) before
the cast to float32; velocities, radii, ``v_pref`` and past actions are not changed. The graph
is translation invariant, so this changes no decision in exact arithmetic, and it keeps the
float32 graph exact far from the world origin (UTM-scale coordinates), where world-frame
float32 positions would be rounded to metres.

**Static geometry** (docs/runtime.md, "Walls and pillars"). Pillars are obstacle rows with zero
velocity and need nothing here. Each wall segment of ``Observation.walls`` becomes
``wall_rows.points`` (k, odd) extra obstacle rows after the observation's own rows, zero
velocity, radius ``wall_rows.radius`` (:class:`WallRows`, from the model spec's
``static_geometry``): the point of the segment nearest to that observation's robot and, for
k > 1, the points ``j * wall_rows.spacing`` m from it along the segment (j = +-1 .. +-(k-1)/2,
clipped to the segment's ends), wall by wall. k = 1 (:data:`NEAREST_POINT`, every graph before
spec format 4) is the nearest point alone. An observation with n obstacles and m walls
therefore fills n + k m rows. Without walls the rows are exactly the observation's, so every
graph (bundled ones included) takes walls unchanged.
"""

from __future__ import annotations

import math
from collections.abc import MutableMapping, Sequence
from dataclasses import dataclass

import numpy as np

from ._history import HistoryBuffer
from ._observation import OBSTACLE_DIM, ROBOT_DIM, Observation
from ._spec import StateSpec

#: Column indices of a ``robot`` row (:data:`ROBOT_COLUMNS`).
ROBOT_PX, ROBOT_PY, ROBOT_VX, ROBOT_VY, ROBOT_GX, ROBOT_GY, ROBOT_V_PREF, ROBOT_RADIUS = range(8)
ROBOT_POS = slice(ROBOT_PX, ROBOT_PY + 1)
ROBOT_VEL = slice(ROBOT_VX, ROBOT_VY + 1)
ROBOT_GOAL = slice(ROBOT_GX, ROBOT_GY + 1)
#: Column indices of an ``obstacles`` row (:data:`OBSTACLE_COLUMNS`).
OBSTACLE_PX, OBSTACLE_PY, OBSTACLE_VX, OBSTACLE_VY, OBSTACLE_RADIUS = range(5)
OBSTACLE_POS = slice(OBSTACLE_PX, OBSTACLE_PY + 1)
OBSTACLE_VEL = slice(OBSTACLE_VX, OBSTACLE_VY + 1)

#: The inputs of the current tick, in graph order.
CURRENT_INPUTS = ("robot", "obstacles", "obstacle_mask")
OUTPUT_NAMES = ("q", "action", "velocity")
#: Radius (m) of a wall's nearest-point row: 0, the nearest point is the wall's surface.
WALL_RADIUS = 0.0
#: Spacing (m) of a wall's sampled points along the segment (:class:`WallRows`).
WALL_SPACING = 0.25


@dataclass(frozen=True, kw_only=True)
class WallRows:
    """How each wall segment becomes obstacle rows (module docstring, "Static geometry").

    ``radius`` (m, >= 0) of each row; ``points`` (odd, >= 1) rows per wall: the nearest point
    and ``(points - 1) / 2`` points on each side of it, ``spacing`` m (> 0) apart along the
    segment. ``ValueError`` naming the field (as the spec's ``static_geometry`` and
    ``cdplan train`` name it: ``wall_radius``, ``wall_points``, ``wall_spacing``).
    """

    radius: float = WALL_RADIUS
    points: int = 1
    spacing: float = WALL_SPACING

    def __post_init__(self) -> None:
        if not (math.isfinite(self.radius) and self.radius >= 0):
            raise ValueError(f"wall_radius: expected a finite number >= 0, got {self.radius}")
        if isinstance(self.points, bool) or not isinstance(self.points, int):
            raise ValueError(f"wall_points: expected an odd integer >= 1, got {self.points!r}")
        if self.points < 1 or self.points % 2 == 0:
            raise ValueError(f"wall_points: expected an odd integer >= 1, got {self.points}")
        if not (math.isfinite(self.spacing) and self.spacing > 0):
            raise ValueError(f"wall_spacing: expected a finite number > 0 (m), got {self.spacing}")


#: One row per wall, its nearest point, radius 0 (every graph before spec format 4).
NEAREST_POINT = WallRows()
#: Preallocated feed sets kept in a :func:`pack_inputs` cache (one per distinct shape).
MAX_CACHED_SHAPES = 64


def lag_suffix(k: int) -> str:
    """Name suffix of history observation lag ``k`` (``robot`` + suffix etc.)."""
    return f"_lag{k}"


def history_input_names(spec: StateSpec) -> tuple[str, ...]:
    """The history inputs' names, in graph order (after :data:`CURRENT_INPUTS`)."""
    names: list[str] = []
    for k in spec.history_obs_lags:
        names += [name + lag_suffix(k) for name in CURRENT_INPUTS]
    names += [f"action_lag{m}" for m in spec.history_action_lags]
    return tuple(names)


def graph_input_names(spec: StateSpec) -> tuple[str, ...]:
    """The planner graph's input names, in order, for a state spec."""
    return CURRENT_INPUTS + history_input_names(spec)


def nearest_wall_points(point: np.ndarray, walls: np.ndarray) -> np.ndarray:
    """(m, 2) float64: the point of each segment ``walls`` (m, 4: x1, y1, x2, y2) nearest to
    ``point`` (2,). A zero-length segment's nearest point is its end point."""
    a = walls[:, 0:2]
    ab = walls[:, 2:4] - a
    len_sq = np.einsum("ij,ij->i", ab, ab)
    t = np.zeros_like(len_sq)
    np.divide(np.einsum("ij,ij->i", point - a, ab), len_sq, out=t, where=len_sq > 0.0)
    np.clip(t, 0.0, 1.0, out=t)
    return a + ab * t[:, None]


def sampled_wall_points(point: np.ndarray, walls: np.ndarray, points: int, spacing: float):
    """(m * points, 2) float64: per segment of ``walls`` (m, 4), its point nearest to ``point``
    (2,) and the points ``j * spacing`` m from it along the segment, j = -(points - 1) / 2 ..
    (points - 1) / 2 in order, clipped to the segment (:class:`WallRows`). ``points`` 1 is
    :func:`nearest_wall_points`."""
    near = nearest_wall_points(point, walls)
    if points == 1:
        return near
    a = walls[:, 0:2]
    ab = walls[:, 2:4] - a
    length = np.hypot(ab[:, 0], ab[:, 1])
    unit = np.zeros_like(ab)
    np.divide(ab, length[:, None], out=unit, where=length[:, None] > 0.0)
    along = np.hypot(*(near - a).T)  # arc position of the nearest point (m)
    half = (points - 1) // 2
    offsets = spacing * np.arange(-half, half + 1, dtype=np.float64)
    s = np.clip(along[:, None] + offsets[None, :], 0.0, length[:, None])
    out = a[:, None, :] + unit[:, None, :] * s[..., None]
    out[:, half] = near  # the middle row is the nearest point itself, bit for bit
    return out.reshape(-1, 2)


def obstacle_rows(obs: Observation, *, wall_rows: WallRows = NEAREST_POINT) -> np.ndarray:
    """The obstacle rows the graph sees for ``obs``, (n + k m, 5) float64, world frame: its
    obstacles, then ``k = wall_rows.points`` rows per wall (module docstring; zero velocity,
    ``wall_rows.radius``). Without walls, ``obs.obstacles`` itself."""
    walls = obs.walls
    if not walls.shape[0]:
        return obs.obstacles
    rows = np.zeros((walls.shape[0] * wall_rows.points, OBSTACLE_DIM), dtype=np.float64)
    rows[:, OBSTACLE_POS] = sampled_wall_points(
        obs.robot_pos, walls, wall_rows.points, wall_rows.spacing
    )
    rows[:, OBSTACLE_RADIUS] = wall_rows.radius
    return np.concatenate([obs.obstacles, rows])


def graph_rows(obs: Observation, *, wall_rows: WallRows = NEAREST_POINT) -> int:
    """How many obstacle rows ``obs`` fills (n obstacles + k rows for each of its m walls)."""
    return obs.n_obstacles + wall_rows.points * obs.n_walls


def write_observation(
    robot: np.ndarray,
    obstacles: np.ndarray,
    mask: np.ndarray,
    obs: Observation,
    origin: np.ndarray | None,
    *,
    wall_rows: WallRows = NEAREST_POINT,
) -> None:
    """Write ``obs`` into one row: ``robot`` (8,), ``obstacles`` (M, 5), ``mask`` (M,)
    (M >= n + k m: its obstacles, then its walls' rows, :func:`obstacle_rows`).

    Positions are ``obs``'s minus ``origin`` (float64 subtraction, then the cast to the arrays'
    dtype); ``origin=None`` keeps the world frame. Rows past n + m are zeroed (arrays are
    reused).
    """
    rows = obstacle_rows(obs, wall_rows=wall_rows)
    n = rows.shape[0]
    if n > obstacles.shape[0]:
        raise ValueError(f"obstacles: expected at most {obstacles.shape[0]} rows, got {n}")
    if origin is None:
        robot[ROBOT_POS] = obs.robot_pos
        robot[ROBOT_GOAL] = obs.goal
        obstacles[:n] = rows
    else:
        robot[ROBOT_POS] = obs.robot_pos - origin
        robot[ROBOT_GOAL] = obs.goal - origin
        # float64 subtraction, then the cast to float32 by the assignment
        obstacles[:n] = rows
        obstacles[:n, OBSTACLE_POS] = rows[:, OBSTACLE_POS] - origin
    robot[ROBOT_VEL] = obs.robot_vel
    robot[ROBOT_V_PREF] = obs.v_pref
    robot[ROBOT_RADIUS] = obs.radius
    obstacles[n:] = 0.0
    mask[:n] = 1.0
    mask[n:] = 0.0


def history_of(
    spec: StateSpec, buffer: HistoryBuffer
) -> tuple[tuple[Observation, ...], tuple[np.ndarray, ...]]:
    """``(past observations, past actions)`` of ``buffer`` for ``spec``'s history lags (call
    after ``buffer.begin(obs)``), in the order :func:`pack_inputs` takes them."""
    return (
        tuple(buffer.past_observation(k) for k in spec.history_obs_lags),
        tuple(buffer.past_action(m) for m in spec.history_action_lags),
    )


def _width(counts: Sequence[int], rows: int | None, field: str) -> int:
    n = max(counts, default=0)
    if rows is None:
        return n
    if n > rows:
        raise ValueError(
            f"{field}: this model is a fixed-shape export for at most {rows} obstacles, got {n}"
        )
    return rows


def _allocate(spec: StateSpec, batch: int, widths: Sequence[int]) -> dict[str, np.ndarray]:
    feed: dict[str, np.ndarray] = {}
    for suffix, w in zip(("", *map(lag_suffix, spec.history_obs_lags)), widths, strict=True):
        feed["robot" + suffix] = np.zeros((batch, ROBOT_DIM), np.float32)
        feed["obstacles" + suffix] = np.zeros((batch, w, OBSTACLE_DIM), np.float32)
        feed["obstacle_mask" + suffix] = np.zeros((batch, w), np.float32)
    for m in spec.history_action_lags:
        feed[f"action_lag{m}"] = np.zeros((batch, 2), np.float32)
    return feed


def pack_inputs(
    spec: StateSpec,
    observations: Sequence[Observation],
    *,
    past_observations: Sequence[Sequence[Observation]] | None = None,
    past_actions: Sequence[Sequence[np.ndarray]] | None = None,
    histories: Sequence[HistoryBuffer] | None = None,
    rows: int | None = None,
    cache: MutableMapping[tuple[int, ...], dict[str, np.ndarray]] | None = None,
    wall_rows: WallRows = NEAREST_POINT,
) -> dict[str, np.ndarray]:
    """The graph inputs (float32, keyed and ordered by :func:`graph_input_names`) for a batch.

    Robot i has observation ``observations[i]``, past observations ``past_observations[i][j]``
    for ``spec.history_obs_lags[j]`` and past actions ``past_actions[i][j]`` (m/s, world frame)
    for ``spec.history_action_lags[j]``; or, instead of both, ``histories[i]``: robot i's
    :class:`HistoryBuffer` (after ``begin(obs)``), read with :func:`history_of`. Omit them for
    a spec without history. Each obstacle input is padded (mask 0) to the batch's largest
    count, or to ``rows`` for a fixed-shape graph (``ValueError`` when a row set is longer).
    Walls become ``wall_rows.points`` rows each after the obstacles (the model spec's
    :attr:`~cdplan.runtime.ModelSpec.wall_rows`, module docstring), so a row set holds n + k m
    rows.
    Positions are robot-centred (module docstring). ``cache``: a dict the caller owns; arrays
    of a shape seen before are reused from it (no allocation per tick), so the result is only
    valid until the next call with the same cache. ``ValueError`` naming the argument when
    the history counts do not match the spec.
    """
    b = len(observations)
    if b == 0:
        raise ValueError("observations: expected at least one observation, got none")
    obs_lags, act_lags = spec.history_obs_lags, spec.history_action_lags
    if histories is not None:
        if past_observations is not None or past_actions is not None:
            raise ValueError(
                "histories: pass either histories or past_observations / past_actions, not both"
            )
        if len(histories) != b:
            raise ValueError(f"histories: expected {b} (one per observation), got {len(histories)}")
    history = bool(obs_lags or act_lags)  # the bundled models have none: the hot path skips it
    past_obs: Sequence[Sequence[Observation]] = ()
    past_act: Sequence[Sequence[np.ndarray]] = ()
    if history and histories is not None:
        past = [history_of(spec, h) for h in histories]
        past_obs, past_act = [p[0] for p in past], [p[1] for p in past]
    elif history or past_observations or past_actions:
        past_obs = past_observations if past_observations is not None else [()] * b
        past_act = past_actions if past_actions is not None else [()] * b
        for name, got, want in (
            ("past_observations", past_obs, len(obs_lags)),
            ("past_actions", past_act, len(act_lags)),
        ):
            if len(got) != b or any(len(p) != want for p in got):
                raise ValueError(
                    f"{name}: expected {b} entries of {want} (the spec's history lags), "
                    f"got {[len(p) for p in got]}"
                )
    widths = [_width([graph_rows(o, wall_rows=wall_rows) for o in observations], rows, "obstacles")]
    for j, k in enumerate(obs_lags):
        counts = [graph_rows(p[j], wall_rows=wall_rows) for p in past_obs]
        widths.append(_width(counts, rows, f"obstacles (history lag {k})"))
    key = (b, *widths)
    feed = cache.get(key) if cache is not None else None
    if feed is None:
        feed = _allocate(spec, b, widths)
        if cache is not None:
            if len(cache) >= MAX_CACHED_SHAPES:
                cache.clear()
            cache[key] = feed
    robot, obst, mask = feed["robot"], feed["obstacles"], feed["obstacle_mask"]
    for i, o in enumerate(observations):
        write_observation(robot[i], obst[i], mask[i], o, o.robot_pos, wall_rows=wall_rows)
    if not history:
        return feed
    lagged = [
        (feed["robot" + s], feed["obstacles" + s], feed["obstacle_mask" + s])
        for s in map(lag_suffix, obs_lags)
    ]
    actions = [feed[f"action_lag{m}"] for m in act_lags]
    for i, o in enumerate(observations):
        for (r_k, o_k, m_k), p in zip(lagged, past_obs[i], strict=True):
            write_observation(r_k[i], o_k[i], m_k[i], p, o.robot_pos, wall_rows=wall_rows)
        for a, v in zip(actions, past_act[i], strict=True):
            a[i] = v
    return feed
