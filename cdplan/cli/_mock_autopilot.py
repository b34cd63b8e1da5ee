"""``cdplan mock-autopilot``: a SITL-free PX4 / ArduPilot stand-in with ORCA obstacle vehicles."""

from __future__ import annotations

import argparse

_EPILOG = """\
examples:
  cdplan mock-autopilot --flavor px4 --connection udpout:127.0.0.1:14540 --obstacles 5
  cdplan mock-autopilot --flavor ardupilot --traffic adsb --loss 10 --latency 0.05
  cdplan mock-autopilot --flavor px4 --drop-heartbeats 3 --record mock.json

Fault windows (--drop-heartbeats, --drop-position) are START[:DURATION] seconds after the
vehicle is airborne (when the obstacles start moving); without DURATION they last to the end.
Stops on Ctrl-C / SIGTERM or after --duration, writing --record atomically.
"""


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "mock-autopilot",
        help="run a mock PX4 / ArduPilot autopilot with ORCA obstacle vehicles (MAVLink 2, UDP)",
        description="A separate process speaking real MAVLink 2 with PX4 or ArduPilot\n"
        "conventions: system 1 is the vehicle (first-order velocity response); obstacle\n"
        "vehicles (one system id and one MAVLink encoder each) cross its path, driven by the\n"
        "simulator's ORCA. Docs: docs/mavlink.md.",
        epilog=_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "--flavor",
        choices=("px4", "ardupilot"),
        default="px4",
        help="autopilot conventions: heartbeat type, custom modes, timeouts (default px4)",
    )
    p.add_argument(
        "--connection",
        default=None,
        help="pymavlink connection string; default udpout:127.0.0.1:14540 (px4) or "
        "udpout:127.0.0.1:14550 (ardupilot), where the bridge listens",
    )
    p.add_argument(
        "--obstacles",
        type=int,
        default=5,
        help="number of obstacle vehicles in the crossing scenario (default 5)",
    )
    p.add_argument(
        "--seed",
        type=int,
        default=0,
        help="seed of the scenario (test case index 0 of this seed; default 0)",
    )
    p.add_argument(
        "--scenario",
        choices=("circle-crossing", "square-crossing"),
        default="circle-crossing",
        help="obstacle scenario (default circle-crossing)",
    )
    p.add_argument(
        "--crossing-radius",
        type=float,
        default=4.0,
        help="circle radius R (m); the vehicle's home is the scenario's robot start "
        "(0, -R), its goal (0, R) is 2R north of home (default 4)",
    )
    p.add_argument(
        "--traffic",
        choices=("local", "global", "adsb"),
        default="local",
        help="how obstacles are published: LOCAL_POSITION_NED or GLOBAL_POSITION_INT "
        "from their own system ids, or ADSB_VEHICLE relayed by the vehicle "
        "(default local)",
    )
    p.add_argument(
        "--obstacle-radius", type=float, default=0.3, help="obstacle radius (m, default 0.3)"
    )
    p.add_argument(
        "--obstacle-speed",
        type=float,
        default=1.0,
        help="obstacle preferred speed (m/s, default 1)",
    )
    p.add_argument(
        "--obstacle-altitude",
        type=float,
        default=2.0,
        help="altitude the obstacles fly at (m above home, default 2)",
    )
    p.add_argument(
        "--obstacle-sysid-base",
        type=int,
        default=2,
        help="system id of the first obstacle; the others follow (default 2)",
    )
    p.add_argument(
        "--vehicle-visible",
        action="store_true",
        help="obstacles see and avoid our vehicle (default: invisible, as in training)",
    )
    p.add_argument(
        "--crowd-start",
        choices=("airborne", "immediately"),
        default="airborne",
        help="when the obstacles start moving: once the vehicle reaches 80%% of the "
        "obstacle altitude (default) or at once",
    )
    p.add_argument(
        "--heartbeat-rate",
        type=float,
        default=1.0,
        help="vehicle HEARTBEAT rate (Hz, default 1 like PX4 / ArduPilot)",
    )
    p.add_argument(
        "--position-rate",
        type=float,
        default=10.0,
        help="LOCAL_POSITION_NED rate before SET_MESSAGE_INTERVAL changes it (Hz, default 10)",
    )
    p.add_argument(
        "--obstacle-rate", type=float, default=10.0, help="obstacle position rate (Hz, default 10)"
    )
    p.add_argument(
        "--response-time",
        type=float,
        default=0.2,
        help="first-order velocity response time constant (s, default 0.2)",
    )
    p.add_argument(
        "--loss",
        type=float,
        default=0.0,
        metavar="PCT",
        help="fault: drop this percentage of packets in both directions (default 0)",
    )
    p.add_argument(
        "--latency",
        type=float,
        default=0.0,
        metavar="S",
        help="fault: delay every packet the mock sends by S seconds (default 0)",
    )
    p.add_argument(
        "--drop-heartbeats",
        default=None,
        metavar="START[:DURATION]",
        help="fault: send no vehicle HEARTBEAT in this window (s after airborne)",
    )
    p.add_argument(
        "--drop-position",
        default=None,
        metavar="START[:DURATION]",
        help="fault: send no vehicle position in this window (heartbeats go on)",
    )
    p.add_argument(
        "--rogue-sysid",
        type=int,
        default=None,
        help="fault: an extra, unconfigured system that spoofs a vehicle sitting on "
        "ours and commands it to land (a bridge must ignore it)",
    )
    p.add_argument("--fault-seed", type=int, default=0, help="seed of the packet-loss draws")
    p.add_argument(
        "--signing-key",
        default=None,
        metavar="HEX|FILE",
        help="MAVLink 2 signing: 64 hex digits or a file holding them; sign all "
        "output and reject unsigned input",
    )
    p.add_argument(
        "--duration",
        type=float,
        default=None,
        help="stop after this many seconds (default: run until Ctrl-C / SIGTERM)",
    )
    p.add_argument(
        "--record",
        default=None,
        metavar="FILE",
        help="write a JSON log of setpoints, commands and events here at exit",
    )
    p.add_argument(
        "--allow-remote", action="store_true", help="allow a non-loopback host in --connection"
    )
    p.add_argument("--quiet", action="store_true", help="print nothing but errors")


def run(args: argparse.Namespace) -> int:
    from ._checks import check_output_file

    check_output_file(args.record, flag="--record")
    import signal
    import sys

    from cdplan.bridges.mavlink import (
        FaultConfig,
        MockAutopilot,
        MockConfig,
        Window,
        load_signing_key,
    )

    faults = FaultConfig(
        loss_pct=args.loss,
        latency_s=args.latency,
        heartbeat_dropout=None
        if args.drop_heartbeats is None
        else Window.parse(args.drop_heartbeats, name="--drop-heartbeats"),
        position_dropout=None
        if args.drop_position is None
        else Window.parse(args.drop_position, name="--drop-position"),
        seed=args.fault_seed,
    )
    config = MockConfig(
        flavor=args.flavor,
        connection=args.connection,
        obstacles=args.obstacles,
        seed=args.seed,
        scenario=args.scenario,
        crossing_radius_m=args.crossing_radius,
        obstacle_radius_m=args.obstacle_radius,
        obstacle_v_pref=args.obstacle_speed,
        obstacle_altitude_m=args.obstacle_altitude,
        obstacle_sysid_base=args.obstacle_sysid_base,
        traffic=args.traffic,
        vehicle_visible=args.vehicle_visible,
        crowd_start=args.crowd_start,
        heartbeat_hz=args.heartbeat_rate,
        position_hz=args.position_rate,
        obstacle_hz=args.obstacle_rate,
        response_time_s=args.response_time,
        faults=faults,
        rogue_sysid=args.rogue_sysid,
        signing_key=None if args.signing_key is None else load_signing_key(args.signing_key),
        duration_s=args.duration,
        record=args.record,
        allow_remote=args.allow_remote,
    )
    mock = MockAutopilot(config=config)
    signal.signal(signal.SIGTERM, lambda *_: mock.stop.set())
    if not args.quiet:
        ids = (
            f"{config.obstacle_sysid_base}..{config.obstacle_sysid_base + config.obstacles - 1}"
            if config.obstacles
            else "none"
        )
        print(
            f"mock {config.flavor} autopilot: vehicle system 1 on {config.resolved_connection}; "
            f"{config.obstacles} obstacles ({config.traffic}, system ids {ids})"
            f"{'; signed' if config.signing_key else ''}",
            file=sys.stderr,
            flush=True,
        )
    log = mock.run()
    if not args.quiet:
        print(
            f"mock stopped: {len(log['setpoints'])} setpoints and {len(log['commands'])} "
            f"commands received, final mode {log['final']['mode']}, armed "
            f"{log['final']['armed']}",
            file=sys.stderr,
        )
    return 0
