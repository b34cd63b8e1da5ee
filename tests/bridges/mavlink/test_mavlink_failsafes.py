"""Each fail-safe triggered by the mock's fault injection (mock in a thread, real UDP)."""

from __future__ import annotations

import numpy as np
import pytest

from cdplan.bridges.mavlink import FaultConfig, Window, load_planner

pytestmark = pytest.mark.slow


KEY = bytes(range(32))


class FlakyPlanner:
    """Straight to the goal, but misbehaves on chosen calls: raise / NaN / far too fast."""

    def __init__(self, raise_on=(), nan_on=(), fast_on=()):
        self.inner, _ = load_planner("straight")
        self.raise_on, self.nan_on, self.fast_on = set(raise_on), set(nan_on), set(fast_on)
        self.calls = 0

    def reset(self):
        self.inner.reset()

    def __call__(self, obs):
        self.calls += 1
        if self.calls in self.raise_on:
            raise RuntimeError(f"planner failure at call {self.calls}")
        v = self.inner(obs)
        if self.calls in self.nan_on:
            v[:] = np.nan
        if self.calls in self.fast_on:
            v[:] = [50.0, -80.0]
        return v


def test_stale_own_position_hovers_then_flight_goes_on(flight):
    f = flight(mock_kw={"faults": FaultConfig(position_dropout=Window(0.5, 1.2))})
    r = f.report
    assert r.outcome == "reached", r.to_text()
    assert r.stale_position_ticks >= 2 and r.hover_ticks >= r.stale_position_ticks
    assert any("own position stale" in e for e in r.events)
    sp = f.setpoints()
    t0 = f.mock.scenario_start_s
    window = sp[(sp[:, 0] > t0 + 1.15) & (sp[:, 0] < t0 + 1.7)]
    assert len(window) >= 1 and np.all(window[:, 2:5] == 0.0)  # hover = zero velocity


def test_planner_exception_nan_and_over_limit_commands(flight):
    # calls 3-5 raise (-> hover); 2 and 7 return NaN, 8-10 return 94 m/s (-> clamped)
    planner = FlakyPlanner(raise_on={3, 4, 5}, nan_on={2, 7}, fast_on={8, 9, 10})
    f = flight(planner=planner, bridge_kw={"max_speed": 1.0, "max_vertical_speed": 0.5})
    r = f.report
    assert r.outcome == "reached", r.to_text()
    assert r.planner_errors == 3 and r.hover_ticks == 3
    assert any("planner raised RuntimeError: planner failure at call 3" in e for e in r.events)
    sp = f.setpoints()
    assert len(sp) > 10 and np.all(np.isfinite(sp[:, 2:5]))
    speed = np.linalg.norm(sp[:, 2:5], axis=1)
    assert speed.max() <= 1.0 + 1e-6  # float32 on the wire
    assert np.all(np.abs(sp[:, 4]) <= 0.5 + 1e-6)
    assert r.clamped_setpoints == 5  # two NaN, three too fast


def test_heartbeat_loss_stops_commanding_and_aborts(flight):
    f = flight(
        mock_kw={"faults": FaultConfig(heartbeat_dropout=Window(0.3))},
        bridge_kw={"goal_world": (0.0, 3.0)},
        linger_s=1.5,
    )
    r = f.report
    assert r.outcome == "aborted" and r.exit_code == 3
    assert "vehicle heartbeat lost" in r.reason and "stopped commanding" in r.reason
    last_setpoint = f.setpoints()[-1, 0]
    # last heartbeat at t0 + 0.3 at the latest, timeout 1.5 s, one tick of slack
    assert last_setpoint <= f.mock.scenario_start_s + 0.3 + 1.5 + 0.5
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
