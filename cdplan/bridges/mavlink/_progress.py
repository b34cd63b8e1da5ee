"""Progress lines during a flight: an ``on_tick`` hook that prints about once a second.

``cdplan mavlink`` writes them to stderr (the report goes to stdout) unless ``--quiet``::

    cdplan mavlink: t=  6.2s plan  pos (+0.03, -1.48) m  alt 2.00 m  5.48 m to goal  0.98 m/s
    min sep 0.61 m                                                  (one line, wrapped here)

A line is also printed whenever the phase changes (setup, climb, plan, hover).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ._flight_log import TickState


class ProgressPrinter:
    """``on_tick`` hook: one line per ``every_s`` seconds of flight time, and per phase change."""

    def __init__(
        self, *, write: Callable[[str], None], every_s: float = 1.0, prefix: str = ""
    ) -> None:
        if not every_s > 0:
            raise ValueError(f"every_s: expected > 0, got {every_s!r}")
        self.write = write
        self.every_s = float(every_s)
        self.prefix = prefix
        self._last_t: float | None = None
        self._last_phase: str | None = None

    def __call__(self, state: TickState) -> None:
        due = self._last_t is None or state.t_s - self._last_t >= self.every_s - 1e-9
        if not due and state.phase == self._last_phase:
            return
        self._last_t, self._last_phase = state.t_s, state.phase
        self.write(self.prefix + format_progress(state))


def format_progress(state: TickState) -> str:
    """Phase, position (planner frame), altitude, distance to goal, speed, min separation."""
    x, y = (float(v) + 0.0 for v in state.pos_world)  # + 0.0: no "-0.00"
    dist = float(np.hypot(*(np.asarray(state.goal_world) - state.pos_world)))
    speed = float(np.hypot(*state.vel_world))
    sep = "-" if state.min_separation_m is None else f"{state.min_separation_m:.2f} m"
    return (
        f"t={state.t_s:5.1f}s {state.phase:<5} pos ({x:+.2f}, {y:+.2f}) m  alt "
        f"{state.altitude_m + 0.0:.2f} m  {dist:.2f} m to goal  {speed:.2f} m/s  min sep {sep}"
    )
