import re

import numpy as np
import pytest

from cdplan.bridges.mavlink import _protocol as P
from cdplan.bridges.mavlink._mock_vehicle import MockVehicle

OFFBOARD = (P.MODE_FLAG_CUSTOM_MODE_ENABLED, P.PX4_MAIN_OFFBOARD, 0)
GUIDED = (P.MODE_FLAG_CUSTOM_MODE_ENABLED, P.APM_GUIDED)


def run(v: MockVehicle, seconds: float, *, setpoint=None, dt: float = 0.02) -> None:
    for _ in range(round(seconds / dt)):
        t = v.now + dt
        v.now = t
        if setpoint is not None:
            v.on_velocity_setpoint(np.asarray(setpoint, dtype=float))
        v.step(dt, t)


def test_px4_heartbeat_and_offboard_refused_until_setpoints_stream():
    v = MockVehicle(flavor="px4")
    typ, autopilot, base, custom, _ = v.heartbeat()
    assert (typ, autopilot) == (P.TYPE_QUADROTOR, P.AUTOPILOT_PX4)
    assert P.px4_main_mode(custom) == P.PX4_MAIN_POSCTL and not base & P.MODE_FLAG_SAFETY_ARMED
    assert v.on_command(P.CMD_DO_SET_MODE, OFFBOARD) == P.RESULT_TEMPORARILY_REJECTED
    run(v, 0.3, setpoint=[0, 0, 0])
    assert v.on_command(P.CMD_DO_SET_MODE, OFFBOARD) == P.RESULT_ACCEPTED
    assert P.px4_main_mode(v.heartbeat()[3]) == P.PX4_MAIN_OFFBOARD


def test_px4_offboard_flight_and_offboard_loss_falls_back_to_hold():
    v = MockVehicle(flavor="px4", tau_s=0.1)
    run(v, 0.2, setpoint=[0, 0, 0])
    assert v.on_command(P.CMD_DO_SET_MODE, OFFBOARD) == P.RESULT_ACCEPTED
    assert v.on_command(P.CMD_COMPONENT_ARM_DISARM, (1,)) == P.RESULT_ACCEPTED
    run(v, 2.0, setpoint=[0.0, 0.0, -1.0])  # climb with velocity setpoints
    assert v.altitude_m == pytest.approx(1.9, abs=0.15)
    run(v, 1.0, setpoint=[1.0, 0.0, 0.0])
    assert v.pos_ned[0] > 0.7
    run(v, 1.5)  # no setpoints: COM_OF_LOSS_T = 1 s
    assert v.mode_name() == "AUTO.LOITER"
    assert any("offboard lost" in e.text for e in v.events)
    run(v, 0.5)
    assert np.linalg.norm(v.vel_ned) < 0.05  # holding


def test_ardupilot_needs_guided_arm_and_takeoff_before_velocity_acts():
    v = MockVehicle(flavor="ardupilot", tau_s=0.1)
    assert v.heartbeat()[1] == P.AUTOPILOT_ARDUPILOTMEGA
    assert v.on_command(P.CMD_NAV_TAKEOFF, (0, 0, 0, 0, 0, 0, 2.0)) == P.RESULT_FAILED
    assert v.on_command(P.CMD_DO_SET_MODE, GUIDED) == P.RESULT_ACCEPTED
    assert v.heartbeat()[3] == P.APM_GUIDED
    assert v.on_command(P.CMD_COMPONENT_ARM_DISARM, (1,)) == P.RESULT_ACCEPTED
    run(v, 0.5, setpoint=[1.0, 0.0, 0.0])
    assert abs(v.pos_ned[0]) < 1e-9  # ignored: no takeoff yet
    assert v.on_command(P.CMD_NAV_TAKEOFF, (0, 0, 0, 0, 0, 0, 1.0)) == P.RESULT_ACCEPTED
    run(v, 2.5)
    assert v.altitude_m == pytest.approx(1.0, abs=0.1)
    run(v, 1.0, setpoint=[1.0, 0.0, 0.0])
    assert v.pos_ned[0] > 0.7


def test_ardupilot_guided_timeout_stops_the_vehicle():
    v = MockVehicle(flavor="ardupilot", tau_s=0.05)
    v.on_command(P.CMD_DO_SET_MODE, GUIDED)
    v.on_command(P.CMD_COMPONENT_ARM_DISARM, (1,))
    v.on_command(P.CMD_NAV_TAKEOFF, (0, 0, 0, 0, 0, 0, 1.0))
    run(v, 2.0)
    run(v, 0.5, setpoint=[1.0, 0.0, 0.0])
    run(v, 2.0)
    assert v.vel_ned[0] > 0.9  # still moving within GUID_TIMEOUT (3 s)
    run(v, 1.5)
    assert np.linalg.norm(v.vel_ned) < 0.05 and v.mode_name() == "GUIDED"


@pytest.mark.parametrize("flavor", ["px4", "ardupilot"])
def test_land_descends_and_disarms(flavor):
    v = MockVehicle(flavor=flavor, tau_s=0.05)
    v.pos_ned[:] = [0.0, 0.0, -1.0]
    v.armed = True
    assert v.on_command(P.CMD_NAV_LAND, ()) == P.RESULT_ACCEPTED
    run(v, 2.5)
    assert v.on_ground and not v.armed
    assert v.on_command(12345, ()) == P.RESULT_UNSUPPORTED


def test_disarm_refused_in_flight():
    v = MockVehicle(flavor="px4")
    v.pos_ned[:] = [0.0, 0.0, -2.0]
    v.armed = True
    assert v.on_command(P.CMD_COMPONENT_ARM_DISARM, (0,)) == P.RESULT_DENIED
    assert v.armed


def test_flavor_is_validated():
    with pytest.raises(
        ValueError, match=re.escape("flavor: expected px4 or ardupilot, got 'inav'")
    ):
        MockVehicle(flavor="inav")
