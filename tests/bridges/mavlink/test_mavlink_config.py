import dataclasses
import itertools
import re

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
        ({"dt": 0.01}, "dt: expected 1/50 s (50 Hz) .. 1 s, got 0.01"),
        ({"dt": 2.0}, "dt: expected 1/50 s (50 Hz) .. 1 s, got 2.0"),
        (
            {"goal_world": (0.0, float("nan"))},
            "goal_world: expected two finite numbers (x=E, y=N), got (0.0, nan)",
        ),
        ({"max_speed": 0.0}, "max_speed: expected > 0, got 0.0"),
        ({"hover_s": -1.0}, "hover_s: expected >= 0, got -1.0"),
        ({"v_pref": float("inf")}, "v_pref: expected a finite number, got inf"),
        ({"flavor": "inav"}, "flavor: expected one of ['auto', 'px4', 'ardupilot'], got 'inav'"),
        ({"on_goal": "crash"}, "on_goal: expected one of ['hover', 'land', 'rtl'], got 'crash'"),
        (
            {"obstacle_sysids": (1, 2)},
            "obstacle_sysids: must not contain the vehicle's system id 1",
        ),
        ({"obstacle_sysids": (2, 300)}, "obstacle_sysids: expected an integer 1..255, got 300"),
        ({"source_system": 1}, "source_system: 1 clashes with the vehicle or an obstacle id"),
        ({"signing_key": b"short"}, "signing_key: expected 32 bytes, got 5"),
        ({"vehicle_sysid": 0}, "vehicle_sysid: expected an integer 1..255, got 0"),
        (
            {"connection": "udpin:192.168.1.5:14540"},
            "connection: host '192.168.1.5' is not loopback; pass --allow-remote "
            "(allow_remote=True) to bind or connect to other hosts, got 'udpin:192.168.1.5:14540'",
        ),
    ],
)
def test_bridge_config_errors(kw, match):
    with pytest.raises(ValueError, match=re.escape(match)):
        BridgeConfig(**{**BASE, **kw})


def test_bridge_and_mock_share_one_validation():
    # the same kind of mistake reads the same in both configs (one implementation)
    with pytest.raises(ValueError, match=re.escape("signing_key: expected 32 bytes, got 5")):
        MockConfig(signing_key=b"short")
    with pytest.raises(ValueError, match=re.escape("physics_hz: expected > 0, got 0")):
        MockConfig(physics_hz=0)
    with pytest.raises(ValueError, match=re.escape("time_limit_s: expected > 0, got 0")):
        BridgeConfig(**BASE, time_limit_s=0)


@pytest.mark.parametrize("cls", [BridgeConfig, MockConfig])
def test_every_config_field_has_a_docstring(cls):
    """Attribute docstrings (the CLI's option help is generated from them)."""
    import ast
    import inspect

    tree = ast.parse(inspect.getsource(cls))
    body = tree.body[0].body
    documented = {
        stmt.target.id
        for stmt, nxt in itertools.pairwise(body)
        if isinstance(stmt, ast.AnnAssign)
        and isinstance(nxt, ast.Expr)
        and isinstance(nxt.value, ast.Constant)
        and isinstance(nxt.value.value, str)
    }
    assert documented == {f.name for f in dataclasses.fields(cls)}


def test_fifty_hertz_is_allowed():
    assert BridgeConfig(**BASE, dt=0.02).dt == 0.02


@pytest.mark.parametrize(
    "kw,match",
    [
        ({"flavor": "inav"}, "flavor: expected one of ['px4', 'ardupilot'], got 'inav'"),
        ({"obstacles": -1}, "obstacles: expected an integer 0..50, got -1"),
        ({"traffic": "radar"}, "traffic: expected one of ['local', 'global', 'adsb'], got 'radar'"),
        (
            {"obstacle_sysid_base": 250, "obstacles": 10},
            "obstacle_sysid_base: obstacles need ids 250..259, expected within 2..254",
        ),
        ({"rogue_sysid": 3}, "rogue_sysid: expected 2..254 outside the obstacle ids 2..6, got 3"),
        ({"response_time_s": -0.1}, "response_time_s: expected >= 0, got -0.1"),
    ],
)
def test_mock_config_errors(kw, match):
    with pytest.raises(ValueError, match=re.escape(match)):
        MockConfig(**kw)


def test_fault_windows_and_limits():
    w = Window.parse("2:1.5", name="--drop-heartbeats")
    assert w.contains(2.0) and w.contains(3.4) and not w.contains(3.5) and not w.contains(None)
    assert Window.parse("3", name="x").contains(1e9)
    with pytest.raises(ValueError, match=re.escape("--drop-position: expected START[:DURATION]")):
        Window.parse("soon", name="--drop-position")
    with pytest.raises(ValueError, match=re.escape("loss_pct: expected 0..100, got 120")):
        FaultConfig(loss_pct=120)
    with pytest.raises(ValueError, match=re.escape("latency_s")):
        FaultConfig(latency_s=-1)
