"""The planner's output for one robot and one tick."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, slots=True)
class Command:
    """A velocity command.

    ``velocity``: world-frame velocity (m/s), shape (2,), float64, read-only; it is exactly the
    velocity of action ``action`` in the 81-action set scaled by the observation's ``v_pref``.
    ``action``: the index in [0, 81) (0 = stop). ``q``: the 81 action values (float32, read-only)
    when asked for with ``return_q=True``, else ``None``; ``action`` is their argmax, except in a
    graph with a safety layer (``spec.safety_horizon_s``), where it is the best-q action that
    keeps clear of every obstacle for the horizon, or with a tie-break
    (``spec.safety_q_tolerance`` > 0) the clear action most toward the goal among those within
    that tolerance of the best clear q (docs/runtime.md, "Safety layer").
    ``reached``: the robot is within the goal tolerance of the goal
    (:func:`cdplan.runtime.goal_reached`); the command is then the stop action (zero velocity)
    and the graph was not run.
    """

    velocity: np.ndarray
    action: int
    q: np.ndarray | None = None
    reached: bool = False
