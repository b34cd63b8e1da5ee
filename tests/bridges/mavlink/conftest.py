"""Loopback flights for the bridge tests: the mock in a thread (fast) or as a process (real)."""

from __future__ import annotations

import math
import threading
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import pytest

from cdplan.bridges.mavlink import BridgeConfig, MavlinkBridge, MockAutopilot, MockConfig
from cdplan.bridges.mavlink import _protocol as P
from cdplan.bridges.mavlink._connection import bound_port, open_link, parse_connection
from cdplan.bridges.mavlink._mock_vehicle import MockVehicle
from cdplan.bridges.mavlink._planners import load_planner

#: A short crossing (radius 1 m, 0.6 m up, 5 Hz heartbeats): each loopback flight takes ~4 s.
#: The heartbeat timeout is generous (a CPU-starved mock thread must not abort a flight);
#: heartbeat loss itself is tested on a fake clock (test_mavlink_bridge_sim.py).
SHORT_MOCK: dict[str, Any] = {
    "crossing_radius_m": 1.0,
    "obstacles": 0,
    "obstacle_altitude_m": 0.6,
    "heartbeat_hz": 5.0,
}
SHORT_BRIDGE: dict[str, Any] = {
    "start_world": (0.0, -1.0),
    "goal_world": (0.0, 1.0),
    "altitude_m": 0.6,
    "heartbeat_timeout_s": 5.0,
    "connect_timeout_s": 5.0,
    "setup_timeout_s": 5.0,
    "time_limit_s": 12.0,
    "hover_s": 0.5,
}


#: On the fake clock timing is exact, so the heartbeat timeout can be short.
SIM_BRIDGE: dict[str, Any] = {**SHORT_BRIDGE, "heartbeat_timeout_s": 1.5}


@dataclass
class Flight:
    report: Any
    mock: MockAutopilot
    bridge: MavlinkBridge

    def setpoints(self) -> np.ndarray:
        """(k, 7) array of what the mock received: t, sysid, vx, vy, vz, type_mask, frame."""
        return np.asarray(self.mock.setpoints, dtype=np.float64).reshape(-1, 7)

    def vehicle_events(self) -> list[str]:
        return [e.text for e in self.mock.vehicle.events]


def _bridge(
    connection: str, base: dict, bridge_kw: dict | None, planner: Any, **kwargs: Any
) -> MavlinkBridge:
    """A bridge on ``connection`` with the config ``base`` updated by ``bridge_kw``, flying
    ``planner`` (None: straight to the goal); ``kwargs`` go to :class:`MavlinkBridge`."""
    if planner is None:
        planner, _ = load_planner("straight")
    config = BridgeConfig(connection=connection, **{**base, **(bridge_kw or {})})
    return MavlinkBridge(config=config, planner=planner, **kwargs)


def fly(
    mock_kw: dict | None = None,
    bridge_kw: dict | None = None,
    planner: Any = None,
    flavor: str = "px4",
    linger_s: float = 0.0,
) -> Flight:
    """Fly the bridge against a mock thread; ``linger_s``: keep the mock running afterwards."""
    link = open_link(parse_connection("udpin:127.0.0.1:0"), source_system=255, source_component=191)
    port = bound_port(link)
    mock = MockAutopilot(
        config=MockConfig(
            flavor=flavor,
            connection=f"udpout:127.0.0.1:{port}",
            **{**SHORT_MOCK, **(mock_kw or {})},
        )
    )
    thread = threading.Thread(target=mock.run, daemon=True)
    thread.start()
    bridge = _bridge(
        f"udpin:127.0.0.1:{port}", SHORT_BRIDGE, bridge_kw, planner, planner_name="test", link=link
    )
    try:
        report = bridge.fly()
    finally:
        bridge.close()
        if linger_s > 0:
            mock.stop.wait(linger_s)
        mock.stop.set()
        thread.join(5.0)
    assert not thread.is_alive(), "mock thread did not stop"
    return Flight(report, mock, bridge)


@pytest.fixture
def flight():
    return fly


# ---------------------------------------------------------------------- deterministic flights
class FakeClock:
    """Monotonic seconds that move only when the simulated wire waits."""

    def __init__(self, t: float = 1000.0) -> None:
        self.t = t

    def __call__(self) -> float:
        return self.t


class SimMessage:
    """A received message as the bridge's router reads it (pymavlink's accessors)."""

    def __init__(self, mtype: str, src: int, **fields: Any) -> None:
        self._type, self._src = mtype, src
        self.__dict__.update(fields)

    def get_type(self) -> str:
        return self._type

    def get_srcSystem(self) -> int:
        return self._src

    def get_srcComponent(self) -> int:
        return 1


class SimTransport:
    """A :class:`MockVehicle` behind a fake wire, on a :class:`FakeClock`: no sockets, no threads.

    ``wait(dt)`` advances the clock in physics steps, moving the vehicle and emitting its
    HEARTBEAT (``heartbeat_hz``) and LOCAL_POSITION_NED (``position_hz``); commands are answered
    at once. ``drop_heartbeat`` / ``drop_position`` (predicates of this transport) suppress
    those messages; ``script(sim)`` runs every physics step (a pilot switching modes...);
    ``fail_recv`` / ``fail_send`` make the link raise ``OSError``. ``marks`` holds the first
    time (clock s) the vehicle was ``armed`` and ``airborne`` (``airborne_alt_m`` reached).
    """

    def __init__(
        self,
        *,
        clock: FakeClock,
        flavor: str = "px4",
        heartbeat_hz: float = 5.0,
        position_hz: float = 20.0,
        physics_dt: float = 0.01,
        airborne_alt_m: float = 0.48,
        drop_heartbeat: Callable[[SimTransport], bool] | None = None,
        drop_position: Callable[[SimTransport], bool] | None = None,
        script: Callable[[SimTransport], None] | None = None,
    ) -> None:
        self.clock = clock
        self.t_start = clock.t
        self.vehicle = MockVehicle(flavor=flavor, tau_s=0.2)
        self.heartbeat_period, self.position_period = 1.0 / heartbeat_hz, 1.0 / position_hz
        self.physics_dt, self.airborne_alt_m = physics_dt, airborne_alt_m
        self.drop_heartbeat = drop_heartbeat or (lambda _sim: False)
        self.drop_position = drop_position or (lambda _sim: False)
        self.script = script or (lambda _sim: None)
        self.fail_recv = self.fail_send = False
        self.inbox: deque[SimMessage] = deque()
        self.setpoints: list[tuple[float, float, float, float]] = []  # t, vn, ve, vd
        self.commands: list[tuple[float, int, int]] = []  # t, command, result
        self.heartbeats_sent: list[float] = []  # t of each vehicle HEARTBEAT emitted
        self.marks: dict[str, float] = {}
        self.closed = False
        self._next_hb = self._next_pos = clock.t

    def since(self, mark: str) -> float | None:
        """Seconds since ``mark`` (None before it happened)."""
        return None if mark not in self.marks else self.clock.t - self.marks[mark]

    def within(self, mark: str, start_s: float, duration_s: float = math.inf) -> bool:
        t = self.since(mark)
        return t is not None and start_s <= t < start_s + duration_s

    # ------------------------------------------------------------------ Transport
    def recv(self) -> SimMessage | None:
        if self.fail_recv:
            raise OSError("simulated link failure (read)")
        return self.inbox.popleft() if self.inbox else None

    def wait(self, timeout_s: float) -> None:
        # at least 1 us, so a wait for a float-rounding remainder still moves time on
        end = self.clock.t + max(timeout_s, 1e-6)
        queued = len(self.inbox)  # like select(): back early when something new arrives
        while self.clock.t < end and len(self.inbox) == queued:
            dt = min(self.physics_dt, end - self.clock.t)
            self.clock.t += dt
            self.vehicle.step(dt, self.clock.t - self.t_start)
            self._emit()

    def send_heartbeat(self) -> None:
        self._check_send()

    def send_command(self, target_system: int, command: int, params: Any) -> None:
        self._check_send()
        self.vehicle.now = self.clock.t - self.t_start
        if command == P.CMD_SET_MESSAGE_INTERVAL:
            result = P.RESULT_ACCEPTED
        else:
            result = self.vehicle.on_command(command, tuple(params))
        self.commands.append((self.clock.t, command, result))
        self.inbox.append(SimMessage("COMMAND_ACK", 1, command=command, result=result,
                                     target_system=255))  # fmt: skip

    def send_velocity(self, time_boot_ms: int, target_system: int, vel_ned: Any) -> None:
        self._check_send()
        v = np.asarray(vel_ned, dtype=np.float64)
        self.setpoints.append((self.clock.t, *map(float, v)))
        self.vehicle.now = self.clock.t - self.t_start
        self.vehicle.on_velocity_setpoint(v)

    def close(self) -> None:
        self.closed = True

    # ------------------------------------------------------------------ the vehicle side
    def _check_send(self) -> None:
        if self.fail_send:
            raise OSError("simulated link failure (write)")

    def _emit(self) -> None:
        v, t = self.vehicle, self.clock.t
        if v.armed:
            self.marks.setdefault("armed", t)
        if v.armed and v.altitude_m >= self.airborne_alt_m:
            self.marks.setdefault("airborne", t)
        self.script(self)
        if t >= self._next_hb - 1e-9:
            self._next_hb += self.heartbeat_period
            if not self.drop_heartbeat(self):
                kind, autopilot, base, custom, status = v.heartbeat()
                self.heartbeats_sent.append(t)
                self.inbox.append(SimMessage("HEARTBEAT", 1, type=kind, autopilot=autopilot,
                                             base_mode=base, custom_mode=custom,
                                             system_status=status))  # fmt: skip
        if t >= self._next_pos - 1e-9:
            self._next_pos += self.position_period
            if not self.drop_position(self):
                (x, y, z), (vx, vy, vz) = v.pos_ned, v.vel_ned
                self.inbox.append(SimMessage("LOCAL_POSITION_NED", 1, x=x, y=y, z=z, vx=vx,
                                             vy=vy, vz=vz))  # fmt: skip


@dataclass
class SimFlight:
    report: Any
    sim: SimTransport
    bridge: MavlinkBridge

    def setpoints(self) -> np.ndarray:
        """(k, 4): t (clock s), vn, ve, vd of every setpoint the vehicle received."""
        return np.asarray(self.sim.setpoints, dtype=np.float64).reshape(-1, 4)


def sim_fly(
    *,
    bridge_kw: dict | None = None,
    planner: Any = None,
    on_tick: Callable | None = None,
    **sim_kw: Any,
) -> SimFlight:
    """Fly the bridge against :class:`SimTransport` on a fake clock (deterministic, ~0.1 s)."""
    clock = FakeClock()
    sim = SimTransport(clock=clock, **sim_kw)
    bridge = _bridge(
        "udpin:127.0.0.1:14540",
        SIM_BRIDGE,
        bridge_kw,
        planner,
        planner_name="sim",
        transport=sim,
        clock=clock,
        on_tick=on_tick,
    )
    return SimFlight(bridge.fly(), sim, bridge)


@pytest.fixture
def sim_flight():
    return sim_fly
