"""Frame conversions between MAVLink's NED and the planner's world frame (the only place they live).

* **Planner world frame** (docs/mavlink.md, Frames): 2D, right-handed, x = East, y = North, metres.
  The bridge anchors it on the vehicle's start: ``pos_world = start_world + (E, N) - start (E, N)``.
* **Local NED** (MAVLink ``MAV_FRAME_LOCAL_NED``): x = North, y = East, z = Down, metres, origin at
  the autopilot's EKF origin. Altitude above the origin is ``-z``.
* **Global** (``GLOBAL_POSITION_INT``, ``ADSB_VEHICLE``): WGS84 latitude / longitude in degrees.
  Converted to local NED around a reference point with the flat-earth (equirectangular)
  approximation, accurate to millimetres over the few hundred metres a bridge covers.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

#: WGS84 equatorial radius (m), the radius pymavlink and PX4 use for local projections.
EARTH_RADIUS_M = 6378137.0


def world_from_ned(vec_ned: Sequence[float] | np.ndarray) -> np.ndarray:
    """(north, east[, down]) -> planner (x = east, y = north); positions and velocities alike."""
    v = np.asarray(vec_ned, dtype=np.float64)
    if v.shape[-1] not in (2, 3):
        raise ValueError(f"vec_ned: expected a last axis of 2 or 3 (N, E[, D]), got {v.shape}")
    return np.stack([v[..., 1], v[..., 0]], axis=-1)


def ned_from_world(vec_world: Sequence[float] | np.ndarray, down: float = 0.0) -> np.ndarray:
    """Planner frame (x = east, y = north) -> (north, east, down) with the given down component."""
    v = np.asarray(vec_world, dtype=np.float64)
    if v.shape[-1] != 2:
        raise ValueError(f"vec_world: expected a last axis of 2 (x=E, y=N), got {v.shape}")
    d = np.broadcast_to(np.asarray(down, dtype=np.float64), v.shape[:-1])
    return np.stack([v[..., 1], v[..., 0], d], axis=-1)


class PlannerFrame:
    """Maps local NED to the planner frame anchored on the vehicle's start position.

    ``start_ned`` is where the vehicle was (north, east) when the flight began and ``start_world``
    the planner-frame point that position is called (default the origin, so a goal is relative to
    the start).
    """

    __slots__ = ("start_ned", "start_world")

    def __init__(
        self, *, start_ned: Sequence[float] | np.ndarray, start_world: Sequence[float] = (0.0, 0.0)
    ) -> None:
        self.start_ned = np.asarray(start_ned, dtype=np.float64)[:2].copy()
        self.start_world = np.asarray(start_world, dtype=np.float64).copy()
        if self.start_world.shape != (2,):
            raise ValueError(f"start_world: expected 2 numbers, got shape {self.start_world.shape}")

    def pos_world(self, pos_ned: Sequence[float] | np.ndarray) -> np.ndarray:
        """Local NED position(s) (N, E[, D]) -> planner-frame position(s) (x = E, y = N)."""
        p = np.asarray(pos_ned, dtype=np.float64)[..., :2] - self.start_ned
        return self.start_world + world_from_ned(p)

    def pos_ned(self, pos_world: Sequence[float] | np.ndarray, down: float = 0.0) -> np.ndarray:
        """Planner-frame position(s) -> local NED (N, E, D) with the given down component."""
        ne = ned_from_world(np.asarray(pos_world, dtype=np.float64) - self.start_world, down)
        ne[..., :2] += self.start_ned
        return ne


def ned_from_global(
    lat_deg: float, lon_deg: float, *, ref_lat_deg: float, ref_lon_deg: float
) -> tuple[float, float]:
    """WGS84 (lat, lon) -> (north, east) metres from the reference point (flat-earth)."""
    north = math.radians(lat_deg - ref_lat_deg) * EARTH_RADIUS_M
    east = (
        math.radians(lon_deg - ref_lon_deg) * EARTH_RADIUS_M * math.cos(math.radians(ref_lat_deg))
    )
    return north, east


def global_from_ned(
    north_m: float, east_m: float, *, ref_lat_deg: float, ref_lon_deg: float
) -> tuple[float, float]:
    """(north, east) metres from the reference point -> WGS84 (lat, lon) degrees (flat-earth)."""
    lat = ref_lat_deg + math.degrees(north_m / EARTH_RADIUS_M)
    lon = ref_lon_deg + math.degrees(
        east_m / (EARTH_RADIUS_M * math.cos(math.radians(ref_lat_deg)))
    )
    return lat, lon


def vel_ned_from_course(heading_deg: float, speed_m_s: float) -> tuple[float, float]:
    """ADS-B course over ground (degrees clockwise from North) and speed -> (v_north, v_east)."""
    h = math.radians(heading_deg)
    return speed_m_s * math.cos(h), speed_m_s * math.sin(h)


def course_from_vel_ned(v_north: float, v_east: float) -> tuple[float, float]:
    """(v_north, v_east) -> (course degrees in [0, 360) clockwise from North, speed m/s)."""
    return math.degrees(math.atan2(v_east, v_north)) % 360.0, math.hypot(v_north, v_east)
