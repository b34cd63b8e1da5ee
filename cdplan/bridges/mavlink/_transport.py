"""The bridge's only contact with the wire: receive, wait, and the three messages it sends.

:class:`MavlinkTransport` wraps a pymavlink ``mavfile``. Tests give the bridge another
:class:`Transport` (with an injected clock) to drive the tick and the fail-safes
deterministically, without sockets. A transport raises ``OSError`` when the link fails (serial
unplugged, socket closed); the bridge then tries to hover and stops cleanly.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any, Protocol

import numpy as np

from . import _protocol as P


class Transport(Protocol):
    def recv(self) -> Any | None:
        """The next received message, or None when none is waiting (never blocks)."""

    def wait(self, timeout_s: float) -> None:
        """Block until input may be waiting or ``timeout_s`` passed."""

    def send_heartbeat(self) -> None: ...

    def send_command(self, target_system: int, command: int, params: Sequence[float]) -> None:
        """COMMAND_LONG to the target's autopilot component; ``params`` has 7 entries."""

    def send_velocity(
        self, time_boot_ms: int, target_system: int, vel_ned: Sequence[float] | np.ndarray
    ) -> None:
        """SET_POSITION_TARGET_LOCAL_NED, MAV_FRAME_LOCAL_NED, velocity only (m/s, NED)."""

    def close(self) -> None: ...


class MavlinkTransport:
    """:class:`Transport` over a pymavlink connection (``link``, a ``mavfile``)."""

    def __init__(self, link: Any) -> None:
        self.link = link

    def recv(self) -> Any | None:
        return self.link.recv_match(blocking=False)

    def wait(self, timeout_s: float) -> None:
        if timeout_s <= 0:
            return
        try:
            self.link.select(timeout_s)
        except (OSError, ValueError):  # links without a selectable descriptor
            time.sleep(min(timeout_s, 0.01))

    def send_heartbeat(self) -> None:
        self.link.mav.heartbeat_send(
            P.TYPE_ONBOARD_CONTROLLER, P.AUTOPILOT_INVALID, 0, 0, P.STATE_ACTIVE
        )

    def send_command(self, target_system: int, command: int, params: Sequence[float]) -> None:
        self.link.mav.command_long_send(
            target_system, P.AUTOPILOT_COMPONENT_ID, command, 0, *[float(p) for p in params]
        )

    def send_velocity(
        self, time_boot_ms: int, target_system: int, vel_ned: Sequence[float] | np.ndarray
    ) -> None:
        vn, ve, vd = (float(v) for v in vel_ned)
        self.link.mav.set_position_target_local_ned_send(
            time_boot_ms,
            target_system,
            P.AUTOPILOT_COMPONENT_ID,
            P.FRAME_LOCAL_NED,
            P.TYPE_MASK_VELOCITY_ONLY,
            0.0,
            0.0,
            0.0,
            vn,
            ve,
            vd,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
        )

    def close(self) -> None:
        try:
            self.link.close()
        except OSError:
            pass
