"""Test cases: the initial configuration of one episode, and seeded case sets.

A :class:`Case` is everything an episode starts from: the robot's start and goal, each obstacle's
start, goal, radius and preferred speed. The env replays one with
``env.reset(options={"case": case})``; :func:`make_cases` builds the paper's "test cases".

Spawning follows CrowdNav's ``CrowdSim`` exactly (``generate_circle_crossing_human`` and
``generate_square_crossing_human``); the robot always starts at ``(0, -circle_radius)`` with goal
``(0, circle_radius)``, in both arena scenarios. The *long-route* scenario (not CrowdNav's) puts
``route_patches`` circle-crossing patches along a ``route_length`` route with a random heading
(:func:`sample_case`). The spawn parameters are one :class:`SpawnConfig`.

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


def _pair(x: Any) -> tuple[float, float]:
    return (float(x[0]), float(x[1]))


#: Route lengths the long-route scenario accepts (m, inclusive).
ROUTE_LENGTH_RANGE = (20.0, 200.0)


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

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == "route_patches":
                ok = isinstance(value, (int, np.integer)) and not isinstance(value, bool)
                if not ok or value < 1:
                    raise ValueError(f"route_patches: expected an int >= 1, got {value!r}")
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
    obstacle. Build arrays with :meth:`obstacle_arrays`; serialise with :meth:`to_dict`.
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
        if not all(math.isfinite(v) for v in vals):
            raise ValueError("case: expected finite numbers (NaN or inf found)")
        if self.robot_radius < 0 or any(r < 0 for r in self.obstacle_radii):
            raise ValueError("case: radii must be >= 0")
        if self.robot_v_pref < 0 or any(v < 0 for v in self.obstacle_v_pref):
            raise ValueError("case: v_pref must be >= 0")

    @property
    def n_obstacles(self) -> int:
        """Number of obstacles in the case."""
        return len(self.obstacle_starts)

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
        """JSON-ready dict (lists of floats); inverse of :meth:`from_dict`."""
        return {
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
    """
    scenario = check_scenario(scenario)
    low, high = check_obstacles(obstacles)
    cfg = SpawnConfig.build(spawn, **options)
    n = low if low == high else int(rng.integers(low, high + 1))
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
        raise ValueError(f"obstacles: cannot place {n} obstacles in {scenario}")

    def square_crossing() -> tuple[float, float, float, float]:
        sign = -1.0 if rand() > 0.5 else 1.0
        width = cfg.square_width
        for _try in range(_MAX_TRIES):
            px = rand() * width * 0.5 * sign
            py = (rand() - 0.5) * width
            if clear_of(px, py, pos):
                break
        else:
            raise ValueError(f"obstacles: cannot place {n} obstacles in {scenario}")
        for _try in range(_MAX_TRIES):
            gx = rand() * width * 0.5 * -sign
            gy = (rand() - 0.5) * width
            if clear_of(gx, gy, goals):
                return px, py, gx, gy
        raise ValueError(f"obstacles: cannot place {n} obstacle goals in {scenario}")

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
