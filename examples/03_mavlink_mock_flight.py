"""Fly the planner over MAVLink against the mock autopilot, from Python (no SITL needed).

    python examples/03_mavlink_mock_flight.py [px4|ardupilot] [--planner bundled|orca|X.onnx]

Starts ``cdplan mock-autopilot`` as a separate process on a free loopback port (the same thing
``cdplan mavlink --mock px4`` does), then flies the bundled causal planner from (0, -4) to
(0, 4) in the planner frame (x = East, y = North) at 2 m through 5 ORCA obstacle vehicles,
printing one progress line per second from the ``on_tick`` hook (``ProgressPrinter``, what
``cdplan mavlink`` prints on stderr) and the flight report at the end.
"""

from __future__ import annotations

import argparse
import sys

from cdplan.bridges.mavlink import (
    BridgeConfig,
    MavlinkBridge,
    MockProcess,
    ProgressPrinter,
    bound_port,
    load_planner,
    open_link,
    parse_connection,
)


def main() -> int:
    """Fly the mock flight the command line asks for; the flight report's exit code."""
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("flavor", nargs="?", choices=("px4", "ardupilot"), default="px4")
    ap.add_argument(
        "--planner",
        default="bundled",
        help="bundled (default), a bundled name, an .onnx path, orca or straight",
    )
    args = ap.parse_args()

    planner, label = load_planner(args.planner)
    # Listen on a free port first, then tell the mock where to send (no port races).
    link = open_link(parse_connection("udpin:127.0.0.1:0"), source_system=255, source_component=191)
    port = bound_port(link)
    if port is None:  # a udpin link is always bound; this says so if that ever changes
        raise RuntimeError("udpin:127.0.0.1:0: the link's socket is not bound to a port")
    config = BridgeConfig(
        connection=f"udpin:127.0.0.1:{port}",
        start_world=(0.0, -4.0),
        goal_world=(0.0, 4.0),
        altitude_m=2.0,
    )
    on_tick = ProgressPrinter(write=print)  # what a viewer would draw: see TickState

    with MockProcess(flavor=args.flavor, port=port, args=["--obstacles", "5", "--quiet"]):
        bridge = MavlinkBridge(
            config=config,
            planner=planner,
            planner_name=label,
            link=link,
            on_tick=on_tick,
            log=lambda m: print(f"[bridge] {m}"),
        )
        try:
            report = bridge.fly()
        finally:
            bridge.close()
    print(report.to_text())
    return report.exit_code


if __name__ == "__main__":
    sys.exit(main())
