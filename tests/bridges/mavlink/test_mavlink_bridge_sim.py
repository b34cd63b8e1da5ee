"""The tick and every fail-safe on an injected clock and a simulated wire: deterministic.

``sim_flight`` (conftest.py) flies the real bridge against a ``MockVehicle`` behind a fake
transport whose ``wait`` advances a fake clock, so timings are exact and a flight takes about
0.1 s of CPU. Loopback flights over real UDP are in test_mavlink_failsafes.py.
"""

from __future__ import annotations

import re

import numpy as np
import pytest

from cdplan.bridges.mavlink import _protocol as P
from cdplan.bridges.mavlink._planners import load_planner

DT = 0.25
HB_PERIOD = 0.2  # the simulated vehicle's 5 Hz heartbeat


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
        v = np.array(self.inner(obs), dtype=np.float64)
        if self.calls in self.nan_on:
            v[:] = np.nan
        if self.calls in self.fast_on:
            v[:] = [50.0, -80.0]
        return v


def at(mark: str, after_s: float, action):
    """A script that runs ``action(sim)`` once, ``after_s`` seconds after ``mark``."""
    done = []

    def script(sim):
        if not done and sim.within(mark, after_s):
            done.append(sim.clock.t)
            sim.marks["action"] = sim.clock.t
            action(sim)

    return script


def zero(sp: np.ndarray) -> np.ndarray:
    return np.all(sp[:, 1:] == 0.0, axis=1)


@pytest.mark.parametrize("flavor", ["px4", "ardupilot"])
def test_flight_reaches_the_goal_and_is_deterministic(sim_flight, flavor):
    a, b = sim_flight(flavor=flavor), sim_flight(flavor=flavor)
    r = a.report
    assert r.outcome == "reached" and r.exit_code == 0 and r.flavor == flavor, r.to_text()
    assert r.tick_period_mean_s == pytest.approx(DT, abs=0.011)
    assert r.hover_ticks == r.stale_position_ticks == r.planner_errors == 0
    assert r.to_dict() == b.report.to_dict()  # same clock, same wire: the same flight


def test_stale_position_in_flight_hovers_then_goes_on(sim_flight):
    # no own position from 0.5 s to 2.0 s after airborne; timeout 0.5 s
    f = sim_flight(drop_position=lambda s: s.within("airborne", 0.5, 1.5))
    r, sp = f.report, f.setpoints()
    assert r.outcome == "reached", r.to_text()
    t0 = f.sim.marks["airborne"]
    plan = sp[
        (sp[:, 0] >= f.bridge.flight.plan_start[0]) & (sp[:, 0] < f.bridge.flight.plan_end[0])
    ]
    hovers = plan[zero(plan)]
    # every hover lies in the stale span (last position + 0.5 s .. positions back), and the
    # whole stale span hovered: 1.5 s window - 0.5 s timeout = 1 s, four ticks at 0.25 s
    assert len(hovers) == r.stale_position_ticks == r.hover_ticks == 4
    assert np.all((hovers[:, 0] > t0 + 0.5 + 0.5) & (hovers[:, 0] < t0 + 2.0 + DT))
    inside = plan[(plan[:, 0] > t0 + 1.0 + 1e-6) & (plan[:, 0] < t0 + 2.0)]
    assert np.all(zero(inside))
    assert any(re.search(r"own position stale \(0\.5\d s\) during the flight: hover", e)
               for e in r.events)  # fmt: skip


def test_stale_position_during_the_climb_hovers_then_climbs_on(sim_flight):
    f = sim_flight(drop_position=lambda s: s.within("armed", 0.2, 1.0))
    r, sp = f.report, f.setpoints()
    assert r.outcome == "reached", r.to_text()
    armed = f.sim.marks["armed"]
    blind = sp[(sp[:, 0] > armed + 0.2 + 0.5 + 1e-6) & (sp[:, 0] < armed + 1.2)]
    assert len(blind) == 2 and np.all(zero(blind))  # climbing blind: hover
    assert r.stale_position_ticks == r.hover_ticks == 2
    assert any("during the climb: hover" in e for e in r.events)
    assert f.bridge.flight.plan_start[0] > armed + 1.2  # the climb waited for positions


def test_heartbeat_loss_stops_commanding_within_the_timeout(sim_flight):
    f = sim_flight(
        drop_heartbeat=lambda s: s.within("airborne", 0.3), bridge_kw={"goal_world": (0.0, 3.0)}
    )
    r = f.report
    assert r.outcome == "aborted" and r.exit_code == 3
    assert re.fullmatch(
        r"vehicle heartbeat lost: none from system 1 for 1\.5 s \(limit 1\.5 s\); "
        r"stopped commanding",
        r.reason,
    )
    last_hb, last_sp = f.sim.heartbeats_sent[-1], f.setpoints()[-1, 0]
    # commanding stops at the first tick after last heartbeat + 1.5 s: no slack needed
    assert last_hb + 1.5 - DT <= last_sp <= last_hb + 1.5 + 0.05
    assert not np.any(zero(f.setpoints()[-3:]))  # no hover: the vehicle falls back itself


def test_planner_exception_nan_and_over_limit_commands(sim_flight):
    # calls 3-5 raise (-> hover); 2 and 7 return NaN, 8-10 return 94 m/s (-> clamped)
    planner = FlakyPlanner(raise_on={3, 4, 5}, nan_on={2, 7}, fast_on={8, 9, 10})
    f = sim_flight(planner=planner, bridge_kw={"max_speed": 1.0, "max_vertical_speed": 0.5})
    r, sp = f.report, f.setpoints()
    assert r.outcome == "reached", r.to_text()
    assert r.planner_errors == 3 and r.hover_ticks == 3 and r.clamped_setpoints == 5
    assert [e.split(" ", 1)[1] for e in r.events if "planner raised" in e] == [
        f"planner raised RuntimeError: planner failure at call {i}: hover" for i in (3, 4, 5)
    ]
    assert np.all(np.isfinite(sp[:, 1:]))
    assert np.linalg.norm(sp[:, 1:], axis=1).max() <= 1.0 and np.abs(sp[:, 3]).max() <= 0.5


POSCTL = P.px4_custom_mode(P.PX4_MAIN_POSCTL)


def _set_mode(mode: int):
    def action(sim):
        sim.vehicle.custom_mode = mode  # the pilot flips the mode switch

    return action


@pytest.mark.parametrize(
    "flavor,action,reason",
    [
        (
            "px4",
            _set_mode(POSCTL),
            "vehicle left OFFBOARD (now PX4 main mode 3 sub 0); stopped commanding "
            "(pilot takeover or autopilot fail-safe)",
        ),
        (
            "ardupilot",
            _set_mode(P.APM_LOITER),
            "vehicle left GUIDED (now ArduPilot mode 5); stopped commanding "
            "(pilot takeover or autopilot fail-safe)",
        ),
        (
            "px4",
            lambda sim: sim.vehicle.on_command(P.CMD_COMPONENT_ARM_DISARM, (0, 21196)),
            "vehicle disarmed during the flight; stopped commanding",
        ),
    ],
    ids=["px4-leaves-offboard", "ardupilot-leaves-guided", "disarmed-in-flight"],
)
def test_pilot_takeover_stops_commanding(sim_flight, flavor, action, reason):
    f = sim_flight(
        flavor=flavor, script=at("airborne", 0.8, action), bridge_kw={"goal_world": (0.0, 3.0)}
    )
    r = f.report
    assert r.outcome == "aborted" and r.exit_code == 3 and r.reason == reason, r.to_text()
    took_over, sp = f.sim.marks["action"], f.setpoints()
    # seen in the next heartbeat, acted on at the next tick; nothing sent after that
    assert took_over - DT < sp[-1, 0] <= took_over + HB_PERIOD + DT
    assert not np.any(zero(sp[sp[:, 0] > took_over - 1.0]))  # no hover after a takeover
    assert r.events[-1].endswith(reason)


def test_pilot_takeover_during_the_final_hover_ends_it(sim_flight):
    f = sim_flight(bridge_kw={"hover_s": 3.0}, script=lambda s: None)
    plan_end = f.bridge.flight.plan_end[0]
    g = sim_flight(
        bridge_kw={"hover_s": 3.0},
        script=lambda s: s.clock.t >= plan_end + 0.5 and _set_mode(POSCTL)(s),
    )
    assert g.report.outcome == "reached"  # the goal was reached; the hover was cut short
    assert any("hover ended early: vehicle left OFFBOARD" in e for e in g.report.events)
    assert g.setpoints()[-1, 0] <= plan_end + 0.5 + HB_PERIOD + DT
    assert f.setpoints()[-1, 0] >= plan_end + 3.0 - DT - 0.01  # without: the full 3 s


def _fail(send: bool):
    def action(sim):
        sim.fail_recv = True
        sim.fail_send = send

    return action


def test_link_error_tries_to_hover_then_stops(sim_flight):
    f = sim_flight(script=at("airborne", 1.0, _fail(send=False)))
    r, sp = f.report, f.setpoints()
    assert r.outcome == "aborted" and r.exit_code == 3
    assert r.reason == ("link error: simulated link failure (read); tried to hover, then stopped")
    after = sp[sp[:, 0] >= f.sim.marks["action"]]
    assert len(after) == 3 and np.all(zero(after))  # hover_s 0.5 s at dt 0.25 s
    assert r.events[-1].endswith("hovered 0.5 s after the link error; stopped")


def test_link_error_with_a_dead_link_stops_cleanly(sim_flight):
    f = sim_flight(script=at("airborne", 1.0, _fail(send=True)))
    r = f.report
    assert r.outcome == "aborted" and r.reason.startswith("link error: simulated link failure")
    assert f.setpoints()[-1, 0] < f.sim.marks["action"]
    assert r.events[-1].endswith(
        "hover after the link error failed: simulated link failure (write)"
    )


def test_progress_lines_about_once_a_second(sim_flight):
    from cdplan.bridges.mavlink._progress import ProgressPrinter

    lines: list[str] = []
    f = sim_flight(on_tick=ProgressPrinter(write=lines.append), bridge_kw={"hover_s": 2.0})
    assert f.report.outcome == "reached"
    pattern = (
        r"t= *(\d+\.\d)s (setup|climb|plan|hover) +pos \([+-]\d+\.\d\d, [+-]\d+\.\d\d\) m  "
        r"alt -?\d+\.\d\d m  \d+\.\d\d m to goal  \d+\.\d\d m/s  min sep -"
    )
    parsed = [re.fullmatch(pattern, line) for line in lines]
    assert all(parsed), lines
    phases = [m.group(2) for m in parsed]
    assert phases[0] == "climb" and "plan" in phases and phases[-1] == "hover"
    times = np.array([float(m.group(1)) for m in parsed])
    same_phase = np.array(phases[1:]) == np.array(phases[:-1])
    gaps = np.diff(times)[same_phase]
    assert np.all(gaps >= 0.95) and np.all(gaps <= 1.3)  # about once a second, per phase


def test_model_dt_must_match_the_bridge_dt():
    from cdplan.bridges.mavlink import BridgeConfig, MavlinkBridge
    from cdplan.cli import main
    from cdplan.runtime import Planner

    config = BridgeConfig(connection="udpin:127.0.0.1:14540", goal_world=(0.0, 4.0), dt=0.1)
    message = (
        "dt (--dt): expected the model's dt 0.25 s (planner.spec.dt, the tick it was trained "
        "at), got 0.1 s; only the baselines orca and straight plan at another tick"
    )
    with pytest.raises(ValueError, match=re.escape(message)):
        MavlinkBridge(config=config, planner=Planner.load())
    MavlinkBridge(config=config, planner=load_planner("orca", dt=0.1)[0])  # baselines: any dt
    assert main(["mavlink", "--goal", "0,4", "--dt", "0.1"]) == 2


@pytest.mark.parametrize("name", ["cd-lstm-rl", "lstm-rl"])
def test_a_far_goal_is_flown_to_with_the_bundled_planner(sim_flight, name):
    """100 m away, no obstacles: the runtime's far-goal carrot brings the vehicle there."""
    from cdplan import Planner

    goal = (60.0, 80.0)  # 100 m from home
    f = sim_flight(
        planner=Planner.load(name),
        bridge_kw={"goal_world": goal, "start_world": (0.0, 0.0), "time_limit_s": 300.0},
    )
    r = f.report
    assert r.outcome == "reached", r.to_text()
    assert r.path_length_m <= 1.5 * 100.0
    if name == "lstm-rl":  # flies straight where the way is clear (docs/runtime.md)
        assert r.path_length_m <= 1.05 * 100.0 and r.flight_time_s <= 1.15 * 100.0 + 5.0
