"""Test cases: the initial configuration of one episode, and seeded case sets.

A :class:`Case` is everything an episode starts from: the robot's start and goal, each obstacle's
start, goal, radius and preferred speed. The env replays one with
``env.reset(options={"case": case})``; :func:`make_cases` builds the paper's "test cases".

Spawning follows CrowdNav's ``CrowdSim`` exactly (``generate_circle_crossing_human`` and
``generate_square_crossing_human``); the robot always starts at ``(0, -circle_radius)`` with goal
``(0, circle_radius)``, in both scenarios.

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
from dataclasses import dataclass, field
from typing import Any

import numpy as np

SCENARIOS = ("circle-crossing", "square-crossing")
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
    robot_radius: float = 0.3,
    robot_v_pref: float = 1.0,
    obstacle_radius: float = 0.3,
    obstacle_v_pref: float = 1.0,
    circle_radius: float = 4.0,
    square_width: float = 10.0,
    discomfort_dist: float = 0.2,
    origin: dict[str, Any] | None = None,
) -> Case:
    """Draw one case from ``rng`` with CrowdNav's spawning rules.

    circle-crossing: angle ``U[0, 2pi)``, ``p = R (cos, sin) + (U - 0.5) * v_pref`` per axis,
    rejected when closer than ``r_i + r_j + discomfort_dist`` to any placed agent's position or
    goal (robot included); goal ``-p``. square-crossing: side ``sign = -1 if U > 0.5 else 1``,
    ``px = U * W/2 * sign``, ``py = (U - 0.5) * W`` rejected against placed positions, then
    ``gx = U * W/2 * -sign``, ``gy = (U - 0.5) * W`` rejected against placed goals.
    """
    scenario = check_scenario(scenario)
    low, high = check_obstacles(obstacles)
    n = low if low == high else int(rng.integers(low, high + 1))
    robot_start = (0.0, -float(circle_radius))
    robot_goal = (0.0, float(circle_radius))
    # Placed agents: positions, goals, radii (robot first, as CrowdNav's [self.robot] + humans).
    pos = [robot_start]
    goals = [robot_goal]
    radii = [float(robot_radius)]
    r_new = float(obstacle_radius)
    rand = rng.random

    def clear_of(x: float, y: float, points: list[tuple[float, float]]) -> bool:
        """No placed agent's point closer than ``r_i + r_j + discomfort_dist`` to (x, y)."""
        return not any(
            math.hypot(x - q[0], y - q[1]) < r_new + ra + discomfort_dist
            for q, ra in zip(points, radii, strict=True)
        )

    for _ in range(n):
        if scenario == "circle-crossing":
            for _try in range(_MAX_TRIES):
                angle = rand() * math.pi * 2
                px = circle_radius * math.cos(angle) + (rand() - 0.5) * obstacle_v_pref
                py = circle_radius * math.sin(angle) + (rand() - 0.5) * obstacle_v_pref
                if clear_of(px, py, pos) and clear_of(px, py, goals):
                    break
            else:
                raise ValueError(f"obstacles: cannot place {n} obstacles in {scenario}")
            gx, gy = -px, -py
        else:
            sign = -1.0 if rand() > 0.5 else 1.0
            for _try in range(_MAX_TRIES):
                px = rand() * square_width * 0.5 * sign
                py = (rand() - 0.5) * square_width
                if clear_of(px, py, pos):
                    break
            else:
                raise ValueError(f"obstacles: cannot place {n} obstacles in {scenario}")
            for _try in range(_MAX_TRIES):
                gx = rand() * square_width * 0.5 * -sign
                gy = (rand() - 0.5) * square_width
                if clear_of(gx, gy, goals):
                    break
            else:
                raise ValueError(f"obstacles: cannot place {n} obstacle goals in {scenario}")
        pos.append((float(px), float(py)))
        goals.append((float(gx), float(gy)))
        radii.append(r_new)
    return Case(
        scenario=scenario,
        robot_start=robot_start,
        robot_goal=robot_goal,
        obstacle_starts=tuple(pos[1:]),
        obstacle_goals=tuple(goals[1:]),
        obstacle_radii=tuple(radii[1:]),
        obstacle_v_pref=(float(obstacle_v_pref),) * n,
        robot_radius=float(robot_radius),
        robot_v_pref=float(robot_v_pref),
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
    **params: float,
) -> list[Case]:
    """``n_cases`` reproducible cases (indices ``start .. start + n_cases - 1``) of one split.

    ``params`` are :func:`sample_case`'s keyword options (radii, v_pref, circle_radius,
    square_width, discomfort_dist). Same arguments, same cases; different splits never share a
    random stream (module docstring).
    """
    scenario = check_scenario(scenario)
    check_obstacles(obstacles)
    if int(n_cases) < 0:
        raise ValueError(f"n_cases: expected >= 0, got {n_cases}")
    out = []
    for i in range(int(start), int(start) + int(n_cases)):
        rng = case_rng(seed, split, i)
        origin = {"seed": int(seed), "split": split, "index": i}
        out.append(sample_case(rng, scenario, obstacles, origin=origin, **params))
    return out
