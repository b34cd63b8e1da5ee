"""``cdplan mock-autopilot``: a SITL-free PX4 / ArduPilot stand-in with ORCA obstacle vehicles."""

from __future__ import annotations

import argparse
from typing import Any

from .._scenarios import SCENARIOS
from ._dataclass_args import DataclassOptions, arg_type

EPILOG = """\
examples:
  cdplan mock-autopilot --flavor px4 --connection udpout:127.0.0.1:14540 --obstacles 5
  cdplan mock-autopilot --flavor ardupilot --traffic adsb --loss 10 --latency 0.05
  cdplan mock-autopilot --flavor px4 --drop-heartbeats 3 --record mock.json

Fault windows (--drop-heartbeats, --drop-position) are START[:DURATION] seconds after the
vehicle is airborne (when the obstacles start moving); without DURATION they last to the end.
Stops on Ctrl-C / SIGTERM or after --duration, writing --record atomically.
"""


#: ``signing_key`` on the command line (both MAVLink commands): kept as the text given, which
#: :func:`signing_key` loads; ``cdplan mavlink --mock`` hands the same text (a file name stays a
#: file name, out of the process list) to its mock.
SIGNING_KEY_OPTION: dict[str, Any] = {
    "type": str,
    "metavar": "HEX|FILE",
    "help": "MAVLink 2 signing key: 64 hex digits, or a file holding them (or 32 raw bytes); "
    "sign all output and reject unsigned input",
}


def signing_key(text: str | None) -> bytes | None:
    """The key of a ``--signing-key`` text (``None``: not given, unsigned)."""
    from cdplan.bridges.mavlink import load_signing_key

    return None if text is None else load_signing_key(text)


def _options() -> tuple[DataclassOptions[Any], DataclassOptions[Any]]:
    """The :class:`MockConfig` options and, for its ``faults``, the :class:`FaultConfig` ones."""
    from functools import partial

    from cdplan.bridges.mavlink import (
        CROWD_START,
        FLAVORS,
        TRAFFIC_KINDS,
        FaultConfig,
        MockConfig,
        Window,
    )

    mock = DataclassOptions(
        MockConfig,
        exclude=("faults",),
        # the flag names the command had before its options were generated (docs/mavlink.md)
        flags={
            "crossing_radius_m": ("--crossing-radius",),
            "route_length_m": ("--route-length",),
            "obstacle_radius_m": ("--obstacle-radius",),
            "obstacle_v_pref": ("--obstacle-speed",),
            "obstacle_altitude_m": ("--obstacle-altitude",),
            "heartbeat_hz": ("--heartbeat-rate",),
            "position_hz": ("--position-rate",),
            "obstacle_hz": ("--obstacle-rate",),
            "response_time_s": ("--response-time",),
            "duration_s": ("--duration",),
        },
        options={
            "flavor": {"choices": FLAVORS},
            "scenario": {"choices": SCENARIOS},
            "traffic": {"choices": TRAFFIC_KINDS},
            "crowd_start": {"choices": CROWD_START},
            "signing_key": SIGNING_KEY_OPTION,
            "record": {"metavar": "FILE"},
        },
    )

    def window(name: str) -> dict[str, Any]:
        parse = arg_type(partial(Window.parse, name=name), name="window")
        return {"type": parse, "metavar": "START[:DURATION]"}

    faults = DataclassOptions(
        FaultConfig,
        prefix="fault_",
        flags={
            "loss_pct": ("--loss",),
            "latency_s": ("--latency",),
            "heartbeat_dropout": ("--drop-heartbeats",),
            "position_dropout": ("--drop-position",),
        },
        options={
            "loss_pct": {"metavar": "PCT"},
            "latency_s": {"metavar": "S"},
            "heartbeat_dropout": window("heartbeat_dropout"),
            "position_dropout": window("position_dropout"),
        },
    )
    return mock, faults


HELP = "run a mock PX4 / ArduPilot autopilot with ORCA obstacle vehicles (MAVLink 2, UDP)"
DESCRIPTION = (
    "A separate process speaking real MAVLink 2 with PX4 or ArduPilot\n"
    "conventions: system 1 is the vehicle (first-order velocity response); obstacle\n"
    "vehicles (one system id and one MAVLink encoder each) cross its path, driven by the\n"
    "simulator's ORCA. Docs: docs/mavlink.md."
)
FORMATTER_CLASS = argparse.RawDescriptionHelpFormatter


def add_arguments(p: argparse.ArgumentParser) -> None:
    mock, faults = _options()
    mock.add_to(p.add_argument_group("mock (cdplan.bridges.mavlink.MockConfig)"))
    faults.add_to(p.add_argument_group("faults (cdplan.bridges.mavlink.FaultConfig)"))
    p.add_argument("--quiet", action="store_true", help="print nothing but errors")


def mock_config(args: argparse.Namespace) -> Any:
    """The :class:`MockConfig` of parsed ``cdplan mock-autopilot`` arguments; ``ValueError``
    names the bad option."""
    options, fault_options = _options()
    return options.build(
        args,
        faults=fault_options.build(args),
        signing_key=signing_key(options.given(args).get("signing_key")),
    )


def run(args: argparse.Namespace) -> int:
    import signal
    import sys

    from cdplan.bridges.mavlink import MockAutopilot

    from ._checks import check_output_file

    config = mock_config(args)
    check_output_file(config.record, flag="--record")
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
