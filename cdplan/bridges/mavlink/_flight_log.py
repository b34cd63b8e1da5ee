"""What a flight records tick by tick: typed trajectory rows, fail-safe counters, events, and
the :class:`~cdplan.bridges.mavlink._report.FlightReport` built from them at the end.

Planner frame (x = East, y = North), metres, seconds since the flight's start.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import astuple, dataclass, field

import numpy as np

from ._report import FlightReport, tick_statistics, write_trajectory_csv


@dataclass(frozen=True)
class TickState:
    """What one tick saw and did, for ``on_tick`` hooks (the viewer). Planner frame, metres.

    ``obstacles_world`` is (n, 5): px, py, vx, vy, radius. ``velocity_world`` is the horizontal
    command sent (after the fail-safes), ``phase`` one of setup / climb / plan / hover / land.
    """

    t_s: float
    phase: str
    pos_world: np.ndarray
    vel_world: np.ndarray
    altitude_m: float
    goal_world: np.ndarray
    obstacles_world: np.ndarray
    velocity_world: np.ndarray
    min_separation_m: float | None


@dataclass(frozen=True, slots=True)
class TrajectoryRow:
    """One body at one tick: the columns of ``--trajectory`` (``TRAJECTORY_COLUMNS``)."""

    t_s: float
    body: str  # "own" or "obstacle"
    id: int  # our system id, or the obstacle's index in that tick
    x_m: float
    y_m: float
    vx_m_s: float
    vy_m_s: float
    altitude_m: float
    radius_m: float

    @classmethod
    def of(
        cls, t: float, body: str, ident: int, state: Sequence[float], altitude: float, radius: float
    ) -> TrajectoryRow:
        """The row of one body; ``state`` is x, y, vx, vy (planner frame, m and m/s)."""
        x, y, vx, vy = (float(v) for v in state)
        return cls(t, body, ident, x, y, vx, vy, float(altitude), float(radius))


@dataclass
class FlightLog:
    """Counters and rows of one flight. ``keep_rows``: keep every row for the CSV (otherwise
    only the path length is accumulated, so a long flight does not grow memory)."""

    keep_rows: bool = False
    sent: int = 0  # setpoints sent
    clamped: int = 0
    hover_ticks: int = 0
    stale_ticks: int = 0
    planner_errors: int = 0
    min_separation_m: float | None = None
    obstacle_keys: set[str] = field(default_factory=set)
    rows: list[TrajectoryRow] = field(default_factory=list)
    events: list[str] = field(default_factory=list)
    tick_stamps: list[float] = field(default_factory=list)  # planning ticks, clock seconds
    path_length_m: float = 0.0
    plan_start: tuple[float, int] | None = None  # (clock s, setpoints sent) when planning began
    plan_end: tuple[float, int] | None = None
    _last_own: tuple[float, float] | None = None

    def record(self, own: TrajectoryRow, obstacles: list[TrajectoryRow]) -> None:
        """One planning tick: our row and the obstacles' rows."""
        if self._last_own is not None:
            self.path_length_m += float(
                np.hypot(own.x_m - self._last_own[0], own.y_m - self._last_own[1])
            )
        self._last_own = (own.x_m, own.y_m)
        if self.keep_rows:
            self.rows.append(own)
            self.rows.extend(obstacles)

    def separation(self, own_xy: np.ndarray, own_radius: float, obstacles_w: np.ndarray) -> None:
        """Fold in this tick's minimum separation (centre distance minus both radii, m)."""
        if len(obstacles_w) == 0:
            return
        d = np.hypot(*(obstacles_w[:, :2] - own_xy).T) - obstacles_w[:, 4] - own_radius
        sep = float(np.min(d))
        self.min_separation_m = (
            sep if self.min_separation_m is None else min(self.min_separation_m, sep)
        )

    def write_csv(self, path: str) -> None:
        write_trajectory_csv([astuple(r) for r in self.rows], path)

    def report(
        self,
        *,
        outcome: str,
        reason: str,
        end: float,
        total_time_s: float,
        final_distance_to_goal_m: float | None,
        csv_path: str | None,
        **fields: object,
    ) -> FlightReport:
        """The report; ``fields`` are the configuration echoes (flavor, planner, goal...)."""
        sep = self.min_separation_m
        if outcome in ("reached", "timeout") and sep is not None and sep < 0:
            outcome, reason = "collision", f"{reason}, but the separation fell to {sep:.2f} m"
        flight_time, n_sent = 0.0, 0
        if self.plan_start is not None:
            t1, sent1 = self.plan_end or (end, self.sent)
            flight_time, n_sent = t1 - self.plan_start[0], sent1 - self.plan_start[1]
        mean, std, mx = tick_statistics(self.tick_stamps)
        return FlightReport(
            outcome=outcome,
            reason=reason,
            flight_time_s=float(flight_time),
            total_time_s=float(total_time_s),
            min_separation_m=sep,
            final_distance_to_goal_m=final_distance_to_goal_m,
            path_length_m=self.path_length_m,
            ticks=len(self.tick_stamps),
            setpoint_rate_hz=float(n_sent / flight_time) if flight_time > 0 else 0.0,
            tick_period_mean_s=mean,
            tick_jitter_s=std,
            tick_period_max_s=mx,
            hover_ticks=self.hover_ticks,
            planner_errors=self.planner_errors,
            stale_position_ticks=self.stale_ticks,
            clamped_setpoints=self.clamped,
            obstacles_seen=len(self.obstacle_keys),
            trajectory_csv=csv_path,
            events=list(self.events),
            **fields,  # type: ignore[arg-type]
        )
