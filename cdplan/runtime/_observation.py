"""The observation contract: what ``Planner.step`` takes and what the simulator returns.

One observation describes one tick of one robot (docs/runtime.md, Input contract). World frame,
metres, seconds, m/s.

==============  ===========  =======  ==================================================
field           shape        dtype    meaning
==============  ===========  =======  ==================================================
robot_pos       (2,)         float    robot position (m)
robot_vel       (2,)         float    robot velocity over the last tick (m/s)
goal            (2,)         float    goal position (m)
v_pref          () or (1,)   float    preferred speed (m/s), >= 0
radius          () or (1,)   float    robot radius (m), >= 0
obstacles       (n, 5)       float    rows of px, py (m), vx, vy (m/s), radius (m); n >= 0
obstacle_mask   (n,)         bool/int optional; 1 = real row, 0 = padding (gymnasium layout)
walls           (m, 4)       float    optional wall segments x1, y1, x2, y2 (m); m >= 0
wall_mask       (m,)         bool/int optional; 1 = real wall, 0 = padding (gymnasium layout)
==============  ===========  =======  ==================================================

Static geometry: a pillar is an obstacle row with zero velocity; a wall is a line segment of
``walls`` (default: none). The graph sees each wall as one extra obstacle row, its nearest point
to the robot (:func:`cdplan.runtime.pack_inputs`, docs/runtime.md "Walls and pillars").

Two layouts are accepted anywhere an observation is taken:

* an :class:`Observation` (obstacles a plain ``(n, 5)`` array, n = 0 for open space);
* a mapping with the keys above, as the gymnasium env returns it: obstacles padded to a
  maximum count, ``obstacle_mask`` marking the real rows (:data:`OBSERVATION_KEYS`).

Invalid input raises ``ValueError`` naming the field, what was expected and what came.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

OBSTACLE_COLUMNS = ("px", "py", "vx", "vy", "radius")
#: The robot part packed as one vector (the exported graph's ``robot`` input, shape (B, 8)).
ROBOT_COLUMNS = ("px", "py", "vx", "vy", "gx", "gy", "v_pref", "radius")
ROBOT_DIM = len(ROBOT_COLUMNS)
OBSTACLE_DIM = len(OBSTACLE_COLUMNS)
WALL_COLUMNS = ("x1", "y1", "x2", "y2")
WALL_DIM = len(WALL_COLUMNS)

#: Keys of the mapping layout (the gymnasium observation), in order.
OBSERVATION_KEYS = (
    "robot_pos",
    "robot_vel",
    "goal",
    "v_pref",
    "radius",
    "obstacles",
    "obstacle_mask",
)
#: Optional keys of the mapping layout: static wall segments (present only with walls).
WALL_KEYS = ("walls", "wall_mask")

#: Field name -> (shape, unit, description); the documentation of the contract as data.
OBSERVATION_FIELDS: dict[str, tuple[tuple[int | str, ...], str, str]] = {
    "robot_pos": ((2,), "m", "robot position, world frame"),
    "robot_vel": ((2,), "m/s", "robot velocity over the last tick, world frame"),
    "goal": ((2,), "m", "goal position, world frame"),
    "v_pref": ((1,), "m/s", "preferred speed, >= 0"),
    "radius": ((1,), "m", "robot radius, >= 0"),
    "obstacles": (("n", OBSTACLE_DIM), "m, m/s", "px, py, vx, vy, radius per obstacle"),
    "obstacle_mask": (("n",), "-", "1 for a real obstacle row, 0 for padding"),
    "walls": (("m", WALL_DIM), "m", "x1, y1, x2, y2 per wall segment (optional)"),
    "wall_mask": (("m",), "-", "1 for a real wall row, 0 for padding (optional)"),
}


def _vec2(name: str, value: Any) -> np.ndarray:
    try:
        arr = np.array(value, dtype=np.float64)  # a copy: the caller may reuse its buffer
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name}: expected 2 numbers, got {value!r}") from exc
    if arr.shape != (2,):
        raise ValueError(f"{name}: expected shape (2,), got {arr.shape}")
    # math.isfinite on the two floats: a tenth of np.isfinite's cost on a tiny array (per tick)
    if not (math.isfinite(arr[0]) and math.isfinite(arr[1])):
        raise ValueError(f"{name}: expected finite values, got {arr.tolist()} (NaN or inf)")
    arr.flags.writeable = False
    return arr


def _nonneg_scalar(name: str, value: Any) -> float:
    if type(value) is float or type(value) is int:  # the common case, without numpy
        x = float(value)
        if not math.isfinite(x):
            raise ValueError(f"{name}: expected a finite number, got {x}")
        if x < 0:
            raise ValueError(f"{name}: expected a value >= 0, got {x}")
        return x
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name}: expected a number, got {value!r}") from exc
    if arr.size != 1 or arr.ndim > 1:
        raise ValueError(f"{name}: expected a scalar or shape (1,), got shape {arr.shape}")
    x = float(arr.reshape(()))
    if not np.isfinite(x):
        raise ValueError(f"{name}: expected a finite number, got {x}")
    if x < 0:
        raise ValueError(f"{name}: expected a value >= 0, got {x}")
    return x


#: name -> (row width, column text, mask name) of the two row fields.
_ROW_FIELDS = {
    "obstacles": (OBSTACLE_DIM, "px, py, vx, vy, radius", "obstacle_mask"),
    "walls": (WALL_DIM, "x1, y1, x2, y2", "wall_mask"),
}


def _empty(dim: int) -> np.ndarray:
    arr = np.zeros((0, dim), dtype=np.float64)
    arr.flags.writeable = False
    return arr


#: Shared read-only empty row sets (no allocation for an observation without walls).
_EMPTY = {name: _empty(dim) for name, (dim, _c, _m) in _ROW_FIELDS.items()}


def _masked(name: str, value: Any, mask: Any) -> Any:
    """Keep the rows of the mapping layout's padded ``name`` rows that ``mask`` marks real."""
    if value is None or mask is None:
        return value
    dim, _cols, mask_name = _ROW_FIELDS[name]
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name}: expected an (n, {dim}) array of numbers, got {value!r}") from exc
    m = np.asarray(mask)
    if arr.ndim < 1 or m.shape != (arr.shape[0],):
        n = arr.shape[0] if arr.ndim >= 1 else 0
        raise ValueError(f"{mask_name}: expected shape ({n},) to match {name}, got {m.shape}")
    return arr[m.astype(bool)]


def _rows(name: str, value: Any) -> np.ndarray:
    """A read-only (n, dim) float64 copy of ``obstacles`` or ``walls``, validated."""
    dim, cols, _mask = _ROW_FIELDS[name]
    if value is None:
        return _EMPTY[name]
    try:
        arr = np.array(value, dtype=np.float64)  # a copy: the caller may reuse its buffer
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name}: expected an (n, {dim}) array of numbers, got {value!r}") from exc
    if arr.ndim == 1 and arr.size == 0:
        arr = arr.reshape(0, dim)
    if arr.ndim != 2 or arr.shape[1] != dim:
        letter = "n" if name == "obstacles" else "m"
        raise ValueError(f"{name}: expected shape ({letter}, {dim}) ({cols}), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        rows = np.unique(np.nonzero(~np.isfinite(arr))[0]).tolist()
        raise ValueError(f"{name}: expected finite values, rows {rows} hold NaN or inf")
    if name == "obstacles" and np.any(arr[:, 4] < 0):
        rows = np.nonzero(arr[:, 4] < 0)[0].tolist()
        raise ValueError(f"obstacles: radius (column 4) must be >= 0, negative in rows {rows}")
    arr.flags.writeable = False
    return arr


@dataclass(frozen=True, slots=True)
class Observation:
    """One validated tick of one robot (world frame, SI units).

    ``Observation(...)`` and :meth:`create` validate alike (``ValueError`` naming the field) and
    copy the arrays: ``robot_pos``, ``robot_vel``, ``goal`` are read-only (2,) float64 arrays,
    ``obstacles`` a read-only ``(n, 5)`` float64 array (px, py, vx, vy, radius) of real rows
    only, ``v_pref`` and ``radius`` floats, ``walls`` a read-only ``(m, 4)`` float64 array of
    wall segments (x1, y1, x2, y2; empty by default). :meth:`create` also takes the mapping
    layout's ``obstacle_mask`` / ``wall_mask`` and has the defaults ``v_pref = 1``,
    ``radius = 0.3``.
    """

    robot_pos: np.ndarray
    robot_vel: np.ndarray
    goal: np.ndarray
    v_pref: float
    radius: float
    obstacles: np.ndarray
    # None is accepted and validated to the empty (0, 4) array, like every other input
    walls: np.ndarray = field(default_factory=lambda: _EMPTY["walls"])

    def __post_init__(self) -> None:
        # Validation lives here, not only in create(), so that no unvalidated observation can
        # exist (frozen dataclass: fields are set through object.__setattr__).
        object.__setattr__(self, "robot_pos", _vec2("robot_pos", self.robot_pos))
        object.__setattr__(self, "robot_vel", _vec2("robot_vel", self.robot_vel))
        object.__setattr__(self, "goal", _vec2("goal", self.goal))
        object.__setattr__(self, "v_pref", _nonneg_scalar("v_pref", self.v_pref))
        object.__setattr__(self, "radius", _nonneg_scalar("radius", self.radius))
        object.__setattr__(self, "obstacles", _rows("obstacles", self.obstacles))
        object.__setattr__(self, "walls", _rows("walls", self.walls))

    @classmethod
    def create(
        cls,
        *,
        robot_pos: Any,
        robot_vel: Any,
        goal: Any,
        v_pref: Any = 1.0,
        radius: Any = 0.3,
        obstacles: Any = None,
        obstacle_mask: Any = None,
        walls: Any = None,
        wall_mask: Any = None,
    ) -> Observation:
        """Validate and build an observation; raises ``ValueError`` naming the bad field."""
        return cls(
            robot_pos=robot_pos,
            robot_vel=robot_vel,
            goal=goal,
            v_pref=v_pref,
            radius=radius,
            obstacles=_masked("obstacles", obstacles, obstacle_mask),
            walls=_masked("walls", walls, wall_mask),
        )

    @property
    def n_obstacles(self) -> int:
        return int(self.obstacles.shape[0])

    @property
    def n_walls(self) -> int:
        return int(self.walls.shape[0])

    def robot_vector(self) -> np.ndarray:
        """The robot part as (8,) float64 in :data:`ROBOT_COLUMNS` order."""
        return np.array(
            [*self.robot_pos, *self.robot_vel, *self.goal, self.v_pref, self.radius],
            dtype=np.float64,
        )

    def to_dict(
        self, max_obstacles: int | None = None, *, max_walls: int | None = None
    ) -> dict[str, np.ndarray]:
        """The mapping layout (float32, obstacles padded to ``max_obstacles`` with a mask).

        ``walls`` / ``wall_mask`` (padded to ``max_walls``) are included when ``max_walls`` is
        given or the observation has walls; without either the layout is the wall-free one.
        """
        obst, mask = _padded(self.obstacles, max_obstacles, "max_obstacles", "obstacle count")
        out = {
            "robot_pos": self.robot_pos.astype(np.float32),
            "robot_vel": self.robot_vel.astype(np.float32),
            "goal": self.goal.astype(np.float32),
            "v_pref": np.array([self.v_pref], dtype=np.float32),
            "radius": np.array([self.radius], dtype=np.float32),
            "obstacles": obst,
            "obstacle_mask": mask,
        }
        if max_walls is not None or self.n_walls:
            out["walls"], out["wall_mask"] = _padded(
                self.walls, max_walls, "max_walls", "wall count"
            )
        return out


def _padded(
    rows: np.ndarray, size: int | None, option: str, what: str
) -> tuple[np.ndarray, np.ndarray]:
    """``rows`` as float32 zero-padded to ``size`` rows, and the int8 mask of the real ones."""
    n = rows.shape[0]
    m = n if size is None else int(size)
    if m < n:
        raise ValueError(f"{option}: expected >= {n} (the {what}), got {m}")
    out = np.zeros((m, rows.shape[1]), dtype=np.float32)
    out[:n] = rows
    mask = np.zeros((m,), dtype=np.int8)
    mask[:n] = 1
    return out, mask


def as_observation(obs: Observation | Mapping[str, Any]) -> Observation:
    """Accept an :class:`Observation` or the mapping layout; validate; return an Observation."""
    if isinstance(obs, Observation):
        return obs
    if not isinstance(obs, Mapping):
        raise ValueError(
            f"observation: expected an Observation or a mapping with keys {list(OBSERVATION_KEYS)},"
            f" got {type(obs).__name__}"
        )
    missing = [k for k in ("robot_pos", "robot_vel", "goal") if k not in obs]
    if missing:
        raise ValueError(f"observation: missing required keys {missing}")
    keys = OBSERVATION_KEYS + WALL_KEYS
    unknown = sorted(set(obs) - set(keys))
    if unknown:
        raise ValueError(f"observation: unknown keys {unknown}; expected {list(keys)}")
    return Observation.create(**{k: obs[k] for k in keys if k in obs})
