"""The last line of defence before a velocity leaves the bridge: finite and within limits.

Every setpoint the bridge sends passes through :func:`safe_velocity_ned`; NaN or inf anywhere
turns the command into a hover (zero velocity), and the speed is clamped to the configured limit
(horizontal and vertical separately, then the 3D norm), so no planner output can exceed it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np


def safe_velocity_ned(
    vel_ned: Sequence[float] | np.ndarray,
    *,
    max_speed: float,
    max_vertical_speed: float,
) -> tuple[np.ndarray, bool]:
    """Clamp a (north, east, down) velocity; returns ``(velocity, changed)``.

    ``changed`` is True when the input was non-finite (-> zeros) or had to be clamped.
    Limits are m/s and must be finite and > 0.
    """
    if not (math.isfinite(max_speed) and max_speed > 0):
        raise ValueError(f"max_speed: expected a finite value > 0, got {max_speed}")
    if not (math.isfinite(max_vertical_speed) and max_vertical_speed > 0):
        raise ValueError(
            f"max_vertical_speed: expected a finite value > 0, got {max_vertical_speed}"
        )
    try:
        v = np.asarray(vel_ned, dtype=np.float64).reshape(3).copy()
    except (TypeError, ValueError):
        return np.zeros(3), True
    if not np.all(np.isfinite(v)):
        return np.zeros(3), True
    changed = False
    h = math.hypot(v[0], v[1])
    if h > max_speed:
        # a tiny margin so float rounding can never put the result a hair above the limit
        v[:2] *= max_speed / h * (1.0 - 1e-12)
        changed = True
    if abs(v[2]) > max_vertical_speed:
        v[2] = math.copysign(max_vertical_speed, v[2])
        changed = True
    n = float(np.linalg.norm(v))
    if n > max_speed:
        v *= max_speed / n * (1.0 - 1e-12)
        changed = True
    return v, changed


def altitude_hold_vz(
    down_m: float, *, altitude_m: float, gain: float, max_vertical_speed: float
) -> float:
    """Down velocity (m/s) that steers ``down`` toward ``-altitude`` (proportional, clamped)."""
    vz = gain * (-altitude_m - down_m)
    return float(np.clip(vz, -max_vertical_speed, max_vertical_speed))


def exceeds_limit(vel_ned: Sequence[float] | np.ndarray, *, max_speed: float) -> bool:
    """Non-finite, or horizontally faster than ``max_speed`` (m/s): what the report counts as a
    clamped setpoint (trimming the altitude hold to fit the 3D limit is routine, not counted)."""
    v = np.asarray(vel_ned, dtype=np.float64)
    if not np.all(np.isfinite(v)):
        return True
    return bool(math.hypot(v[0], v[1]) > max_speed * (1 + 1e-6))
