"""The flight report: outcome, timing, separation, setpoint rate, tick jitter, trajectory CSV.

Outcomes: ``reached`` (within the goal tolerance), ``collision`` (reached or not, the separation
between our vehicle and a reported obstacle went below zero at some tick), ``timeout`` (time limit
hit) and ``aborted`` (heartbeat lost, vehicle refused or left the mode, Ctrl-C, setup failed).
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from cdplan.files import atomic_write

OUTCOMES = ("reached", "collision", "timeout", "aborted")
#: Exit code of ``cdplan mavlink`` per outcome.
EXIT_CODES = {"reached": 0, "collision": 1, "timeout": 1, "aborted": 3}

TRAJECTORY_COLUMNS = (
    "t_s",
    "body",
    "id",
    "x_m",
    "y_m",
    "vx_m_s",
    "vy_m_s",
    "altitude_m",
    "radius_m",
)


@dataclass
class FlightReport:
    """What one flight did. Times in seconds, distances in metres, planner frame (x = E, y = N)."""

    outcome: str
    reason: str
    flavor: str
    planner: str
    start_world: list[float]
    goal_world: list[float]
    altitude_m: float
    flight_time_s: float  # first planner tick to the last (goal, timeout or abort)
    total_time_s: float  # connect to end, setup included
    min_separation_m: float | None  # centre distance minus both radii; None = no obstacle seen
    final_distance_to_goal_m: float | None
    path_length_m: float
    ticks: int
    tick_dt_s: float
    setpoint_rate_hz: float  # setpoints sent per second during the planning phase
    tick_period_mean_s: float | None
    tick_jitter_s: float | None  # standard deviation of the tick period
    tick_period_max_s: float | None
    hover_ticks: int  # ticks that sent a hover because of a fail-safe
    planner_errors: int
    stale_position_ticks: int
    clamped_setpoints: int
    obstacles_seen: int
    signed: bool
    trajectory_csv: str | None = None
    events: list[str] = field(default_factory=list)

    @property
    def exit_code(self) -> int:
        return EXIT_CODES[self.outcome]

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["exit_code"] = self.exit_code
        return d

    def to_text(self) -> str:
        """The human-readable report printed at the end of ``cdplan mavlink``."""

        def f(x: float | None, unit: str, digits: int = 2) -> str:
            return "n/a" if x is None else f"{x:.{digits}f} {unit}"

        signed = ", signed" if self.signed else ""
        lines = [
            f"flight report ({self.flavor}, planner {self.planner}{signed})",
            f"  outcome            {self.outcome}  ({self.reason})",
            f"  start -> goal      ({self.start_world[0]:.2f}, {self.start_world[1]:.2f}) -> "
            f"({self.goal_world[0]:.2f}, {self.goal_world[1]:.2f}) m at {self.altitude_m:.1f} m",
            f"  flight time        {f(self.flight_time_s, 's')} "
            f"(total {f(self.total_time_s, 's')})",
            f"  min separation     {f(self.min_separation_m, 'm')} over "
            f"{self.obstacles_seen} obstacle(s)",
            f"  distance to goal   {f(self.final_distance_to_goal_m, 'm')}; "
            f"path {f(self.path_length_m, 'm')}",
            f"  ticks              {self.ticks} at dt {self.tick_dt_s:.3f} s; setpoints "
            f"{self.setpoint_rate_hz:.1f} Hz",
            f"  tick period        mean {f(self.tick_period_mean_s, 's', 4)}, jitter (std) "
            f"{f(self.tick_jitter_s, 's', 4)}, max {f(self.tick_period_max_s, 's', 4)}",
            f"  fail-safe          {self.hover_ticks} hover ticks, "
            f"{self.stale_position_ticks} stale, "
            f"{self.planner_errors} planner errors, {self.clamped_setpoints} clamped",
        ]
        if self.trajectory_csv:
            lines.append(f"  trajectory         {self.trajectory_csv}")
        for e in self.events:
            lines.append(f"  event              {e}")
        return "\n".join(lines)


def tick_statistics(stamps: list[float]) -> tuple[float | None, float | None, float | None]:
    """(mean, std, max) of the intervals between tick start times; None with < 3 ticks."""
    if len(stamps) < 3:
        return None, None, None
    d = np.diff(np.asarray(stamps, dtype=np.float64))
    return float(d.mean()), float(d.std()), float(d.max())


def write_report_json(report: FlightReport, path: str | os.PathLike[str]) -> None:
    def clean(x: Any) -> Any:
        if isinstance(x, float) and not math.isfinite(x):
            return None
        return x

    d = {k: clean(v) for k, v in report.to_dict().items()}
    atomic_write(path, json.dumps(d, indent=2) + "\n")


def write_trajectory_csv(rows: list[tuple], path: str | os.PathLike[str]) -> None:
    """Rows of :data:`TRAJECTORY_COLUMNS`: own vehicle ``body=own``, obstacles ``body=obstacle``."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(TRAJECTORY_COLUMNS)
    for r in rows:
        w.writerow([f"{v:.4f}" if isinstance(v, float) else v for v in r])
    atomic_write(path, buf.getvalue())
