"""``cdplan mavlink``: fly a PX4 / ArduPilot vehicle with the planner (a mock with ``--mock``)."""

from __future__ import annotations

import argparse
import contextlib
import signal
import threading
from collections.abc import Iterator
from typing import Any

from cdplan._scenarios import SCENARIOS

from ._dataclass_args import DataclassOptions
from ._mock_autopilot import SIGNING_KEY_OPTION, signing_key

EPILOG = """\
examples:
  cdplan mavlink --mock px4                      # mock + bridge: (0,-4) -> (0,4) at 2 m
  cdplan mavlink --mock ardupilot --json report.json --trajectory flight.csv
  cdplan mavlink --connection udpin:127.0.0.1:14540 --goal 0,4 --altitude 2   # PX4 SITL
  cdplan mavlink --connection udpin:127.0.0.1:14550 --goal 0,4 --flavor ardupilot
  cdplan mavlink --connection /dev/ttyACM0,921600 --goal 5,0 --signing-key key.hex

Frames: planner x = East, y = North (metres); --start names the planner-frame point where the
vehicle is when the flight begins (default 0,0: --goal is relative to the start).
Exit status: 0 goal reached; 1 collision or timeout; 3 aborted (heartbeat lost, mode refused
or left, setup failed); 130 Ctrl-C or SIGTERM (after hovering); 2 bad arguments.
"""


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


def _options() -> DataclassOptions[Any]:
    """Every :class:`BridgeConfig` field but the two the command fills in (``connection``:
    its default depends on --flavor and --mock; ``trajectory_csv``: an output, checked first)."""
    from cdplan.bridges.mavlink import FLAVORS, ON_GOAL, BridgeConfig

    ids = {"type": _ids, "metavar": "IDS"}
    return DataclassOptions(
        BridgeConfig,
        exclude=("connection", "trajectory_csv"),
        # the flag names the command had before its options were generated (docs/mavlink.md)
        flags={
            "goal_world": ("--goal",),
            "start_world": ("--start",),
            "altitude_m": ("--altitude",),
            "goal_tolerance_m": ("--goal-tolerance",),
            "time_limit_s": ("--time-limit",),
            "obstacle_timeout_s": ("--obstacle-timeout",),
            "vertical_band_m": ("--vertical-band",),
            "position_timeout_s": ("--position-timeout",),
            "heartbeat_timeout_s": ("--heartbeat-timeout",),
            "connect_timeout_s": ("--connect-timeout",),
            "setup_timeout_s": ("--setup-timeout",),
            "position_rate_hz": ("--position-rate",),
        },
        options={
            "goal_world": {"metavar": "X,Y"},
            "start_world": {"metavar": "X,Y"},
            "flavor": {"choices": ("auto", *FLAVORS)},
            "on_goal": {"choices": ON_GOAL},
            "obstacle_sysids": ids,
            "traffic_sysids": ids,
            "signing_key": SIGNING_KEY_OPTION,
        },
        default_text={
            "goal_world": "0,4 with --mock, else required",
            "start_world": "0,0; 0,-4 with --mock",
            "max_speed": "--v-pref",
            "obstacle_sysids": "2-11; with --mock: the ids of all its vehicles",
        },
    )


HELP = "fly a PX4 / ArduPilot vehicle with the planner over MAVLink (or a mock: --mock)"
DESCRIPTION = (
    "MAVLink 2 bridge: waits for the vehicle, takes off (PX4: OFFBOARD + arm;\n"
    "ArduPilot: GUIDED + arm + takeoff), streams the planner's velocity setpoints every\n"
    "tick with obstacles from other MAVLink systems / ADS-B, and prints a flight report.\n"
    "Docs: docs/mavlink.md."
)
FORMATTER_CLASS = argparse.RawDescriptionHelpFormatter


def add_arguments(p: argparse.ArgumentParser) -> None:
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
        "--scenario",
        choices=SCENARIOS,
        default="circle-crossing",
        help="with --mock: the obstacle scenario; long-route flies a straight route through "
        "patches of --obstacles crossing vehicles each (default circle-crossing)",
    )
    g.add_argument(
        "--route-length",
        type=float,
        default=100.0,
        help="with --mock --scenario long-route: route length in m, 20..200 (default 100)",
    )
    g.add_argument(
        "--connection",
        default=None,
        help="pymavlink connection string (udpin:/udpout:/tcp:/tcpin:HOST:PORT or a "
        "serial device[,BAUD]); default udpin:127.0.0.1:14540 (PX4 SITL), "
        "udpin:127.0.0.1:14550 with --flavor ardupilot",
    )
    g.add_argument(
        "--planner",
        default="bundled",
        help="bundled (default: the causal CD-LSTM-RL planner), a bundled name "
        "(cd-lstm-rl, lstm-rl), a path to an .onnx planner, or a baseline: orca, "
        "straight",
    )
    _options().add_to(p.add_argument_group("flight (cdplan.bridges.mavlink.BridgeConfig)"))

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


def bridge_config(args: argparse.Namespace) -> tuple[Any, str | None]:
    """The :class:`BridgeConfig` of parsed ``cdplan mavlink`` arguments, and the
    ``--signing-key`` text as given (None: unsigned). ``ValueError`` names the bad option."""
    import dataclasses

    from cdplan.bridges.mavlink import DEFAULT_CONNECTIONS

    options = _options()
    given = options.given(args)
    if args.mock is None and "goal_world" not in given:
        raise ValueError("--goal: required unless --mock is given (X,Y in the planner frame)")
    if args.mock is not None and args.connection is not None:
        raise ValueError("--connection: not used with --mock (the mock gets a free local port)")
    flavor = given.get("flavor", "auto")
    if args.mock is not None:
        connection = "udpin:127.0.0.1:0"
        flavor = args.mock if flavor == "auto" else flavor
    else:
        connection = (
            args.connection or DEFAULT_CONNECTIONS["ardupilot" if flavor == "ardupilot" else "px4"]
        )
    key_text = given.get("signing_key")
    start, goal = (0.0, 0.0), (0.0, 4.0)
    base: dict[str, Any] = {}
    if args.mock is not None:  # the mock's scenario: home = its robot start, goal = its goal
        from cdplan.bridges.mavlink import MockConfig, scenario_case

        mock = MockConfig(
            obstacles=args.obstacles,
            seed=args.seed,
            scenario=args.scenario,
            route_length_m=args.route_length,
        )
        case = scenario_case(mock)
        start, goal = tuple(case.robot_start), tuple(case.robot_goal)
        if args.scenario == "long-route":  # the simulator's rule: 25 s + 1.5 L / v_pref
            base["time_limit_s"] = 25.0 + 1.5 * args.route_length / given.get("v_pref", 1.0)
        # listen to every vehicle the mock flies (a long route has one set per patch), not
        # only the default ids 2-11: an unheard obstacle is one the planner cannot avoid
        first, n = mock.obstacle_sysid_base, max(mock.obstacle_vehicles, 10)
        base["obstacle_sysids"] = tuple(range(first, first + n))
    config = options.build(
        args,
        base={"goal_world": goal, "start_world": start, **base},
        connection=connection,
        flavor=flavor,
        signing_key=signing_key(key_text),
        trajectory_csv=args.trajectory,
    )
    if "max_speed" not in given:  # the command's default: the preferred speed
        config = dataclasses.replace(config, max_speed=config.v_pref)
    return config, key_text


@contextlib.contextmanager
def _stop_signals() -> Iterator[None]:
    """SIGINT and SIGTERM raise ``KeyboardInterrupt`` inside the block (the bridge then hovers
    and exits with 130), whatever the process inherited: a shell starts background jobs with
    SIGINT ignored, and a supervisor (systemd, docker stop) stops with SIGTERM; a bridge that
    cannot be stopped cleanly keeps streaming setpoints. The previous handlers come back after.
    Only the main thread can set handlers; elsewhere the block runs unchanged."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def interrupt(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt(signal.Signals(signum).name)

    saved = {sig: signal.signal(sig, interrupt) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for sig, handler in saved.items():
            signal.signal(sig, handler)


def run(args: argparse.Namespace) -> int:
    from ._checks import check_options

    check_options(args, files=["--json", "--trajectory"])
    import sys

    from cdplan.bridges.mavlink import (
        MavlinkBridge,
        MockProcess,
        bound_port,
        load_planner,
        open_link,
        parse_connection,
        write_report_json,
    )

    config, key_text = bridge_config(args)
    planner, label = load_planner(args.planner, dt=config.dt)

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
            port=args.view_port,
            name=label,
            radius=config.radius,
            v_pref=config.v_pref,
            dt=config.dt,
        )
        err(f"cdplan mavlink: viewer at {view.url}")

    def on_tick(state: Any) -> None:
        if not args.quiet:
            progress(state)
        if view is not None:
            view.on_tick(state)

    link = open_link(
        parse_connection(config.connection, allow_remote=config.allow_remote),
        source_system=config.source_system,
        source_component=config.source_component,
    )
    mock = None
    if args.mock is not None:
        if (port := bound_port(link)) is None:  # cannot happen: --mock binds udpin port 0
            raise RuntimeError(f"--mock: the link {config.connection} has no bound local port")
        extra = ["--obstacles", str(args.obstacles), "--seed", str(args.seed), "--quiet"]
        extra += ["--scenario", args.scenario, "--route-length", str(args.route_length)]
        if key_text is not None:  # as given: a key file passes on as its name, not the key
            extra += ["--signing-key", key_text]
        mock = MockProcess(flavor=args.mock, port=port, args=[*extra, *args.mock_arg]).start()
        log(f"started mock {args.mock} autopilot (pid {mock.pid}) -> udp port {port}")
    bridge = MavlinkBridge(
        config=config, planner=planner, planner_name=label, link=link, log=log, on_tick=on_tick
    )
    try:
        with _stop_signals():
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
