"""A third-party client (MAVSDK-Python, its C++ core bundled in the wheel) flies the mock."""

from __future__ import annotations

import time

import pytest

from cdplan.bridges.mavlink._connection import free_udp_port
from cdplan.bridges.mavlink._mock_process import MockProcess

mavsdk = pytest.importorskip("mavsdk")
pytestmark = pytest.mark.slow


def wait_for(pred, timeout: float) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if pred():
            return True
        time.sleep(0.05)
    return False


def test_mavsdk_arms_starts_and_stops_offboard_and_reads_telemetry():
    from mavsdk import ComponentType, Configuration, Mavsdk
    from mavsdk.plugins.action import Action
    from mavsdk.plugins.offboard import Offboard, VelocityNedYaw
    from mavsdk.plugins.telemetry import FlightMode, Telemetry

    port = free_udp_port()
    sdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    try:
        assert (
            sdk.add_any_connection(f"udpin://127.0.0.1:{port}") == mavsdk.ConnectionResult.SUCCESS
        )
        with MockProcess(
            flavor="px4", port=port, args=["--obstacles", "0", "--quiet", "--heartbeat-rate", "4"]
        ) as mock:
            system = sdk.first_autopilot(15.0)
            assert system is not None, mock.log_text
            telemetry, action, offboard = Telemetry(system), Action(system), Offboard(system)
            action.arm()
            assert wait_for(telemetry.armed, 3.0)
            offboard.set_velocity_ned(VelocityNedYaw(0.0, 0.0, -0.8, 0.0))
            offboard.start()
            assert wait_for(lambda: telemetry.flight_mode() == FlightMode.OFFBOARD, 3.0)
            assert wait_for(lambda: telemetry.position_velocity_ned().position.down_m < -0.5, 5.0)
            pv = telemetry.position_velocity_ned()
            assert pv.velocity.down_m_s == pytest.approx(-0.8, abs=0.2)
            offboard.set_velocity_ned(VelocityNedYaw(0.5, 0.0, 0.0, 0.0))
            assert wait_for(lambda: telemetry.position_velocity_ned().position.north_m > 0.2, 5.0)
            offboard.stop()
            assert wait_for(lambda: telemetry.flight_mode() == FlightMode.HOLD, 3.0)
            assert not offboard.is_active()
    finally:
        sdk.destroy()
