"""Loopback flights for the bridge tests: the mock in a thread (fast) or as a process (real)."""

from __future__ import annotations

import threading
from dataclasses import dataclass
from typing import Any

import numpy as np
import pytest

from cdplan.bridges.mavlink import (
    BridgeConfig,
    MavlinkBridge,
    MockAutopilot,
    MockConfig,
    load_planner,
)
from cdplan.bridges.mavlink._connection import bound_port, open_link, parse_connection

#: A short crossing (radius 1 m, 0.6 m up, 5 Hz heartbeats): each fail-safe flight takes ~4 s.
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
    "heartbeat_timeout_s": 1.5,
    "connect_timeout_s": 5.0,
    "setup_timeout_s": 5.0,
    "time_limit_s": 12.0,
    "hover_s": 0.5,
}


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
    if planner is None:
        planner, _ = load_planner("straight")
    bridge = MavlinkBridge(
        config=BridgeConfig(
            connection=f"udpin:127.0.0.1:{port}", **{**SHORT_BRIDGE, **(bridge_kw or {})}
        ),
        planner=planner,
        planner_name="test",
        link=link,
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
