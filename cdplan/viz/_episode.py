"""The episode log: what the viewer shows, records and re-loads (numpy only, no viser).

An :class:`Episode` holds one or more :class:`Track` s (one per planner; two in compare mode)
on the same case. A track is the list of :class:`Frame` s one robot went through, tick by tick,
with the obstacles as the simulator had them at that tick. World frame, metres, seconds, m/s;
``alt`` fields are heights above the ground plane (metres, up), 0 for the planar simulator and
the vehicles' altitude for live MAVLink flights.

The JSON layout (``format = "cdplan-episode"``, ``version = 1``) is what ``cdplan view
--record`` writes beside a ``.viser`` recording and what ``--load`` reads back::

    {"format": "cdplan-episode", "version": 1, "dt": 0.25, "gamma": 0.9,
     "case": {"scenario": ..., "obstacles": ..., "seed": ..., ...},
     "tracks": [{"name": ..., "goal": [x, y], "radius": r, "v_pref": v, "outcome": ...,
                 "frames": [{"t": s, "robot_pos": [x, y], "robot_vel": [vx, vy],
                             "robot_alt": z, "obstacles": [[px, py, vx, vy, r], ...],
                             "obstacles_alt": [z, ...] | null, "reward": r,
                             "perceived_pos": [x, y] | null}, ...]}, ...],
     "walls": [[x1, y1, x2, y2], ...], "pillars": [[x, y, r], ...]}

``walls`` and ``pillars`` are the case's static geometry (the geometry scenarios); they are
optional (left out when empty), so files written before them load unchanged. Frames hold only
the pedestrians; the viewer draws pillars as static cylinders from ``pillars``.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from cdplan.files import atomic_write_json
from cdplan.runtime import discount

FORMAT = "cdplan-episode"
VERSION = 1
#: Outcome of a track: still running, or how it ended (CrowdNav's three terminal events).
OUTCOMES = ("running", "success", "collision", "timeout")


def _vec(name: str, value: Any, n: int = 2) -> np.ndarray:
    arr = np.asarray(value, dtype=np.float64)
    if arr.shape != (n,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: expected {n} finite numbers, got {value!r}")
    return arr


@dataclass(frozen=True, slots=True)
class Frame:
    """One robot's world at one tick.

    ``reward`` is the reward of the step that *ended* at this frame (0 for the first frame);
    ``perceived_pos`` is the robot position the planner was given when it differs from the
    true one (a disturbance attack, paper eq. 9), else ``None``.
    """

    t: float
    robot_pos: np.ndarray
    robot_vel: np.ndarray
    obstacles: np.ndarray
    reward: float = 0.0
    perceived_pos: np.ndarray | None = None
    robot_alt: float = 0.0
    obstacles_alt: np.ndarray | None = None
    #: The simulator's smallest swept surface distance (m) *so far* in the episode, if known.
    min_distance_so_far: float | None = None

    @classmethod
    def create(
        cls,
        *,
        t: float,
        robot_pos: Any,
        robot_vel: Any,
        obstacles: Any = None,
        reward: float = 0.0,
        perceived_pos: Any = None,
        robot_alt: float = 0.0,
        obstacles_alt: Any = None,
        min_distance_so_far: float | None = None,
    ) -> Frame:
        """Validate and build a frame; raises ``ValueError`` naming the bad field."""
        if obstacles is None:
            obst = np.zeros((0, 5))
        else:
            obst = np.asarray(obstacles, dtype=np.float64)
            if obst.size == 0:
                obst = obst.reshape(0, 5)
        if obst.ndim != 2 or obst.shape[1] != 5:
            raise ValueError(f"obstacles: expected shape (n, 5), got {obst.shape}")
        if not np.all(np.isfinite(obst)):
            raise ValueError("obstacles: expected finite values (NaN or inf found)")
        alt = None
        if obstacles_alt is not None:
            alt = np.asarray(obstacles_alt, dtype=np.float64)
            if alt.shape != (obst.shape[0],):
                raise ValueError(
                    f"obstacles_alt: expected shape ({obst.shape[0]},), got {alt.shape}"
                )
        if not math.isfinite(float(t)):
            raise ValueError(f"t: expected a finite time in seconds, got {t}")
        return cls(
            t=float(t),
            robot_pos=_vec("robot_pos", robot_pos),
            robot_vel=_vec("robot_vel", robot_vel),
            obstacles=obst,
            reward=float(reward),
            perceived_pos=None if perceived_pos is None else _vec("perceived_pos", perceived_pos),
            robot_alt=float(robot_alt),
            obstacles_alt=alt,
            min_distance_so_far=None if min_distance_so_far is None else float(min_distance_so_far),
        )

    def min_distance(self, robot_radius: float) -> float:
        """Smallest surface-to-surface distance (m) from the robot to an obstacle; inf if none."""
        if self.obstacles.shape[0] == 0:
            return math.inf
        d = np.linalg.norm(self.obstacles[:, :2] - self.robot_pos, axis=1)
        return float(np.min(d - self.obstacles[:, 4] - robot_radius))

    def to_json(self) -> dict[str, Any]:
        return {
            "t": self.t,
            "robot_pos": self.robot_pos.tolist(),
            "robot_vel": self.robot_vel.tolist(),
            "robot_alt": self.robot_alt,
            "obstacles": self.obstacles.tolist(),
            "obstacles_alt": None if self.obstacles_alt is None else self.obstacles_alt.tolist(),
            "reward": self.reward,
            "perceived_pos": None if self.perceived_pos is None else self.perceived_pos.tolist(),
            "min_distance_so_far": _finite_or_none(self.min_distance_so_far),
        }

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> Frame:
        try:
            return cls.create(
                t=data["t"],
                robot_pos=data["robot_pos"],
                robot_vel=data["robot_vel"],
                obstacles=data.get("obstacles"),
                reward=data.get("reward", 0.0),
                perceived_pos=data.get("perceived_pos"),
                robot_alt=data.get("robot_alt", 0.0),
                obstacles_alt=data.get("obstacles_alt"),
                min_distance_so_far=data.get("min_distance_so_far"),
            )
        except KeyError as exc:
            raise ValueError(f"frame: missing key {exc.args[0]!r}") from exc


@dataclass(frozen=True, slots=True)
class TrackMetrics:
    """The metrics panel of one track (CrowdNav's per-episode quantities)."""

    outcome: str
    time_s: float
    min_distance_m: float
    discounted_reward: float


@dataclass(slots=True)
class Track:
    """One robot (one planner) on the episode's case: its constants and its frames."""

    name: str
    goal: np.ndarray
    radius: float
    v_pref: float
    frames: list[Frame] = field(default_factory=list)
    outcome: str = "running"

    def __post_init__(self) -> None:
        self.goal = _vec("goal", self.goal)
        if not (self.radius >= 0 and math.isfinite(self.radius)):
            raise ValueError(f"radius: expected a finite value >= 0, got {self.radius}")
        if not (self.v_pref >= 0 and math.isfinite(self.v_pref)):
            raise ValueError(f"v_pref: expected a finite value >= 0, got {self.v_pref}")
        if self.outcome not in OUTCOMES:
            raise ValueError(f"outcome: expected one of {OUTCOMES}, got {self.outcome!r}")

    @property
    def done(self) -> bool:
        return self.outcome != "running"

    def frame(self, index: int) -> Frame:
        """The frame at tick ``index``, clamped to the last one (a finished robot stays put)."""
        if not self.frames:
            raise ValueError(f"track {self.name!r}: has no frames")
        return self.frames[min(max(int(index), 0), len(self.frames) - 1)]

    def metrics(self, *, gamma: float, dt: float, upto: int | None = None) -> TrackMetrics:
        """Metrics over frames ``0..upto`` (all frames when ``None``).

        Discounted reward is CrowdNav's ``sum_k gamma^(k * dt * v_pref) * r_k`` over the step
        rewards ``r_0, r_1, ...`` (the reward stored in frames 1, 2, ...). Minimum distance is
        the simulator's swept minimum when the frames carry it (``min_distance_so_far``), else
        the smallest surface distance to any obstacle over the frames (sampled at ticks).
        The outcome is the track's outcome only once ``upto`` reaches its last frame.
        """
        last = len(self.frames) - 1 if upto is None else min(int(upto), len(self.frames) - 1)
        frames = self.frames[: last + 1]
        rewards = [f.reward for f in frames[1:]]
        disc = sum(discount(gamma, k * dt, self.v_pref) * r for k, r in enumerate(rewards) if r)
        if frames and frames[-1].min_distance_so_far is not None:
            dmin = frames[-1].min_distance_so_far
        else:
            dmin = min((f.min_distance(self.radius) for f in frames), default=math.inf)
        outcome = self.outcome if last == len(self.frames) - 1 else "running"
        return TrackMetrics(
            outcome=outcome,
            time_s=frames[-1].t if frames else 0.0,
            min_distance_m=dmin,
            discounted_reward=float(disc),
        )

    def to_json(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "goal": self.goal.tolist(),
            "radius": self.radius,
            "v_pref": self.v_pref,
            "outcome": self.outcome,
            "frames": [f.to_json() for f in self.frames],
        }

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> Track:
        try:
            return cls(
                name=str(data["name"]),
                goal=data["goal"],
                radius=float(data["radius"]),
                v_pref=float(data["v_pref"]),
                frames=[Frame.from_json(f) for f in data["frames"]],
                outcome=str(data.get("outcome", "running")),
            )
        except KeyError as exc:
            raise ValueError(f"track: missing key {exc.args[0]!r}") from exc


@dataclass(slots=True)
class Episode:
    """Tracks on one case, sampled every ``dt`` seconds; ``case`` describes how it was made."""

    dt: float
    tracks: list[Track]
    case: dict[str, Any] = field(default_factory=dict)
    gamma: float = 0.9
    #: Static wall segments (m, 4: x1, y1, x2, y2) and pillars (k, 3: x, y, r), metres.
    walls: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))
    pillars: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))

    def __post_init__(self) -> None:
        if not (self.dt > 0 and math.isfinite(self.dt)):
            raise ValueError(f"dt: expected a finite time step > 0 s, got {self.dt}")
        if not self.tracks:
            raise ValueError("tracks: expected at least one track, got none")
        self.walls = _static_rows("walls", self.walls, 4)
        self.pillars = _static_rows("pillars", self.pillars, 3)

    @property
    def n_ticks(self) -> int:
        """Number of frames of the longest track (ticks 0..n_ticks-1 can be shown)."""
        return max(len(t.frames) for t in self.tracks)

    @property
    def done(self) -> bool:
        return all(t.done for t in self.tracks)

    def to_json(self) -> dict[str, Any]:
        return {
            "format": FORMAT,
            "version": VERSION,
            "dt": self.dt,
            "gamma": self.gamma,
            "case": dict(self.case),
            "tracks": [t.to_json() for t in self.tracks],
            **({"walls": self.walls.tolist()} if self.walls.shape[0] else {}),
            **({"pillars": self.pillars.tolist()} if self.pillars.shape[0] else {}),
        }

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> Episode:
        if not isinstance(data, Mapping) or data.get("format") != FORMAT:
            got = data.get("format") if isinstance(data, Mapping) else type(data).__name__
            raise ValueError(f"episode: expected format {FORMAT!r}, got {got!r}")
        if data.get("version") != VERSION:
            raise ValueError(
                f"episode: expected version {VERSION}, got {data.get('version')!r}"
                " (written by a different cdplan)"
            )
        try:
            return cls(
                dt=float(data["dt"]),
                tracks=[Track.from_json(t) for t in data["tracks"]],
                case=dict(data.get("case", {})),
                gamma=float(data.get("gamma", 0.9)),
                walls=data.get("walls", np.zeros((0, 4))),
                pillars=data.get("pillars", np.zeros((0, 3))),
            )
        except KeyError as exc:
            raise ValueError(f"episode: missing key {exc.args[0]!r}") from exc

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the JSON log atomically (:func:`cdplan.files.atomic_write_json`)."""
        return atomic_write_json(path, self.to_json(), indent=None)

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> Episode:
        p = Path(path)
        if not p.is_file():
            raise ValueError(f"episode file: {str(p)!r} does not exist")
        try:
            data = json.loads(p.read_text())
        except (UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise ValueError(f"episode file: {str(p)!r} is not a JSON episode log ({exc})") from exc
        return cls.from_json(data)


def _static_rows(name: str, value: Any, width: int) -> np.ndarray:
    """``value`` as a finite (n, width) float64 array; ``ValueError`` naming ``name``."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(
            f"{name}: expected an (n, {width}) array of numbers, got {value!r}"
        ) from exc
    if arr.size == 0:
        arr = arr.reshape(0, width)
    if arr.ndim != 2 or arr.shape[1] != width:
        raise ValueError(f"{name}: expected shape (n, {width}), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: expected finite values (NaN or inf found)")
    return arr


def _finite_or_none(x: float | None) -> float | None:
    """JSON has no inf: an unknown or infinite distance (no obstacles) is stored as null."""
    return None if x is None or not math.isfinite(x) else float(x)
