"""Loopback flights against the mock in a thread over real UDP: id filtering, loss, latency,
traffic kinds, signing, time limit. The timing-sensitive fail-safes (stale position, heartbeat
loss, planner errors, pilot takeover, link errors) run on a fake clock instead:
test_mavlink_bridge_sim.py."""

from __future__ import annotations

import pytest

from cdplan.bridges.mavlink import FaultConfig, Window, load_planner

pytestmark = pytest.mark.slow


KEY = bytes(range(32))


def test_mock_heartbeat_dropout_aborts_the_bridge(flight):
    # the mock's fault injection end to end; the timing is checked on the fake clock
    f = flight(
        mock_kw={"faults": FaultConfig(heartbeat_dropout=Window(0.3))},
        bridge_kw={"goal_world": (0.0, 3.0), "heartbeat_timeout_s": 1.5},
        linger_s=1.5,
    )
    assert f.report.outcome == "aborted" and "vehicle heartbeat lost" in f.report.reason
    # without setpoints PX4 falls back to hold after COM_OF_LOSS_T
    assert any("offboard lost" in e for e in f.vehicle_events())


def test_other_system_ids_are_ignored(flight):
    # the rogue spoofs a vehicle sitting on ours: taken as an obstacle it would be a collision
    # obstacle vehicles 2..4 are not configured here (--obstacle-sysids 50): ignored as well
    # (flown by the ORCA baseline, --planner orca)
    f = flight(
        mock_kw={"rogue_sysid": 42, "obstacles": 3},
        bridge_kw={"obstacle_sysids": (50,)},
        planner=load_planner("orca")[0],
    )
    r = f.report
    assert r.outcome == "reached", r.to_text()
    ignored = f.bridge.ignored_messages
    assert ignored.get(42, 0) > 5 and all(ignored.get(i, 0) > 5 for i in (2, 3, 4))
    assert r.obstacles_seen == 0 and r.min_separation_m is None
    # one encoder per simulated system: no sequence gaps on a loss-free link
    assert f.bridge.link.mav_loss == 0 and f.bridge.link.mav_count > 100
    assert f.mock.vehicle.mode_name() == "OFFBOARD"  # its land commands went nowhere
    assert any("unconfigured system ids" in e for e in r.events)


@pytest.mark.parametrize("traffic", ["global", "adsb"])
def test_loss_latency_and_traffic_kinds(flight, traffic):
    faults = FaultConfig(loss_pct=10.0, latency_s=0.05, seed=3)
    f = flight(
        mock_kw={"faults": faults, "traffic": traffic, "obstacles": 2},
        bridge_kw={"obstacle_radius": 0.1, "traffic_radius": 0.1},
        planner=None,
    )
    r = f.report
    assert r.outcome in ("reached", "collision"), r.to_text()
    assert r.obstacles_seen == 2 and r.min_separation_m is not None
    assert f.mock.config.faults.loss_pct == 10.0 and f.mock._faulty.dropped > 0


def test_signed_flight_then_land(flight):
    f = flight(
        mock_kw={"signing_key": KEY},
        bridge_kw={"signing_key": KEY, "on_goal": "land"},
        flavor="ardupilot",
    )
    assert f.report.outcome == "reached" and f.report.signed, f.report.to_text()
    assert f.mock.rejected_signatures == 0
    assert f.mock.vehicle.mode_name() == "LAND"


def test_wrong_key_is_rejected_both_ways(flight):
    other = bytes(32)
    f = flight(
        mock_kw={"signing_key": KEY}, bridge_kw={"signing_key": other, "connect_timeout_s": 1.5}
    )
    assert f.report.outcome == "aborted"
    assert "no vehicle heartbeat" in f.report.reason and "bad or no signature" in f.report.reason
    # an unsigned bridge hears the signed vehicle, but its commands are refused
    f = flight(mock_kw={"signing_key": KEY}, bridge_kw={"setup_timeout_s": 1.5})
    assert f.report.outcome == "aborted" and "failed within" in f.report.reason
    assert f.mock.rejected_signatures > 0 and f.mock.commands == []


def test_time_limit_gives_timeout(flight):
    f = flight(bridge_kw={"time_limit_s": 0.6, "trajectory_csv": None})
    assert f.report.outcome == "timeout" and f.report.exit_code == 1
    assert "goal not reached within 0.6 s" in f.report.reason
