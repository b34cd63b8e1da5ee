"""The conversation with one vehicle: messages in (routed), heartbeats and commands out.

:class:`VehicleLink` owns the transport, the clock, the :class:`VehicleState` and the message
router; it sends our 1 Hz HEARTBEAT, every setpoint (clamped by
:func:`~cdplan.bridges.mavlink._setpoint.safe_velocity_ned`, counted in the flight log) and
every command, retries commands until the vehicle's heartbeat confirms them, and raises
:class:`BridgeAbort` when the vehicle's heartbeat is lost. It knows nothing of the planner or
the planner frame (that is :class:`~cdplan.bridges.mavlink.MavlinkBridge`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from . import _protocol as P
from ._autopilot import AUTOPILOTS, Autopilot
from ._config import BridgeConfig
from ._connection import Endpoint, bound_port, open_link, parse_connection, setup_signing
from ._flight_log import FlightLog
from ._obstacles import ObstacleTracker
from ._setpoint import exceeds_limit, safe_velocity_ned
from ._transport import MavlinkTransport, Transport
from ._vehicle import MessageRouter, VehicleState


class BridgeAbort(RuntimeError):
    """The flight cannot go on (heartbeat lost, mode refused...); the message says why."""


class VehicleLink:
    """One vehicle over one transport. ``clock``: monotonic seconds; ``log``: event sink."""

    def __init__(
        self,
        *,
        config: BridgeConfig,
        flight: FlightLog,
        clock: Callable[[], float],
        log: Callable[[str], None] | None = None,
    ) -> None:
        self.config = config
        self.endpoint: Endpoint = parse_connection(
            config.connection, allow_remote=config.allow_remote
        )
        self.state = VehicleState()
        tracker = ObstacleTracker(
            radius=config.obstacle_radius,
            traffic_radius=config.traffic_radius,
            timeout_s=config.obstacle_timeout_s,
            vertical_band_m=config.vertical_band_m,
        )
        self.router = MessageRouter(
            state=self.state,
            tracker=tracker,
            vehicle_sysid=config.vehicle_sysid,
            source_system=config.source_system,
            obstacle_sysids=config.obstacle_sysids,
            traffic_sysids=config.traffic_sysids,
        )
        self.flight = flight
        self.clock = clock
        self.log = log or (lambda _msg: None)
        self.t0 = clock()
        #: set by the bridge before the flight starts
        self.transport: Transport | None = None
        #: the raw pymavlink link, when there is one (for the bound port in messages)
        self.link: Any = None
        #: known after :meth:`wait_vehicle`
        self.autopilot: Autopilot | None = None
        self._last_hb_sent = -math.inf

    def open(self, link: Any = None) -> Any:
        """Open the pymavlink link (unless given), set up signing, wrap it; returns the link."""
        cfg = self.config
        if link is None:
            link = open_link(
                self.endpoint,
                source_system=cfg.source_system,
                source_component=cfg.source_component,
            )
        if cfg.signing_key is not None:
            setup_signing(link, cfg.signing_key)
        self.link = link
        self.transport = MavlinkTransport(link)
        return link

    def tx(self) -> Transport:
        """The transport; ``RuntimeError`` before :meth:`open` (or the bridge) set one."""
        if self.transport is None:
            raise RuntimeError("VehicleLink has no transport yet: call open() first")
        return self.transport

    def ap(self) -> Autopilot:
        """The vehicle's autopilot; ``RuntimeError`` before :meth:`wait_vehicle` found it."""
        if self.autopilot is None:
            raise RuntimeError("autopilot not known yet: call wait_vehicle() first")
        return self.autopilot

    def summary_events(self) -> None:
        """End-of-flight events: what was ignored or rejected."""
        if self.router.ignored:
            self.event(f"ignored messages from unconfigured system ids {self.router.ignored}")
        if self.router.rejected_signatures:
            n = self.router.rejected_signatures
            self.event(f"rejected {n} messages with a bad or no signature")

    def blind_hover(self, seconds: float) -> None:
        """After a link error: zero-velocity setpoints every ``dt`` for ``seconds`` without
        reading (the read side may be what failed); stops at the first send that fails."""
        dt, start = self.config.dt, self.clock()
        try:
            for k in range(int(seconds / dt + 1e-9) + 1):  # at start + k dt, no drift
                while (now := self.clock()) < start + k * dt:
                    self.tx().wait(start + k * dt - now)
                self.send_velocity(np.zeros(3))
        except OSError as exc:
            self.event(f"hover after the link error failed: {exc}")
            return
        self.event(f"hovered {seconds:.1f} s after the link error; stopped")

    def event(self, text: str) -> None:
        stamped = f"t={self.clock() - self.t0:.2f}s {text}"
        self.flight.events.append(stamped)
        self.log(stamped)

    def command(self, command: int, *params: float) -> None:
        self.state.acks.pop(command, None)
        p = [float(x) for x in params] + [0.0] * (7 - len(params))
        self.tx().send_command(self.config.vehicle_sysid, command, p)

    def send_velocity(self, vel_ned: np.ndarray) -> np.ndarray:
        """Clamp and send one velocity setpoint (NED, m/s); returns what was sent."""
        cfg = self.config
        v, changed = safe_velocity_ned(
            vel_ned, max_speed=cfg.max_speed, max_vertical_speed=cfg.max_vertical_speed
        )
        if changed and exceeds_limit(vel_ned, max_speed=cfg.max_speed):
            self.flight.clamped += 1
        t_ms = int((self.clock() - self.t0) * 1000) & 0xFFFFFFFF
        self.tx().send_velocity(t_ms, cfg.vehicle_sysid, v)
        self.flight.sent += 1
        return v

    def spin(
        self,
        duration: float,
        on_tick: Callable[[], None] | None = None,
        until: Callable[[], bool] | None = None,
    ) -> bool:
        """Process messages for up to ``duration`` s, calling ``on_tick`` every dt.

        Returns True as soon as ``until()`` holds, False on timeout. Checks the heartbeat.
        """
        cfg, s = self.config, self.state
        end = self.clock() + duration
        next_tick = self.clock()
        while True:
            while (msg := self.tx().recv()) is not None:  # drain: nothing is discarded
                if (text := self.router.route(msg, self.clock())) is not None:
                    self.event(text)
            now = self.clock()
            if now - self._last_hb_sent >= 1.0:
                self._last_hb_sent = now
                self.tx().send_heartbeat()
            if until is not None and until():
                return True
            now = self.clock()
            age = now - s.heartbeat_stamp
            if s.heartbeat_stamp > -math.inf and age > cfg.heartbeat_timeout_s:
                raise BridgeAbort(
                    f"vehicle heartbeat lost: none from system {cfg.vehicle_sysid} for "
                    f"{age:.1f} s (limit {cfg.heartbeat_timeout_s:.1f} s); stopped commanding"
                )
            if now >= end:
                return False
            if on_tick is not None and now >= next_tick:
                on_tick()
                next_tick += cfg.dt
                if next_tick < now:
                    next_tick = now + cfg.dt
            wake = min(end, next_tick if on_tick is not None else end, now + 0.05)
            self.tx().wait(max(0.0, wake - self.clock()))

    def wait_vehicle(self) -> None:
        cfg = self.config
        where = cfg.connection
        port = bound_port(self.link)
        if self.endpoint.scheme in ("udpin", "tcpin") and port is not None:
            where = f"{self.endpoint.scheme}:{self.endpoint.host}:{port}"
        self.event(f"waiting for the heartbeat of system {cfg.vehicle_sysid} on {where}")
        if not self.spin(cfg.connect_timeout_s, until=lambda: self.state.autopilot is not None):
            extra = ""
            if self.router.rejected_signatures:
                n = self.router.rejected_signatures
                extra = f" ({n} messages rejected: bad or no signature)"
            elif self.router.ignored:
                extra = f" (heard only unconfigured system ids {sorted(self.router.ignored)})"
            raise BridgeAbort(
                f"no vehicle heartbeat from system {cfg.vehicle_sysid} on {cfg.connection} "
                f"within {cfg.connect_timeout_s:.0f} s{extra}"
            )
        autopilot = self.state.autopilot  # not None: the spin above waited for it
        flavor = None if autopilot is None else P.FLAVOR_OF_AUTOPILOT.get(autopilot)
        if flavor is None:
            raise BridgeAbort(
                f"vehicle autopilot type {self.state.autopilot} is neither PX4 (12) nor "
                "ArduPilot (3)"
            )
        if cfg.flavor != "auto" and cfg.flavor != flavor:
            raise BridgeAbort(f"expected a {cfg.flavor} vehicle, the heartbeat says {flavor}")
        self.autopilot = AUTOPILOTS[flavor]
        self.event(f"vehicle found: {flavor} (system {cfg.vehicle_sysid})")

    def request_streams(self) -> None:
        interval_us = 1e6 / self.config.position_rate_hz
        for msg_id, us in (
            (P.MSG_ID_LOCAL_POSITION_NED, interval_us),
            (P.MSG_ID_GLOBAL_POSITION_INT, max(interval_us, 2e5)),
        ):
            for _attempt in range(3):
                self.command(P.CMD_SET_MESSAGE_INTERVAL, msg_id, us)
                if self.spin(0.5, until=lambda: P.CMD_SET_MESSAGE_INTERVAL in self.state.acks):
                    break
            result = self.state.acks.get(P.CMD_SET_MESSAGE_INTERVAL)
            if result != P.RESULT_ACCEPTED:
                # not fatal: many setups stream positions anyway; the position wait decides
                self.event(f"SET_MESSAGE_INTERVAL({msg_id}) not accepted (result {result})")

    def wait_position(self) -> None:
        wait_s = max(3.0, self.config.position_timeout_s * 4)
        if not self.spin(wait_s, until=lambda: self.state.pos_ned is not None):
            raise BridgeAbort("no LOCAL_POSITION_NED from the vehicle (is its EKF origin set?)")

    def in_mode(self) -> bool:
        return self.ap().in_commanded_mode(self.state.custom_mode)

    def mode_name(self) -> str:
        return self.ap().mode_name(self.state.custom_mode)

    def until_with_retry(
        self,
        what: str,
        command: tuple[int, tuple[float, ...]],
        cond: Callable[[], bool],
        stream: Callable[[], None] | None = None,
    ) -> None:
        """Send a command every second until ``cond`` (seen in the heartbeat) or the timeout;
        ``stream`` is called every tick meanwhile (PX4: zero-velocity setpoints)."""
        cfg = self.config
        deadline = self.clock() + cfg.setup_timeout_s
        last_result = None
        while self.clock() < deadline:
            self.command(command[0], *command[1])
            if self.spin(1.0, on_tick=stream, until=cond):
                self.event(f"{what}: done")
                return
            last_result = self.state.acks.get(command[0], last_result)
        raise BridgeAbort(
            f"{what} failed within {cfg.setup_timeout_s:.0f} s (last COMMAND_ACK result "
            f"{last_result}, vehicle in {self.mode_name()}, armed={self.state.armed})"
        )
