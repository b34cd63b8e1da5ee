"""``cdplan mavlink``: fly a PX4 / ArduPilot vehicle with the planner (a mock with ``--mock``)."""

from __future__ import annotations

import argparse

_EPILOG = """\
examples:
  cdplan mavlink --mock px4                      # mock + bridge: (0,-4) -> (0,4) at 2 m
  cdplan mavlink --mock ardupilot --json report.json --trajectory flight.csv
  cdplan mavlink --connection udpin:127.0.0.1:14540 --goal 0,4 --altitude 2   # PX4 SITL
  cdplan mavlink --connection udpin:127.0.0.1:14550 --goal 0,4 --flavor ardupilot
  cdplan mavlink --connection /dev/ttyACM0,921600 --goal 5,0 --signing-key key.hex

Frames: planner x = East, y = North (metres); --start names the planner-frame point where the
vehicle is when the flight begins (default 0,0: --goal is relative to the start).
Exit status: 0 goal reached; 1 collision or timeout; 3 aborted (heartbeat lost, mode refused
or left, setup failed); 130 Ctrl-C (after hovering); 2 bad arguments.
"""


def _pair(text: str) -> tuple[float, float]:
    parts = str(text).split(",")
    try:
        if len(parts) != 2:
            raise ValueError
        return float(parts[0]), float(parts[1])
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected X,Y in metres, got {text!r}") from None


def _ids(text: str) -> tuple[int, ...]:
    out: list[int] = []
    try:
        for part in str(text).split(","):
            part = part.strip()
            if not part:
                continue
            lo, sep, hi = part.partition("-")
            out.extend(range(int(lo), int(hi) + 1) if sep else [int(lo)])
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected system ids like 2-11,20, got {text!r}"
        ) from None
    return tuple(out)


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "mavlink",
        help="fly a PX4 / ArduPilot vehicle with the planner over MAVLink (or a mock: --mock)",
        description="MAVLink 2 bridge: waits for the vehicle, takes off (PX4: OFFBOARD + arm;\n"
        "ArduPilot: GUIDED + arm + takeoff), streams the planner's velocity setpoints every\n"
        "tick with obstacles from other MAVLink systems / ADS-B, and prints a flight report.\n"
        "Docs: docs/mavlink.md.",
        epilog=_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    g = p.add_argument_group("connection")
    g.add_argument(
        "--mock",
        choices=("px4", "ardupilot"),
        default=None,
        help="start `cdplan mock-autopilot --flavor MOCK` as a child process on a "
        "free loopback port and fly it (defaults --start 0,-4 --goal 0,4)",
    )
    g.add_argument(
        "--mock-arg",
        action="append",
        default=[],
        metavar="ARG",
        help="extra option for the mock (repeat; e.g. --mock-arg=--loss=10)",
    )
    g.add_argument(
        "--obstacles",
        type=int,
        default=5,
        help="with --mock: number of obstacle vehicles (default 5)",
    )
    g.add_argument("--seed", type=int, default=0, help="with --mock: scenario seed (default 0)")
    g.add_argument(
        "--connection",
        default=None,
        help="pymavlink connection string (udpin:/udpout:/tcp:/tcpin:HOST:PORT or a "
        "serial device[,BAUD]); default udpin:127.0.0.1:14540 (PX4 SITL), "
        "udpin:127.0.0.1:14550 with --flavor ardupilot",
    )
    g.add_argument(
        "--flavor",
        choices=("auto", "px4", "ardupilot"),
        default="auto",
        help="expected autopilot; auto detects it from the heartbeat (default)",
    )
    g.add_argument(
        "--allow-remote",
        action="store_true",
        help="allow non-loopback hosts in --connection (default: loopback only)",
    )
    g.add_argument(
        "--signing-key",
        default=None,
        metavar="HEX|FILE",
        help="MAVLink 2 signing key: 64 hex digits or a file with them; sign all "
        "output and reject unsigned input",
    )
    g.add_argument(
        "--vehicle-sysid", type=int, default=1, help="system id of the vehicle to fly (default 1)"
    )
    g.add_argument(
        "--source-system",
        type=int,
        default=255,
        help="our own system id (component 191, onboard computer; default 255)",
    )
    g.add_argument(
        "--connect-timeout",
        type=float,
        default=15.0,
        help="seconds to wait for the vehicle's first heartbeat (default 15)",
    )
    g.add_argument(
        "--heartbeat-timeout",
        type=float,
        default=3.0,
        help="abort when no vehicle heartbeat arrives for this long (s, default 3)",
    )
    g.add_argument(
        "--setup-timeout",
        type=float,
        default=30.0,
        help="seconds allowed for each of mode switch, arming and climb (default 30)",
    )

    g = p.add_argument_group("flight")
    g.add_argument(
        "--goal",
        type=_pair,
        default=None,
        metavar="X,Y",
        help="goal in the planner frame (x = East, y = North, m); required without --mock",
    )
    g.add_argument(
        "--start",
        type=_pair,
        default=None,
        metavar="X,Y",
        help="planner-frame name of the vehicle's start position (default 0,0; 0,-4 with --mock)",
    )
    g.add_argument(
        "--altitude",
        type=float,
        default=2.0,
        help="flight altitude above the EKF origin (m, default 2)",
    )
    g.add_argument(
        "--planner",
        default="bundled",
        help="bundled (default: the causal CD-LSTM-RL planner), a bundled name "
        "(cd-lstm-rl, lstm-rl), a path to an .onnx planner, or a baseline: orca, "
        "straight",
    )
    g.add_argument(
        "--dt",
        type=float,
        default=0.25,
        help="planner tick (s), 0.02 (50 Hz) .. 1; must be the model's dt (0.25, default); "
        "the baselines orca / straight take any",
    )
    g.add_argument(
        "--v-pref",
        type=float,
        default=1.0,
        help="preferred speed given to the planner (m/s, default 1)",
    )
    g.add_argument(
        "--radius",
        type=float,
        default=0.3,
        help="vehicle radius for planning and separation (m, default 0.3)",
    )
    g.add_argument(
        "--max-speed",
        type=float,
        default=None,
        help="hard limit on every setpoint's speed (m/s; default = --v-pref)",
    )
    g.add_argument(
        "--max-vertical-speed",
        type=float,
        default=1.0,
        help="limit on vertical setpoint speed (m/s, default 1)",
    )
    g.add_argument(
        "--goal-tolerance",
        type=float,
        default=None,
        help="goal reached within this distance (m; default = --radius)",
    )
    g.add_argument(
        "--time-limit",
        type=float,
        default=30.0,
        help="timeout of the planning phase (s, default 30)",
    )
    g.add_argument(
        "--on-goal",
        choices=("hover", "land", "rtl"),
        default="hover",
        help="at the goal: hover (default), land, or return to launch",
    )
    g.add_argument(
        "--position-timeout",
        type=float,
        default=0.5,
        help="own position older than this (s) is stale -> hover (default 0.5)",
    )
    g.add_argument(
        "--position-rate",
        type=float,
        default=20.0,
        help="LOCAL_POSITION_NED rate requested from the vehicle (Hz, default 20)",
    )

    g = p.add_argument_group("obstacles")
    g.add_argument(
        "--obstacle-sysids",
        type=_ids,
        default=tuple(range(2, 12)),
        metavar="IDS",
        help="system ids whose LOCAL_POSITION_NED / GLOBAL_POSITION_INT are "
        "obstacles, e.g. 2-11,20 (default 2-11); all other ids are ignored",
    )
    g.add_argument(
        "--traffic-sysids",
        type=_ids,
        default=None,
        metavar="IDS",
        help="system ids whose ADSB_VEHICLE reports are obstacles (default: the vehicle's own id)",
    )
    g.add_argument(
        "--obstacle-radius",
        type=float,
        default=0.3,
        help="radius of MAVLink obstacle vehicles (m, default 0.3)",
    )
    g.add_argument(
        "--traffic-radius", type=float, default=0.3, help="radius of ADS-B traffic (m, default 0.3)"
    )
    g.add_argument(
        "--obstacle-timeout",
        type=float,
        default=2.0,
        help="forget an obstacle not heard from for this long (s, default 2)",
    )
    g.add_argument(
        "--vertical-band",
        type=float,
        default=10.0,
        help="ignore obstacles more than this far above / below us (m, default 10)",
    )

    g = p.add_argument_group("output")
    g.add_argument(
        "--json",
        default=None,
        metavar="REPORT",
        help="write the flight report as JSON here (atomically)",
    )
    g.add_argument(
        "--trajectory",
        default=None,
        metavar="CSV",
        help="write the trajectory log (own vehicle and obstacles per tick) here",
    )
    g.add_argument(
        "--quiet",
        action="store_true",
        help="no progress lines (about one a second, on stderr), only the report",
    )
    g.add_argument(
        "--view",
        action="store_true",
        help="show the flight live in the 3D viewer (viser, needs the [viz] extra) on "
        "http://127.0.0.1:VIEW_PORT",
    )
    g.add_argument(
        "--view-port", type=int, default=8080, help="port of --view (default 8080; next free)"
    )


def run(args: argparse.Namespace) -> int:
    from ._checks import check_output_file

    check_output_file(args.json, flag="--json")
    check_output_file(args.trajectory, flag="--trajectory")
    import sys
    from typing import Any

    from cdplan.bridges.mavlink import (
        DEFAULT_CONNECTIONS,
        BridgeConfig,
        MavlinkBridge,
        MockProcess,
        bound_port,
        load_planner,
        load_signing_key,
        open_link,
        parse_connection,
        write_report_json,
    )

    if args.mock is None and args.goal is None:
        raise ValueError("--goal: required unless --mock is given (X,Y in the planner frame)")
    if args.mock is not None and args.connection is not None:
        raise ValueError("--connection: not used with --mock (the mock gets a free local port)")
    start = args.start or ((0.0, -4.0) if args.mock else (0.0, 0.0))
    goal = args.goal or (0.0, 4.0)
    key = None if args.signing_key is None else load_signing_key(args.signing_key)
    if args.mock is not None:
        connection = "udpin:127.0.0.1:0"
        flavor = args.mock if args.flavor == "auto" else args.flavor
    else:
        flavor = args.flavor
        connection = (
            args.connection or DEFAULT_CONNECTIONS["ardupilot" if flavor == "ardupilot" else "px4"]
        )
    config = BridgeConfig(
        connection=connection,
        goal_world=goal,
        start_world=start,
        altitude_m=args.altitude,
        dt=args.dt,
        v_pref=args.v_pref,
        radius=args.radius,
        max_speed=args.v_pref if args.max_speed is None else args.max_speed,
        max_vertical_speed=args.max_vertical_speed,
        goal_tolerance_m=args.goal_tolerance,
        time_limit_s=args.time_limit,
        flavor=flavor,
        vehicle_sysid=args.vehicle_sysid,
        obstacle_sysids=args.obstacle_sysids,
        traffic_sysids=args.traffic_sysids,
        obstacle_radius=args.obstacle_radius,
        traffic_radius=args.traffic_radius,
        obstacle_timeout_s=args.obstacle_timeout,
        vertical_band_m=args.vertical_band,
        position_timeout_s=args.position_timeout,
        heartbeat_timeout_s=args.heartbeat_timeout,
        connect_timeout_s=args.connect_timeout,
        setup_timeout_s=args.setup_timeout,
        position_rate_hz=args.position_rate,
        on_goal=args.on_goal,
        signing_key=key,
        allow_remote=args.allow_remote,
        source_system=args.source_system,
        trajectory_csv=args.trajectory,
    )
    planner, label = load_planner(args.planner, dt=args.dt)

    from cdplan.bridges.mavlink import ProgressPrinter

    def err(line: str) -> None:
        print(line, file=sys.stderr, flush=True)

    progress = ProgressPrinter(write=err, prefix="cdplan mavlink: ")

    def log(msg: str) -> None:
        if not args.quiet:
            err(f"cdplan mavlink: {msg}")

    view = None
    if args.view:
        from cdplan.viz import FlightView

        view = FlightView.serve(
            port=args.view_port, name=label, radius=args.radius, v_pref=args.v_pref, dt=args.dt
        )
        err(f"cdplan mavlink: viewer at {view.url}")

    def on_tick(state: Any) -> None:
        if not args.quiet:
            progress(state)
        if view is not None:
            view.on_tick(state)

    link = open_link(
        parse_connection(connection, allow_remote=args.allow_remote),
        source_system=config.source_system,
        source_component=config.source_component,
    )
    mock = None
    if args.mock is not None:
        port = bound_port(link)
        extra = ["--obstacles", str(args.obstacles), "--seed", str(args.seed), "--quiet"]
        if args.signing_key is not None:
            extra += ["--signing-key", args.signing_key]
        mock = MockProcess(flavor=args.mock, port=port, args=[*extra, *args.mock_arg]).start()
        log(f"started mock {args.mock} autopilot (pid {mock.proc.pid}) -> udp port {port}")
    bridge = MavlinkBridge(
        config=config, planner=planner, planner_name=label, link=link, log=log, on_tick=on_tick
    )
    try:
        report = bridge.fly()
    finally:
        bridge.close()
        if mock is not None:
            mock.stop()
        if view is not None:
            view.close()
    if mock is not None and report.outcome == "aborted" and mock.log_text.strip():
        print("mock autopilot output:\n" + mock.log_text[-2000:], file=sys.stderr)
    print(report.to_text())
    if args.json:
        write_report_json(report, args.json)
    return 130 if bridge.interrupted else report.exit_code
