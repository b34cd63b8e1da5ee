"""What the bridge knows about its vehicle, and the pure router that updates it from messages.

:class:`MessageRouter` does no I/O and reads no clock: :meth:`~MessageRouter.route` takes a
message and the time it arrived (s, the bridge's clock) and updates :class:`VehicleState` and
the :class:`~cdplan.bridges.mavlink._obstacles.ObstacleTracker`. Which system ids are heard:

* the vehicle (``vehicle_sysid``, component 1): HEARTBEAT (only from an autopilot, not from a
  GCS or companion), LOCAL_POSITION_NED, GLOBAL_POSITION_INT, COMMAND_ACK addressed to us,
  STATUSTEXT, ADSB_VEHICLE when the vehicle is a traffic source;
* other components of the vehicle: ADSB_VEHICLE only (an ADS-B receiver);
* configured obstacle ids: their LOCAL_POSITION_NED / GLOBAL_POSITION_INT (and ADS-B if also a
  traffic id); configured traffic ids: ADSB_VEHICLE;
* everyone else is counted in :attr:`MessageRouter.ignored` and never acted on.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from . import _protocol as P
from ._obstacles import ObstacleTracker


@dataclass
class VehicleState:
    """The vehicle as last reported. Local NED (m, m/s); stamps on the bridge's clock (s)."""

    pos_ned: np.ndarray | None = None
    vel_ned: np.ndarray | None = None
    stamp: float = -math.inf  # last LOCAL_POSITION_NED
    heartbeat_stamp: float = -math.inf
    base_mode: int = 0
    custom_mode: int = 0
    autopilot: int | None = None  # MAV_AUTOPILOT of the first vehicle heartbeat
    acks: dict[int, int] = field(default_factory=dict)  # command -> last MAV_RESULT
    global_position: tuple[float, float, float, float] | None = None  # lat, lon, amsl, rel alt

    @property
    def armed(self) -> bool:
        return bool(self.base_mode & P.MODE_FLAG_SAFETY_ARMED)

    def fix(self) -> tuple[np.ndarray, np.ndarray]:
        """Position (m) and velocity (m/s), local NED, as last reported.

        Only valid once the first LOCAL_POSITION_NED arrived (the bridge waits for it before it
        flies); before that it raises ``RuntimeError``.
        """
        if self.pos_ned is None or self.vel_ned is None:
            raise RuntimeError("no LOCAL_POSITION_NED received yet: wait for the position first")
        return self.pos_ned, self.vel_ned

    @property
    def altitude_m(self) -> float:
        """Metres above the EKF origin (0 before the first position)."""
        return 0.0 if self.pos_ned is None else float(-self.pos_ned[2])


class MessageRouter:
    """Routes each received message to the vehicle state or the obstacle tracker (pure)."""

    def __init__(
        self,
        *,
        state: VehicleState,
        tracker: ObstacleTracker,
        vehicle_sysid: int,
        source_system: int,
        obstacle_sysids: Iterable[int],
        traffic_sysids: Iterable[int] | None,
    ) -> None:
        self.state = state
        self.tracker = tracker
        self.vehicle_sysid = vehicle_sysid
        self.source_system = source_system
        self.obstacle_ids = frozenset(obstacle_sysids)
        self.traffic_ids = frozenset((vehicle_sysid,) if traffic_sysids is None else traffic_sysids)
        #: system id -> count of messages ignored because that id is not configured
        self.ignored: dict[int, int] = {}
        #: messages dropped by pymavlink for a bad or missing signature
        self.rejected_signatures = 0

    def route(self, msg: Any, now: float) -> str | None:
        """Handle one message received at ``now``; returns a text to log (STATUSTEXT) or None."""
        mtype = msg.get_type()
        if mtype == "BAD_DATA":
            if "signature" in str(getattr(msg, "reason", "")).lower():
                self.rejected_signatures += 1
            return None
        sysid = msg.get_srcSystem()
        if sysid == self.vehicle_sysid and msg.get_srcComponent() == P.AUTOPILOT_COMPONENT_ID:
            return self._from_autopilot(mtype, msg, now)
        if mtype == "ADSB_VEHICLE" and sysid in self.traffic_ids:
            self.tracker.update_adsb(msg, now)  # a relay, a receiver component, a traffic id
        elif sysid in self.obstacle_ids:
            if mtype == "LOCAL_POSITION_NED":
                self.tracker.update_local(sysid, msg, now)
            elif mtype == "GLOBAL_POSITION_INT":
                self.tracker.update_global(sysid, msg, now)
        elif sysid not in (self.vehicle_sysid, self.source_system, *self.traffic_ids):
            self.ignored[sysid] = self.ignored.get(sysid, 0) + 1
        return None

    def _from_autopilot(self, mtype: str, msg: Any, now: float) -> str | None:
        s = self.state
        if mtype == "HEARTBEAT":
            if msg.autopilot == P.AUTOPILOT_INVALID or msg.type in P.NON_VEHICLE_TYPES:
                return None
            s.heartbeat_stamp = now
            s.base_mode = int(msg.base_mode)
            s.custom_mode = int(msg.custom_mode)
            s.autopilot = int(msg.autopilot)
        elif mtype == "LOCAL_POSITION_NED":
            pos = np.array([msg.x, msg.y, msg.z], dtype=np.float64)
            vel = np.array([msg.vx, msg.vy, msg.vz], dtype=np.float64)
            if np.all(np.isfinite(pos)) and np.all(np.isfinite(vel)):
                s.pos_ned, s.vel_ned, s.stamp = pos, vel, now
        elif mtype == "GLOBAL_POSITION_INT":
            s.global_position = (
                msg.lat * 1e-7,
                msg.lon * 1e-7,
                msg.alt * 1e-3,
                msg.relative_alt * 1e-3,
            )
            if s.pos_ned is not None and self.tracker.ref_lat_deg is None:
                lat, lon, amsl, rel = s.global_position
                self.tracker.set_reference_from_own(
                    lat_deg=lat,
                    lon_deg=lon,
                    amsl_m=amsl,
                    relative_alt_m=rel,
                    north_m=float(s.pos_ned[0]),
                    east_m=float(s.pos_ned[1]),
                )
        elif mtype == "COMMAND_ACK":
            if msg.target_system in (0, self.source_system):
                s.acks[int(msg.command)] = int(msg.result)
        elif mtype == "ADSB_VEHICLE" and self.vehicle_sysid in self.traffic_ids:
            self.tracker.update_adsb(msg, now)
        elif mtype == "STATUSTEXT":
            return f"vehicle: {msg.text}"
        return None
