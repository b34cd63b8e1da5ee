"""``cdplan mavlink`` / ``mock-autopilot``: options generated from BridgeConfig / MockConfig."""

from __future__ import annotations

import dataclasses
import re

import pytest

from cdplan.bridges.mavlink import BridgeConfig, FaultConfig, MockConfig, Window
from cdplan.cli import build_parser, main
from cdplan.cli._mavlink import bridge_config
from cdplan.cli._mock_autopilot import mock_config

KEY = "ab" * 32

# Every flag the two commands had when their options were written out by hand.
OLD_MAVLINK_FLAGS = (
    "--mock --mock-arg --obstacles --seed --connection --flavor --allow-remote --signing-key "
    "--vehicle-sysid --source-system --connect-timeout --heartbeat-timeout --setup-timeout "
    "--goal --start --altitude --planner --dt --v-pref --radius --max-speed "
    "--max-vertical-speed --goal-tolerance --time-limit --on-goal --position-timeout "
    "--position-rate --obstacle-sysids --traffic-sysids --obstacle-radius --traffic-radius "
    "--obstacle-timeout --vertical-band --json --trajectory --quiet --view --view-port"
).split()
OLD_MOCK_FLAGS = (
    "--flavor --connection --obstacles --seed --scenario --crossing-radius --traffic "
    "--obstacle-radius --obstacle-speed --obstacle-altitude --obstacle-sysid-base "
    "--vehicle-visible --crowd-start --heartbeat-rate --position-rate --obstacle-rate "
    "--response-time --loss --latency --drop-heartbeats --drop-position --rogue-sysid "
    "--fault-seed --signing-key --duration --record --allow-remote --quiet"
).split()


def _subparser(command: str):
    parser = build_parser()
    (sub,) = [a for a in parser._actions if a.dest == "command"]
    return sub.choices[command]


def _dests_and_flags(command: str) -> tuple[set[str], set[str]]:
    actions = _subparser(command)._actions
    return {a.dest for a in actions}, {s for a in actions for s in a.option_strings}


@pytest.mark.parametrize(
    ("command", "fields", "old_flags"),
    [
        (
            "mavlink",
            {f.name for f in dataclasses.fields(BridgeConfig)} - {"connection", "trajectory_csv"},
            OLD_MAVLINK_FLAGS,
        ),
        (
            "mock-autopilot",
            {f.name for f in dataclasses.fields(MockConfig)} - {"faults"}
            | {"fault_" + f.name for f in dataclasses.fields(FaultConfig)},
            OLD_MOCK_FLAGS,
        ),
    ],
)
def test_every_config_field_is_an_option_and_every_old_flag_remains(command, fields, old_flags):
    dests, flags = _dests_and_flags(command)
    assert fields <= dests
    assert set(old_flags) <= flags


def _mavlink(*argv: str):
    return bridge_config(build_parser().parse_args(["mavlink", *argv]))


def test_mavlink_defaults_and_the_command_filled_fields():
    config, key = _mavlink("--goal", "1,5")
    assert key is None and config == BridgeConfig(
        connection="udpin:127.0.0.1:14540", goal_world=(1.0, 5.0)
    )
    config, _ = _mavlink("--mock", "ardupilot", "--v-pref", "0.8")
    assert (config.goal_world, config.start_world) == ((0.0, 4.0), (0.0, -4.0))
    assert (config.flavor, config.connection, config.max_speed) == (
        "ardupilot",
        "udpin:127.0.0.1:0",
        0.8,
    )
    config, _ = _mavlink("--goal", "0,4", "--flavor", "ardupilot", "--trajectory", "t.csv")
    assert config.connection == "udpin:127.0.0.1:14550" and config.trajectory_csv == "t.csv"


def test_mock_obstacle_vehicles_are_all_heard():
    # a long route flies one set per patch (3 x 5 here): all 15 ids, not only the default 2-11
    config, _ = _mavlink("--mock", "px4", "--scenario", "long-route", "--route-length", "120")
    assert config.obstacle_sysids == tuple(range(2, 17))
    config, _ = _mavlink("--mock", "px4")
    assert config.obstacle_sysids == tuple(range(2, 12))
    config, _ = _mavlink("--mock", "px4", "--scenario", "long-route", "--obstacle-sysids", "2-4")
    assert config.obstacle_sysids == (2, 3, 4)


def test_mavlink_options_reach_the_config():
    config, key = _mavlink(
        *("--goal", "0,4", "--start", "1,-1", "--altitude", "3", "--dt", "0.5"),
        *("--v-pref", "1.5", "--max-speed", "2", "--goal-tolerance", "0.5"),
        *("--time-limit", "9", "--on-goal", "land", "--obstacle-sysids", "2-4,9"),
        *("--traffic-sysids", "7", "--vertical-band", "none", "--hover-s", "2"),
        *("--heartbeat-timeout", "4", "--position-rate", "10", "--signing-key", KEY),
        *("--allow-remote", "--source-system", "250"),
    )
    assert key == KEY and config.signing_key == bytes.fromhex(KEY)
    assert dataclasses.asdict(config) | {"signing_key": None} == dataclasses.asdict(
        BridgeConfig(
            connection="udpin:127.0.0.1:14540",
            goal_world=(0.0, 4.0),
            start_world=(1.0, -1.0),
            altitude_m=3.0,
            dt=0.5,
            v_pref=1.5,
            max_speed=2.0,
            goal_tolerance_m=0.5,
            time_limit_s=9.0,
            on_goal="land",
            obstacle_sysids=(2, 3, 4, 9),
            traffic_sysids=(7,),
            vertical_band_m=None,
            hover_s=2.0,
            heartbeat_timeout_s=4.0,
            position_rate_hz=10.0,
            allow_remote=True,
            source_system=250,
        )
    )


def test_mock_options_reach_the_config():
    args = build_parser().parse_args(
        [
            "mock-autopilot",
            *("--flavor", "ardupilot", "--obstacles", "2", "--crossing-radius", "3"),
            *("--obstacle-speed", "0.5", "--heartbeat-rate", "5", "--vehicle-visible"),
            *("--loss", "10", "--drop-heartbeats", "3:2", "--fault-seed", "4"),
            *("--duration", "7", "--record", "m.json", "--physics-hz", "100"),
        ]
    )
    assert mock_config(args) == MockConfig(
        flavor="ardupilot",
        obstacles=2,
        crossing_radius_m=3.0,
        obstacle_v_pref=0.5,
        heartbeat_hz=5.0,
        vehicle_visible=True,
        faults=FaultConfig(loss_pct=10.0, heartbeat_dropout=Window(3.0, 2.0), seed=4),
        duration_s=7.0,
        record="m.json",
        physics_hz=100.0,
    )


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (
            ["mavlink", "--goal", "0,4", "--altitude", "-1"],
            "altitude_m (--altitude): expected > 0, got -1.0",
        ),
        (
            ["mavlink", "--goal", "0,4", "--obstacle-sysids", "1-3"],
            "obstacle_sysids (--obstacle-sysids): must not contain the vehicle's system id 1",
        ),
        (["mavlink", "--connection", "udpin:127.0.0.1:14540"], "--goal: required unless --mock"),
        (["mock-autopilot", "--obstacles", "99"], "obstacles (--obstacles): expected an integer"),
        (["mock-autopilot", "--loss", "200"], "loss_pct (--loss): expected 0..100, got 200.0"),
    ],
)
def test_config_errors_are_one_line_naming_the_flag(argv, message, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"cdplan {argv[0]}: error: {message}") and err.count("\n") == 1


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["mavlink", "--goal", "0,4,1"], "argument --goal: invalid tuple value: '0,4,1'"),
        (
            ["mavlink", "--goal", "0,4", "--obstacle-sysids", "x"],
            "argument --obstacle-sysids: expected system ids like 2-11,20, got 'x'",
        ),
        (
            ["mock-autopilot", "--drop-position", "soon"],
            "argument --drop-position: position_dropout: expected START[:DURATION] in seconds, "
            "got 'soon'",
        ),
    ],
)
def test_bad_option_values_are_argparse_errors(argv, message, capsys):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    assert capsys.readouterr().err.splitlines()[-1] == f"cdplan {argv[0]}: error: {message}"


def test_signing_key_errors_name_the_key(capsys):
    assert main(["mock-autopilot", "--signing-key", "zz"]) == 2
    assert re.fullmatch(r"cdplan mock-autopilot: error: signing key: .*\n", capsys.readouterr().err)
