"""``cdplan view``: the viser 3D viewer (serve, record, load, play back)."""

from __future__ import annotations

import argparse
import math

DESCRIPTION = """\
Watch planners drive the robot through a simulator case in a browser (viser). Serves on
127.0.0.1 by default (give --host 0.0.0.0 to expose it on the network) and prints the URL.
The page has the case and planner controls, play / pause / step / reset, speed, a time
scrubber, metrics, and a Save recording button.

modes:
  (default)        run --planner (and --compare) live on the case and serve the viewer
  --record F.viser run the episode to its end, write F.viser (viser recording) and
                   F.episode.json (episode log) beside it, and exit
  --load F         open the viewer on a saved episode (F.viser with its .episode.json, or
                   the .json log itself)
  --play F.viser   serve viser's web client playing the recording on its timeline
"""


HELP = "3D viewer in the browser: watch, compare, record and replay planners"
FORMATTER_CLASS = argparse.RawDescriptionHelpFormatter


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--host", default="127.0.0.1", help="address to serve on (default 127.0.0.1)")
    p.add_argument("--port", type=int, default=8080, help="port (default 8080; next free if taken)")
    from cdplan._scenarios import SCENARIOS  # the registry; dependency-free

    p.add_argument(
        "--scenario",
        choices=SCENARIOS,
        default=SCENARIOS[0],
        help=f"crowd scenario (default {SCENARIOS[0]})",
    )
    p.add_argument("--obstacles", type=int, default=5, help="obstacle count (default 5)")
    p.add_argument("--seed", type=int, default=0, help="case-set seed (default 0)")
    p.add_argument(
        "--case", type=int, default=0, help="index of the case in the seeded test set (default 0)"
    )
    p.add_argument(
        "--planner",
        default=None,
        help="cd-lstm-rl (bundled causal), lstm-rl (bundled non-causal), orca, straight, or a "
        "path to an .onnx model (default: cd-lstm-rl when installed, else orca)",
    )
    p.add_argument(
        "--compare",
        default=None,
        metavar="PLANNER2",
        help="a second planner on the same case, drawn as a ghost (same choices as --planner)",
    )
    p.add_argument(
        "--attack-p",
        type=float,
        default=0.0,
        help="probability per tick that the planner's robot position is disturbed (paper eq. 9)",
    )
    p.add_argument(
        "--attack-delta",
        type=float,
        default=0.0,
        help="disturbance radius in metres: uniform in [p - delta, p + delta] per axis",
    )
    p.add_argument(
        "--speed", type=float, default=1.0, help="playback speed 0.25..8, 1 = simulated real time"
    )
    p.add_argument("--paused", action="store_true", help="open paused instead of playing")
    p.add_argument(
        "--tick",
        type=int,
        default=0,
        help="open at this tick (simulated up to it; implies --paused), default 0",
    )
    mode = p.add_mutually_exclusive_group()
    mode.add_argument(
        "--record", metavar="OUT.viser", help="write the episode as a recording and exit"
    )
    mode.add_argument(
        "--load", metavar="EPISODE", help="open a saved episode (.viser with its log, or .json)"
    )
    mode.add_argument(
        "--play", metavar="REC.viser", help="serve viser's client playing a recording"
    )
    p.add_argument(
        "--duration",
        type=float,
        default=None,
        help="stop serving after this many seconds (default: until Ctrl-C)",
    )


def _planners(args: argparse.Namespace) -> list[str]:
    from cdplan.sim import available_models

    first = args.planner
    if first is None:
        names = available_models()
        first = "cd-lstm-rl" if "cd-lstm-rl" in names else "orca"
    return [first] if args.compare is None else [first, args.compare]


def _serve_until(args: argparse.Namespace, loop=None) -> None:
    import threading
    import time

    stop = threading.Event()
    if args.duration is not None:
        threading.Timer(max(0.0, args.duration), stop.set).start()
    try:
        if loop is not None:
            loop(stop)
        else:
            while not stop.is_set():
                time.sleep(0.2)
    finally:
        stop.set()


def run(args: argparse.Namespace) -> int:
    if not 0 < args.port < 65536:
        raise ValueError(f"--port: expected 1..65535, got {args.port}")
    if args.tick < 0:
        raise ValueError(f"--tick: expected >= 0, got {args.tick}")
    if args.duration is not None and args.duration < 0:
        raise ValueError(f"--duration: expected >= 0 s, got {args.duration}")

    if args.play:
        from ..viz import serve_recording

        httpd, url = serve_recording(args.play, host=args.host, port=args.port)
        print(f"cdplan view: playing {args.play} at {url}", flush=True)
        try:
            _serve_until(args)
        finally:
            httpd.shutdown()
        return 0

    from ..viz import CaseSpec, live_model, load_episode, record_viser

    spec = CaseSpec.from_args(args)
    if args.record:
        from rich.console import Console

        with Console(stderr=True).status("simulating and recording"):
            model = live_model(spec, _planners(args))
            model.run_to_end()
            rec, log = record_viser(model.episode, args.record)
        ep = model.episode
        for t in ep.tracks:
            m = t.metrics(gamma=ep.gamma, dt=ep.dt)
            dmin = "-" if math.isinf(m.min_distance_m) else f"{m.min_distance_m:.2f} m"
            print(
                f"{t.name}: {m.outcome} after {m.time_s:.2f} s, min distance {dmin}, "
                f"discounted reward {m.discounted_reward:+.3f}"
            )
        print(f"cdplan view: wrote {rec} and {log}")
        return 0

    import viser

    from ..viz import PLAYBACK_SPEEDS, ViewerApp, ViewerModel

    lo, hi = PLAYBACK_SPEEDS
    if not lo <= args.speed <= hi:
        raise ValueError(f"--speed: expected {lo}..{hi}, got {args.speed}")
    # Build the episode first: a bad case or planner fails before anything is served.
    if args.load:
        model = ViewerModel(load_episode(args.load))
    else:
        model = live_model(spec, _planners(args))
    server = viser.ViserServer(host=args.host, port=args.port, verbose=False)
    try:
        app = ViewerApp(
            server=server,
            spec=spec,
            planners=_planners(args),
            model=model,
            speed=args.speed,
        )
        for _ in range(args.tick):  # replays a loaded episode, simulates a live one
            if not app.model.advance():
                break
        app.refresh()
        print(f"cdplan view: open http://{args.host}:{server.get_port()}", flush=True)
        if not (args.paused or args.tick):
            app.play()
        _serve_until(args, app.run)
    finally:
        server.stop()
    return 0
