"""Test cases: the initial configuration of one episode, and seeded case sets.

A :class:`Case` is everything an episode starts from: the robot's start and goal, each obstacle's
start, goal, radius and preferred speed. The env replays one with
``env.reset(options={"case": case})``; :func:`make_cases` builds the paper's "test cases".

Spawning follows CrowdNav's ``CrowdSim`` exactly (``generate_circle_crossing_human`` and
``generate_square_crossing_human``); the robot always starts at ``(0, -circle_radius)`` with goal
``(0, circle_radius)``, in both arena scenarios. The *long-route* scenario (not CrowdNav's) puts
``route_patches`` circle-crossing patches along a ``route_length`` route with a random heading
(:func:`sample_case`). The geometry families *open*, *pillars*, *corridor* and *doorway* add
static geometry (wall segments and pillars, :mod:`cdplan.sim.geometry`) and standing
pedestrians (``v_pref`` 0, goal = start) around a route with a random heading
(:func:`sample_case`, docs/simulator.md "Geometry scenarios"). The spawn parameters are one
:class:`SpawnConfig`.

**Seeding scheme.** Case ``i`` of split ``s`` under seed ``S`` is drawn from its own generator,
``np.random.default_rng(np.random.SeedSequence([S, SPLIT_IDS[s], i]))`` with
``SPLIT_IDS = {"train": 0, "val": 1, "test": 2}``. Every case therefore has an independent
stream: case ``i`` does not depend on how many cases are drawn, and the train / val / test sets
never share a stream (disjoint by construction). The obstacle count, when a ``(low, high)``
range is given, is the first draw of the case's stream (``rng.integers(low, high + 1)``). The
env's own ``reset(seed=...)`` uses the same :func:`sample_case` with its ``np_random``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, fields, replace
from typing import Any

import numpy as np

from .._scenarios import SCENARIOS as SCENARIOS

SPLIT_IDS = {"train": 0, "val": 1, "test": 2}

#: Obstacle count spec: an int, or an inclusive ``(low, high)`` range sampled per case.
ObstacleCount = int | tuple[int, int]

_MAX_TRIES = 100_000
#: Draws of a whole case whose placement jammed (every spot blocked for ``_MAX_TRIES`` tries).
_MAX_DRAWS = 5


class _Jam(ValueError):
    """One placement found no free spot in ``_MAX_TRIES`` tries: the case is drawn again."""


def check_scenario(scenario: str) -> str:
    """Normalise a scenario name (``circle_crossing`` is accepted too); raise if unknown."""
    name = str(scenario).replace("_", "-")
    if name not in SCENARIOS:
        raise ValueError(f"scenario: expected one of {list(SCENARIOS)}, got {scenario!r}")
    return name


def check_obstacles(obstacles: Any) -> tuple[int, int]:
    """Normalise an obstacle count spec to an inclusive ``(low, high)``; raise if invalid."""
    if isinstance(obstacles, (int, np.integer)) and not isinstance(obstacles, bool):
        low = high = int(obstacles)
    elif (
        isinstance(obstacles, Sequence)
        and not isinstance(obstacles, str)
        and len(obstacles) == 2
        and all(isinstance(x, (int, np.integer)) and not isinstance(x, bool) for x in obstacles)
    ):
        low, high = int(obstacles[0]), int(obstacles[1])
    else:
        raise ValueError(f"obstacles: expected an int or a (low, high) pair, got {obstacles!r}")
    if low < 0 or high < low:
        raise ValueError(f"obstacles: expected 0 <= low <= high, got {obstacles!r}")
    return low, high


def parse_obstacle_count(
    text: str,
    *,
    option: str = "--obstacles",
    expected: str = "a count like 5 or a range like 1-10",
) -> int | tuple[int, int]:
    """Parse a command-line obstacle count: ``"5"`` -> 5, ``"1-10"`` -> (1, 10).

    Raises ``ValueError`` naming ``option`` and saying what was ``expected``.
    """
    s = str(text).strip()
    try:
        if "-" in s:
            lo, hi = s.split("-", 1)
            low, high = int(lo), int(hi)
            if low < 0 or high < low:
                raise ValueError
            return (low, high)
        n = int(s)
        if n < 0:
            raise ValueError
        return n
    except ValueError:
        raise ValueError(f"{option}: expected {expected}, got {text!r}") from None


def _quad(v: Any) -> tuple[float, float, float, float]:
    x1, y1, x2, y2 = (float(x) for x in v)
    return x1, y1, x2, y2


def _triple(v: Any) -> tuple[float, float, float]:
    x, y, r = (float(x) for x in v)
    return x, y, r


def _pair(x: Any) -> tuple[float, float]:
    return (float(x[0]), float(x[1]))


#: Route lengths the long-route scenario accepts (m, inclusive).
ROUTE_LENGTH_RANGE = (20.0, 200.0)
#: The geometry families (static geometry, standing pedestrians; docs/simulator.md).
GEOMETRY_SCENARIOS = ("open", "pillars", "corridor", "doorway")
#: Start-to-goal distance drawn per case (m, uniform), per geometry family.
ROUTE_DISTANCE_RANGES = {
    "open": (4.0, 20.0),
    "pillars": (8.0, 14.0),
    "corridor": (10.0, 20.0),
    "doorway": (8.0, 12.0),
}
#: Corridor: distance between its two walls (m, uniform); the walls reach this far past the
#: start and the goal (m).
CORRIDOR_WIDTH_RANGE = (3.0, 4.0)
CORRIDOR_OVERHANG = 5.0
#: Doorway: the gap's width (m, uniform), its centre's offset from the route (m, uniform
#: within +-), and the wall's half length (m).
DOOR_GAP_RANGE = (1.2, 1.5)
DOOR_OFFSET = 1.0
DOOR_HALF_LENGTH = 6.0
#: Pillars: radius (m, uniform) and the clearance between two pillars, and between a pillar
#: and the robot's start or goal, besides their radii (m).
PILLAR_RADIUS_RANGE = (0.2, 0.5)
PILLAR_CLEARANCE = 0.8
#: Open / pillars / doorway: pedestrians start within this distance across the route (m).
CROWD_HALF_WIDTH = 4.0
#: A standing pedestrian joins the previous standing one's group with this probability, at
#: ``2 r + discomfort_dist + U[0, GROUP_SPREAD)`` m from it.
GROUP_PROB = 0.5
GROUP_SPREAD = 0.4


@dataclass(frozen=True, kw_only=True)
class SpawnConfig:
    """How cases are spawned: sizes, speeds and scenario geometry (metres, m/s).

    The env and :func:`sample_case` / :func:`make_cases` take one of these (``spawn=``); their
    older per-field keyword options build one through :meth:`build`. Invalid values raise
    ``ValueError`` naming the field. The defaults are CrowdNav's.
    """

    robot_radius: float = 0.3
    """Robot radius (m), finite and >= 0."""
    robot_v_pref: float = 1.0
    """Robot preferred (and maximum) speed (m/s), finite and >= 0 (the env's ``v_pref``)."""
    obstacle_radius: float = 0.3
    """Radius of every obstacle (m), finite and >= 0."""
    obstacle_v_pref: float = 1.0
    """Preferred (and maximum) speed of every obstacle (m/s), finite and >= 0. CrowdNav also
    scales the circle-crossing start noise with it."""
    circle_radius: float = 4.0
    """Circle-crossing radius (m), finite and > 0; the arena robot starts at
    ``(0, -circle_radius)`` with its goal at ``(0, circle_radius)`` in both arena scenarios,
    and it is the radius of each long-route crowd patch."""
    square_width: float = 10.0
    """Square-crossing side length (m), finite and > 0."""
    discomfort_dist: float = 0.2
    """Extra spawn clearance (m), finite and >= 0: a new start or goal is rejected within
    ``r_i + r_j + discomfort_dist`` of a placed one. The env also uses it for its discomfort
    penalty."""
    route_length: float = 40.0
    """Long-route only: start-to-goal distance (m), in ``ROUTE_LENGTH_RANGE`` (20..200)."""
    route_patches: int = 3
    """Long-route only: number of crowd patches along the route, an int >= 1; each holds the
    scenario's obstacle count."""
    pillars: int = 6
    """Pillars scenario only: number of pillars, an int >= 0 (obstacle rows besides the
    pedestrians)."""
    standing_share: float = 0.2
    """Open, pillars and doorway: probability that a pedestrian stands still (alone or in a
    group), in [0, 1]."""

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name in ("route_patches", "pillars"):
                least = 1 if f.name == "route_patches" else 0
                ok = isinstance(value, (int, np.integer)) and not isinstance(value, bool)
                if not ok or value < least:
                    raise ValueError(f"{f.name}: expected an int >= {least}, got {value!r}")
                object.__setattr__(self, f.name, int(value))
                continue
            try:
                x = float(value)
            except (TypeError, ValueError):
                raise ValueError(f"{f.name}: expected a number, got {value!r}") from None
            positive = f.name in ("circle_radius", "square_width")
            if not math.isfinite(x) or (x <= 0 if positive else x < 0):
                bound = "> 0" if positive else ">= 0"
                raise ValueError(f"{f.name}: expected a finite value {bound}, got {value!r}")
            object.__setattr__(self, f.name, x)
        if self.standing_share > 1:
            raise ValueError(f"standing_share: expected 0 to 1, got {self.standing_share!r}")
        low, high = ROUTE_LENGTH_RANGE
        if not low <= self.route_length <= high:
            raise ValueError(
                f"route_length: expected {low:g} to {high:g} m, got {self.route_length!r}"
            )

    @classmethod
    def build(cls, spawn: SpawnConfig | None = None, /, **options: Any) -> SpawnConfig:
        """``spawn`` (default: the defaults) with the given fields replaced.

        ``options`` set to None are left out, so callers can pass their optional keyword
        arguments straight through. Unknown names raise ``ValueError``.
        """
        if spawn is not None and not isinstance(spawn, SpawnConfig):
            raise ValueError(f"spawn: expected a SpawnConfig, got {type(spawn).__name__}")
        names = [f.name for f in fields(cls)]
        unknown = sorted(set(options) - set(names))
        if unknown:
            raise ValueError(f"spawn options: unknown {unknown}; expected some of {names}")
        changes = {k: v for k, v in options.items() if v is not None}
        base = cls() if spawn is None else spawn
        return replace(base, **changes) if changes else base

    def to_dict(self) -> dict[str, float | int]:
        """The fields as a JSON-ready dict."""
        return {f.name: getattr(self, f.name) for f in fields(self)}


@dataclass(frozen=True)
class Case:
    """One episode's initial configuration (world frame, metres, m/s). Immutable and hashable.

    Obstacles start at rest. ``obstacle_radii`` and ``obstacle_v_pref`` have one entry per
    obstacle; an obstacle with ``v_pref`` 0 stands still. ``walls`` are static segments
    ``(x1, y1, x2, y2)`` and ``pillars`` static circles ``(x, y, r)`` (both empty in the arena
    scenarios). Build arrays with :meth:`obstacle_arrays`; serialise with :meth:`to_dict`.
    """

    scenario: str
    robot_start: tuple[float, float]
    robot_goal: tuple[float, float]
    obstacle_starts: tuple[tuple[float, float], ...]
    obstacle_goals: tuple[tuple[float, float], ...]
    obstacle_radii: tuple[float, ...]
    obstacle_v_pref: tuple[float, ...]
    robot_radius: float = 0.3
    robot_v_pref: float = 1.0
    walls: tuple[tuple[float, float, float, float], ...] = ()
    pillars: tuple[tuple[float, float, float], ...] = ()
    #: Where the case came from, e.g. ``{"seed": 0, "split": "test", "index": 3}`` (not compared).
    origin: dict[str, Any] | None = field(default=None, compare=False, hash=False)

    def __post_init__(self) -> None:
        n = len(self.obstacle_starts)
        for name in ("obstacle_goals", "obstacle_radii", "obstacle_v_pref"):
            got = len(getattr(self, name))
            if got != n:
                raise ValueError(f"{name}: expected {n} entries (one per obstacle), got {got}")
        vals = [*self.robot_start, *self.robot_goal, self.robot_radius, self.robot_v_pref]
        for p in (*self.obstacle_starts, *self.obstacle_goals):
            vals.extend(p)
        vals.extend(self.obstacle_radii)
        vals.extend(self.obstacle_v_pref)
        for name, width in (("walls", 4), ("pillars", 3)):
            for row in getattr(self, name):
                if len(row) != width:
                    raise ValueError(f"{name}: expected rows of {width} numbers, got {row!r}")
                vals.extend(row)
        if not all(math.isfinite(v) for v in vals):
            raise ValueError("case: expected finite numbers (NaN or inf found)")
        radii = [*self.obstacle_radii, *(p[2] for p in self.pillars)]
        if self.robot_radius < 0 or any(r < 0 for r in radii):
            raise ValueError("case: radii must be >= 0")
        if self.robot_v_pref < 0 or any(v < 0 for v in self.obstacle_v_pref):
            raise ValueError("case: v_pref must be >= 0")

    @property
    def n_obstacles(self) -> int:
        """The pedestrians (moving or standing); pillars are :attr:`n_pillars`."""
        return len(self.obstacle_starts)

    @property
    def n_pillars(self) -> int:
        """Number of pillars (static obstacle rows after the pedestrians)."""
        return len(self.pillars)

    def obstacle_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(starts (n, 2), goals (n, 2), radii (n,), v_pref (n,))`` as new float64 arrays."""
        n = self.n_obstacles
        return (
            np.array(self.obstacle_starts, dtype=np.float64).reshape(n, 2),
            np.array(self.obstacle_goals, dtype=np.float64).reshape(n, 2),
            np.array(self.obstacle_radii, dtype=np.float64).reshape(n),
            np.array(self.obstacle_v_pref, dtype=np.float64).reshape(n),
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (lists of floats); inverse of :meth:`from_dict`. ``walls`` and
        ``pillars`` appear only when the case has them (arena dicts are unchanged)."""
        out = {
            "scenario": self.scenario,
            "robot_start": list(self.robot_start),
            "robot_goal": list(self.robot_goal),
            "obstacle_starts": [list(p) for p in self.obstacle_starts],
            "obstacle_goals": [list(p) for p in self.obstacle_goals],
            "obstacle_radii": list(self.obstacle_radii),
            "obstacle_v_pref": list(self.obstacle_v_pref),
            "robot_radius": self.robot_radius,
            "robot_v_pref": self.robot_v_pref,
            "origin": self.origin,
        }
        if self.walls:
            out["walls"] = [list(w) for w in self.walls]
        if self.pillars:
            out["pillars"] = [list(p) for p in self.pillars]
        return out

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Case:
        """The case :meth:`to_dict` wrote; a missing or malformed field raises ``ValueError``."""
        try:
            return cls(
                scenario=check_scenario(d["scenario"]),
                robot_start=_pair(d["robot_start"]),
                robot_goal=_pair(d["robot_goal"]),
                obstacle_starts=tuple(_pair(p) for p in d["obstacle_starts"]),
                obstacle_goals=tuple(_pair(p) for p in d["obstacle_goals"]),
                obstacle_radii=tuple(float(r) for r in d["obstacle_radii"]),
                obstacle_v_pref=tuple(float(v) for v in d["obstacle_v_pref"]),
                robot_radius=float(d.get("robot_radius", 0.3)),
                robot_v_pref=float(d.get("robot_v_pref", 1.0)),
                walls=tuple(_quad(w) for w in d.get("walls", ())),
                pillars=tuple(_triple(p) for p in d.get("pillars", ())),
                origin=d.get("origin"),
            )
        except (KeyError, TypeError, IndexError) as exc:
            raise ValueError(f"case: malformed case dict ({exc!r})") from exc


def sample_case(
    rng: np.random.Generator,
    scenario: str = "circle-crossing",
    obstacles: ObstacleCount = 5,
    *,
    spawn: SpawnConfig | None = None,
    origin: dict[str, Any] | None = None,
    **options: float,
) -> Case:
    """Draw one case from ``rng``.

    ``spawn`` holds the sizes, speeds and geometry; ``options`` (``robot_radius``,
    ``circle_radius``, ...) replace single fields of it (:meth:`SpawnConfig.build`).

    circle-crossing (CrowdNav): angle ``U[0, 2pi)``, ``p = R (cos, sin) + (U - 0.5) * v_pref``
    per axis, rejected when closer than ``r_i + r_j + discomfort_dist`` to any placed agent's
    position or goal (robot included); goal ``-p``. square-crossing (CrowdNav): side
    ``sign = -1 if U > 0.5 else 1``, ``px = U * W/2 * sign``, ``py = (U - 0.5) * W`` rejected
    against placed positions, then ``gx = U * W/2 * -sign``, ``gy = (U - 0.5) * W`` rejected
    against placed goals.

    long-route: the heading ``h = U[0, 2pi)`` (drawn after the obstacle count), the robot from
    ``-L/2 (cos h, sin h)`` to ``+L/2 (cos h, sin h)`` (L = ``route_length``), and
    ``route_patches`` patches centred on the route at ``k / (K + 1)`` of its length
    (k = 1..K). Each patch draws the obstacle count of pedestrians in turn, like
    circle-crossing around its centre ``c`` (``p = c + R (cos, sin) + noise``, goal
    ``2c - p``, the same rejection against every placed agent), so they cross the route there.

    open, pillars, corridor, doorway: :func:`_sample_geometry` (docs/simulator.md, "Geometry
    scenarios").
    """
    scenario = check_scenario(scenario)
    low, high = check_obstacles(obstacles)
    cfg = SpawnConfig.build(spawn, **options)
    n = low if low == high else int(rng.integers(low, high + 1))
    # CrowdNav's spawner retries forever; a dense crowd can leave no free spot at all. Such a
    # draw is discarded and the case drawn again from the same stream (same count), so a case
    # that placed on its first draw is exactly what it always was.
    draw = _sample_geometry if scenario in GEOMETRY_SCENARIOS else _sample_crowd
    jam = ""
    for _ in range(_MAX_DRAWS):
        try:
            return draw(rng, scenario, n, cfg, origin)
        except _Jam as exc:
            jam = str(exc)
    raise ValueError(f"{jam} ({_MAX_DRAWS} draws of the case, {_MAX_TRIES} tries per placement)")


def _sample_crowd(
    rng: np.random.Generator,
    scenario: str,
    n: int,
    cfg: SpawnConfig,
    origin: dict[str, Any] | None,
) -> Case:
    """circle-crossing, square-crossing and long-route with ``n`` pedestrians (per patch):
    :func:`sample_case`'s docstring; raises :class:`_Jam` when a placement finds no spot."""
    if scenario == "long-route":
        heading = rng.random() * math.pi * 2
        u = (math.cos(heading), math.sin(heading))
        half = cfg.route_length * 0.5
        robot_start = (-half * u[0], -half * u[1])
        robot_goal = (half * u[0], half * u[1])
        k_max = cfg.route_patches
        centres = [
            (
                robot_start[0] + f * cfg.route_length * u[0],
                robot_start[1] + f * cfg.route_length * u[1],
            )
            for f in ((k + 1) / (k_max + 1) for k in range(k_max))
        ]
    else:
        robot_start = (0.0, -cfg.circle_radius)
        robot_goal = (0.0, cfg.circle_radius)
        centres = [(0.0, 0.0)]
    # Placed agents: positions, goals, radii (robot first, as CrowdNav's [self.robot] + humans).
    pos = [robot_start]
    goals = [robot_goal]
    radii = [cfg.robot_radius]
    r_new = cfg.obstacle_radius
    rand = rng.random

    def clear_of(x: float, y: float, points: list[tuple[float, float]]) -> bool:
        """No placed agent's point closer than ``r_i + r_j + discomfort_dist`` to (x, y)."""
        return not any(
            math.hypot(x - q[0], y - q[1]) < r_new + ra + cfg.discomfort_dist
            for q, ra in zip(points, radii, strict=True)
        )

    def circle_crossing(cx: float, cy: float) -> tuple[float, float, float, float]:
        """CrowdNav's circle-crossing draw around (cx, cy): start and mirrored goal."""
        for _try in range(_MAX_TRIES):
            angle = rand() * math.pi * 2
            px = cx + cfg.circle_radius * math.cos(angle) + (rand() - 0.5) * cfg.obstacle_v_pref
            py = cy + cfg.circle_radius * math.sin(angle) + (rand() - 0.5) * cfg.obstacle_v_pref
            if clear_of(px, py, pos) and clear_of(px, py, goals):
                return px, py, cx - (px - cx), cy - (py - cy)
        raise _Jam(f"obstacles: cannot place {n} obstacles in {scenario}")

    def square_crossing() -> tuple[float, float, float, float]:
        sign = -1.0 if rand() > 0.5 else 1.0
        width = cfg.square_width
        for _try in range(_MAX_TRIES):
            px = rand() * width * 0.5 * sign
            py = (rand() - 0.5) * width
            if clear_of(px, py, pos):
                break
        else:
            raise _Jam(f"obstacles: cannot place {n} obstacles in {scenario}")
        for _try in range(_MAX_TRIES):
            gx = rand() * width * 0.5 * -sign
            gy = (rand() - 0.5) * width
            if clear_of(gx, gy, goals):
                return px, py, gx, gy
        raise _Jam(f"obstacles: cannot place {n} obstacle goals in {scenario}")

    for cx, cy in centres:
        for _ in range(n):
            if scenario == "square-crossing":
                px, py, gx, gy = square_crossing()
            else:
                px, py, gx, gy = circle_crossing(cx, cy)
            pos.append((float(px), float(py)))
            goals.append((float(gx), float(gy)))
            radii.append(r_new)
    total = len(pos) - 1
    return Case(
        scenario=scenario,
        robot_start=robot_start,
        robot_goal=robot_goal,
        obstacle_starts=tuple(pos[1:]),
        obstacle_goals=tuple(goals[1:]),
        obstacle_radii=tuple(radii[1:]),
        obstacle_v_pref=(cfg.obstacle_v_pref,) * total,
        robot_radius=cfg.robot_radius,
        robot_v_pref=cfg.robot_v_pref,
        origin=origin,
    )


def _uniform(rand: Any, bounds: tuple[float, float]) -> float:
    return bounds[0] + rand() * (bounds[1] - bounds[0])


def _sample_geometry(
    rng: np.random.Generator,
    scenario: str,
    n: int,
    cfg: SpawnConfig,
    origin: dict[str, Any] | None,
) -> Case:
    """One case of a geometry family, drawn in the route frame and then rotated.

    Draw order (after the obstacle count): the heading ``h ~ U[0, 2pi)``, the start-to-goal
    distance ``L ~ U(ROUTE_DISTANCE_RANGES[scenario])``, the family's geometry, then the
    pedestrians one by one. In the route frame the robot goes from ``(-L/2, 0)`` to
    ``(L/2, 0)``; everything is rotated by ``h`` about the origin at the end.

    * corridor: walls at ``y = +-w/2`` (``w ~ U(CORRIDOR_WIDTH_RANGE)``) from
      ``x = -L/2 - CORRIDOR_OVERHANG`` to ``L/2 + CORRIDOR_OVERHANG``; every pedestrian walks
      inside it toward one end (direction +-1 with equal odds), from ``x ~ U[-L/2 - 2,
      L/2 + 2]`` to ``x = +-U[L/2 - 2, L/2 + 4]`` (and back: round trips);
    * doorway: a wall across the route at ``x = 0`` from ``y = -DOOR_HALF_LENGTH`` to
      ``DOOR_HALF_LENGTH`` with a gap of ``U(DOOR_GAP_RANGE)`` centred at ``y ~ U[-DOOR_OFFSET,
      DOOR_OFFSET]``; the pedestrians start and walk on the goal side (``x`` in ``[1, L/2 + 2]``,
      ``|y| <= CROWD_HALF_WIDTH``);
    * pillars: ``spawn.pillars`` circles of radius ``U(PILLAR_RADIUS_RANGE)`` with
      ``x ~ U[-L/2 + 1.5, L/2 - 1.5]``, ``y ~ U[-3, 3]``, rejected within ``r_i + r_j +
      PILLAR_CLEARANCE`` of another pillar, the robot's start or its goal;
    * open and pillars: a walker crosses the route, from ``(x, +-U[2, CROWD_HALF_WIDTH])`` with
      ``x ~ U[-L/2, L/2]`` to ``(x + U[-2, 2], -y)``.

    In open, pillars and doorway a pedestrian stands still with probability
    ``spawn.standing_share`` (``v_pref`` 0, goal = start): with probability
    :data:`GROUP_PROB` next to the previous standing one (a group), else anywhere in the
    walkers' start region. Every start and goal is rejected within ``r_i + r_j +
    discomfort_dist`` of a placed agent's start or goal (robot included) or of a pillar.
    """
    rand = rng.random
    heading = rand() * math.pi * 2
    half = 0.5 * _uniform(rand, ROUTE_DISTANCE_RANGES[scenario])
    r_new, clear = cfg.obstacle_radius, cfg.discomfort_dist
    walls: list[tuple[float, float, float, float]] = []
    pillars: list[tuple[float, float, float]] = []
    width = 0.0
    if scenario == "corridor":
        width = _uniform(rand, CORRIDOR_WIDTH_RANGE)
        x0, x1 = -half - CORRIDOR_OVERHANG, half + CORRIDOR_OVERHANG
        walls = [(x0, -width / 2, x1, -width / 2), (x0, width / 2, x1, width / 2)]
    elif scenario == "doorway":
        gap = _uniform(rand, DOOR_GAP_RANGE)
        centre = (rand() * 2 - 1) * DOOR_OFFSET
        walls = [
            (0.0, -DOOR_HALF_LENGTH, 0.0, centre - gap / 2),
            (0.0, centre + gap / 2, 0.0, DOOR_HALF_LENGTH),
        ]
    elif scenario == "pillars":
        ends = [(-half, 0.0), (half, 0.0)]
        for _ in range(cfg.pillars):
            for _try in range(_MAX_TRIES):
                r = _uniform(rand, PILLAR_RADIUS_RANGE)
                x, y = _uniform(rand, (-half + 1.5, half - 1.5)), _uniform(rand, (-3.0, 3.0))
                near_end = any(
                    math.hypot(x - e[0], y - e[1]) < r + cfg.robot_radius + PILLAR_CLEARANCE
                    for e in ends
                )
                if not near_end and all(
                    math.hypot(x - q[0], y - q[1]) >= r + q[2] + PILLAR_CLEARANCE for q in pillars
                ):
                    pillars.append((x, y, r))
                    break
            else:
                raise _Jam(f"pillars: cannot place {cfg.pillars} pillars in {scenario}")
    pos, goals, radii = [(-half, 0.0)], [(half, 0.0)], [cfg.robot_radius]

    def free(x: float, y: float, points: list[tuple[float, float]]) -> bool:
        return all(
            math.hypot(x - q[0], y - q[1]) >= r_new + ra + clear
            for q, ra in zip(points, radii, strict=True)
        ) and all(math.hypot(x - q[0], y - q[1]) >= r_new + q[2] + clear for q in pillars)

    def walker() -> tuple[float, float, float, float]:
        if scenario == "corridor":
            band = width / 2 - r_new - clear
            direction = 1.0 if rand() < 0.5 else -1.0
            px, py = _uniform(rand, (-half - 2, half + 2)), _uniform(rand, (-band, band))
            gx = direction * _uniform(rand, (half - 2.0, half + 4.0))
            return px, py, gx, _uniform(rand, (-band, band))
        if scenario == "doorway":
            box = ((1.0, half + 2.0), (-CROWD_HALF_WIDTH, CROWD_HALF_WIDTH))
            return (*(_uniform(rand, b) for b in box), *(_uniform(rand, b) for b in box))  # type: ignore[return-value]
        side = 1.0 if rand() < 0.5 else -1.0
        px, py = _uniform(rand, (-half, half)), side * _uniform(rand, (2.0, CROWD_HALF_WIDTH))
        return px, py, px + _uniform(rand, (-2.0, 2.0)), -py

    def stander(last: tuple[float, float] | None) -> tuple[float, float]:
        if last is not None and rand() < GROUP_PROB:
            a = rand() * math.pi * 2
            d = 2 * r_new + clear + rand() * GROUP_SPREAD
            return last[0] + d * math.cos(a), last[1] + d * math.sin(a)
        if scenario == "doorway":
            return _uniform(rand, (1.0, half + 2.0)), _uniform(
                rand, (-CROWD_HALF_WIDTH, CROWD_HALF_WIDTH)
            )
        return _uniform(rand, (-half, half)), _uniform(rand, (-CROWD_HALF_WIDTH, CROWD_HALF_WIDTH))

    v_prefs: list[float] = []
    last_standing: tuple[float, float] | None = None
    for _ in range(n):
        standing = scenario != "corridor" and rand() < cfg.standing_share
        for _try in range(_MAX_TRIES):
            if standing:
                px, py = stander(last_standing)
                gx, gy = px, py
            else:
                px, py, gx, gy = walker()
            if free(px, py, pos) and free(px, py, goals) and free(gx, gy, goals):
                break
        else:
            raise _Jam(f"obstacles: cannot place {n} obstacles in {scenario}")
        if standing:
            last_standing = (px, py)
        pos.append((px, py))
        goals.append((gx, gy))
        radii.append(r_new)
        v_prefs.append(0.0 if standing else cfg.obstacle_v_pref)
    c, s = math.cos(heading), math.sin(heading)

    def rot(x: float, y: float) -> tuple[float, float]:
        return (float(c * x - s * y), float(s * x + c * y))

    return Case(
        scenario=scenario,
        robot_start=rot(*pos[0]),
        robot_goal=rot(*goals[0]),
        obstacle_starts=tuple(rot(*p) for p in pos[1:]),
        obstacle_goals=tuple(rot(*g) for g in goals[1:]),
        obstacle_radii=tuple(radii[1:]),
        obstacle_v_pref=tuple(v_prefs),
        robot_radius=cfg.robot_radius,
        robot_v_pref=cfg.robot_v_pref,
        walls=tuple((*rot(w[0], w[1]), *rot(w[2], w[3])) for w in walls),
        pillars=tuple((*rot(p[0], p[1]), float(p[2])) for p in pillars),
        origin=origin,
    )


def case_rng(seed: int, split: str, index: int) -> np.random.Generator:
    """The generator of case ``index`` of ``split`` under ``seed`` (see the module docstring)."""
    if split not in SPLIT_IDS:
        raise ValueError(f"split: expected one of {list(SPLIT_IDS)}, got {split!r}")
    if int(seed) < 0 or int(index) < 0:
        raise ValueError(f"seed and index: expected >= 0, got seed {seed}, index {index}")
    return np.random.default_rng(np.random.SeedSequence([int(seed), SPLIT_IDS[split], int(index)]))


def make_cases(
    scenario: str = "circle-crossing",
    n_cases: int = 500,
    obstacles: ObstacleCount = 5,
    split: str = "test",
    seed: int = 0,
    *,
    start: int = 0,
    spawn: SpawnConfig | None = None,
    **options: float,
) -> list[Case]:
    """``n_cases`` reproducible cases (indices ``start .. start + n_cases - 1``) of one split.

    ``spawn`` and ``options`` as in :func:`sample_case` (``options`` replace single fields of
    ``spawn``). Same arguments, same cases; different splits never share a random stream
    (module docstring).
    """
    scenario = check_scenario(scenario)
    check_obstacles(obstacles)
    if int(n_cases) < 0:
        raise ValueError(f"n_cases: expected >= 0, got {n_cases}")
    cfg = SpawnConfig.build(spawn, **options)
    out = []
    for i in range(int(start), int(start) + int(n_cases)):
        rng = case_rng(seed, split, i)
        origin = {"seed": int(seed), "split": split, "index": i}
        out.append(sample_case(rng, scenario, obstacles, spawn=cfg, origin=origin))
    return out
