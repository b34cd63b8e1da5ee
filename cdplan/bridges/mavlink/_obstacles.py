"""Obstacles the bridge sees: other MAVLink systems (one system id each) and ADS-B traffic.

Sources, all in local NED of *our* vehicle:

* ``LOCAL_POSITION_NED`` from a configured obstacle system id. Taken as sharing our EKF origin
  (a swarm with a common origin, as the mock and multi-vehicle SITL set it up); use
  ``GLOBAL_POSITION_INT`` where origins differ.
* ``GLOBAL_POSITION_INT`` from a configured obstacle system id, projected around our own origin
  (known once our own GLOBAL_POSITION_INT and LOCAL_POSITION_NED have both arrived).
* ``ADSB_VEHICLE`` relayed by a configured traffic source (by default our own autopilot), one
  track per ICAO address, altitude compared above our home.

Messages from any other system id never reach this class (the bridge filters them), and a track
not refreshed within ``timeout_s`` is dropped. Radii come from configuration: MAVLink carries none.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ._frames import PlannerFrame, ned_from_global, vel_ned_from_course, world_from_ned
from ._messages import AdsbVehicle, GlobalPositionInt, LocalPositionNed


@dataclass(slots=True)
class Track:
    """One obstacle as last reported: local NED (m, m/s) and its configured radius (m)."""

    key: str  # "sys<id>" or "adsb<icao>"
    pos_ned: np.ndarray  # (3,) north, east, down
    vel_ned: np.ndarray  # (3,)
    radius: float
    stamp: float  # our monotonic clock (s) at reception
    source: str  # "local", "global" or "adsb"


class ObstacleTracker:
    """Latest state of every obstacle, keyed by system id or ICAO address."""

    def __init__(
        self,
        *,
        radius: float = 0.3,
        traffic_radius: float = 0.3,
        timeout_s: float = 2.0,
        vertical_band_m: float | None = None,
    ) -> None:
        for name, v in (("radius", radius), ("traffic_radius", traffic_radius)):
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"{name}: expected a finite value >= 0, got {v}")
        if not (math.isfinite(timeout_s) and timeout_s > 0):
            raise ValueError(f"timeout_s: expected a finite value > 0, got {timeout_s}")
        if vertical_band_m is not None and not vertical_band_m > 0:
            raise ValueError(f"vertical_band_m: expected > 0 or None, got {vertical_band_m}")
        self.radius = float(radius)
        self.traffic_radius = float(traffic_radius)
        self.timeout_s = float(timeout_s)
        self.vertical_band_m = vertical_band_m
        self._tracks: dict[str, Track] = {}
        # Our origin in WGS84 and our home's altitude AMSL (m), from our own global position.
        self.ref_lat_deg: float | None = None
        self.ref_lon_deg: float | None = None
        self.home_amsl_m: float | None = None

    # ------------------------------------------------------------------ reference
    def set_reference_from_own(
        self,
        *,
        lat_deg: float,
        lon_deg: float,
        amsl_m: float,
        relative_alt_m: float,
        north_m: float,
        east_m: float,
    ) -> None:
        """Derive our local origin from one own GLOBAL_POSITION_INT plus LOCAL_POSITION_NED."""
        # Step back from where we are by our local offset: the point at local (0, 0).
        cos_lat = math.cos(math.radians(lat_deg))
        self.ref_lat_deg = lat_deg - math.degrees(north_m / 6378137.0)
        self.ref_lon_deg = lon_deg - math.degrees(east_m / (6378137.0 * cos_lat))
        self.home_amsl_m = amsl_m - relative_alt_m

    # ------------------------------------------------------------------ updates
    def update_local(self, sysid: int, msg: LocalPositionNed, now: float) -> None:
        pos = np.array([msg.x, msg.y, msg.z], dtype=np.float64)
        vel = np.array([msg.vx, msg.vy, msg.vz], dtype=np.float64)
        self._put(f"sys{sysid}", pos, vel, self.radius, now, "local")

    def update_global(self, sysid: int, msg: GlobalPositionInt, now: float) -> None:
        if (ne := self._north_east(msg.lat, msg.lon)) is None:
            return  # cannot place it before our own origin is known
        n, e = ne
        pos = np.array([n, e, -msg.relative_alt * 1e-3], dtype=np.float64)
        vel = np.array([msg.vx, msg.vy, msg.vz], dtype=np.float64) * 1e-2
        self._put(f"sys{sysid}", pos, vel, self.radius, now, "global")

    def update_adsb(self, msg: AdsbVehicle, now: float) -> None:
        if (ne := self._north_east(msg.lat, msg.lon)) is None:
            return
        n, e = ne
        alt_rel = (msg.altitude * 1e-3 - self.home_amsl_m) if self.home_amsl_m is not None else 0.0
        vn, ve = vel_ned_from_course(msg.heading * 1e-2, msg.hor_velocity * 1e-2)
        pos = np.array([n, e, -alt_rel], dtype=np.float64)
        vel = np.array([vn, ve, -msg.ver_velocity * 1e-2], dtype=np.float64)
        self._put(f"adsb{msg.ICAO_address:06X}", pos, vel, self.traffic_radius, now, "adsb")

    def _north_east(self, lat_e7: int, lon_e7: int) -> tuple[float, float] | None:
        """North, east (m) of a lat / lon (degE7) from our origin; None before that is known."""
        ref_lat, ref_lon = self.ref_lat_deg, self.ref_lon_deg
        if ref_lat is None or ref_lon is None:  # both are set together
            return None
        return ned_from_global(
            lat_e7 * 1e-7, lon_e7 * 1e-7, ref_lat_deg=ref_lat, ref_lon_deg=ref_lon
        )

    def _put(
        self, key: str, pos: np.ndarray, vel: np.ndarray, radius: float, now: float, source: str
    ) -> None:
        if not (np.all(np.isfinite(pos)) and np.all(np.isfinite(vel))):
            return  # a corrupt report is no information; keep the previous one until it ages out
        self._tracks[key] = Track(key, pos, vel, radius, now, source)

    # ------------------------------------------------------------------ queries
    def tracks(self, now: float, own_down_m: float | None = None) -> list[Track]:
        """Fresh tracks (age <= timeout), within the vertical band of our altitude if set."""
        for k in [k for k, t in self._tracks.items() if now - t.stamp > self.timeout_s]:
            del self._tracks[k]
        out = list(self._tracks.values())
        if self.vertical_band_m is not None and own_down_m is not None:
            out = [t for t in out if abs(t.pos_ned[2] - own_down_m) <= self.vertical_band_m]
        return sorted(out, key=lambda t: t.key)


def tracks_world(tracks: list[Track], frame: PlannerFrame) -> np.ndarray:
    """Tracks in the planner frame, (n, 5): px, py, vx, vy, radius (m, m/s)."""
    out = np.zeros((len(tracks), 5))
    for i, t in enumerate(tracks):
        out[i, :2] = frame.pos_world(t.pos_ned)
        out[i, 2:4] = world_from_ned(t.vel_ned[:2])
        out[i, 4] = t.radius
    return out
