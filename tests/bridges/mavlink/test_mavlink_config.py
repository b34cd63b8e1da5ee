import pytest

from cdplan.bridges.mavlink import BridgeConfig, FaultConfig, MockConfig, Window

BASE = {"connection": "udpin:127.0.0.1:14540", "goal_world": (0.0, 4.0)}


def test_defaults_are_the_documented_ones():
    c = BridgeConfig(**BASE)
    assert c.dt == 0.25 and c.altitude_m == 2.0 and c.goal_tolerance == c.radius == 0.3
    assert c.obstacle_sysids == tuple(range(2, 12)) and c.vehicle_sysid == 1


@pytest.mark.parametrize(
    "kw,match",
    [
        ({"dt": 0.01}, r"dt: expected 1/50 s \(50 Hz\) .. 1 s, got 0.01"),
        ({"dt": 2.0}, r"dt: expected 1/50 s"),
        ({"goal_world": (0.0, float("nan"))}, "goal_world: expected two finite numbers"),
        ({"max_speed": 0.0}, "max_speed: expected > 0"),
        ({"flavor": "inav"}, "flavor: expected auto, px4 or ardupilot"),
        ({"on_goal": "crash"}, "on_goal: expected one of"),
        ({"obstacle_sysids": (1, 2)}, "must not contain the vehicle's system id 1"),
        ({"source_system": 1}, "source_system: 1 clashes"),
        ({"signing_key": b"short"}, "signing_key: expected 32 bytes, got 5"),
        ({"connection": "udpin:192.168.1.5:14540"}, "not loopback"),
        ({"vehicle_sysid": 0}, "vehicle_sysid: expected an integer 1..255"),
    ],
)
def test_bridge_config_errors(kw, match):
    with pytest.raises(ValueError, match=match):
        BridgeConfig(**{**BASE, **kw})


def test_fifty_hertz_is_allowed():
    assert BridgeConfig(**BASE, dt=0.02).dt == 0.02


@pytest.mark.parametrize(
    "kw,match",
    [
        ({"flavor": "inav"}, "flavor: expected px4 or ardupilot"),
        ({"obstacles": -1}, "obstacles: expected an integer 0..50"),
        ({"traffic": "radar"}, "traffic: expected one of"),
        ({"obstacle_sysid_base": 250, "obstacles": 10}, "obstacle_sysid_base"),
        ({"rogue_sysid": 3}, "rogue_sysid: expected 2..254 outside the obstacle ids 2..6"),
        ({"connection": "udpout:10.0.0.1:14540"}, "not loopback"),
    ],
)
def test_mock_config_errors(kw, match):
    with pytest.raises(ValueError, match=match):
        MockConfig(**kw)


def test_fault_windows_and_limits():
    w = Window.parse("2:1.5", name="--drop-heartbeats")
    assert w.contains(2.0) and w.contains(3.4) and not w.contains(3.5) and not w.contains(None)
    assert Window.parse("3", name="x").contains(1e9)
    with pytest.raises(ValueError, match=r"--drop-position: expected START\[:DURATION\]"):
        Window.parse("soon", name="--drop-position")
    with pytest.raises(ValueError, match=r"loss_pct: expected 0\.\.100, got 120"):
        FaultConfig(loss_pct=120)
    with pytest.raises(ValueError, match="latency_s"):
        FaultConfig(latency_s=-1)
