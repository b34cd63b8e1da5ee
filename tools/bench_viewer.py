"""Viewer tick cost: one ``SceneView.show`` (every node of a tick, in one atomic update).

    python tools/bench_viewer.py [--obstacles 20] [--scenario circle-crossing] [--reps 20]
                                 [--json PATH]

A compare-mode episode (ORCA + straight-line robots) with ``--obstacles`` ORCA obstacles is
simulated first; then every tick is drawn ``--reps`` times (the timed region is ``show(i)``:
obstacle batch, obstacle labels, robots, trails, arrows). Reported as medians (ms) for:

* ``batched``: the viewer as shipped (obstacles in one batched mesh);
* ``batched, 50 obstacles``: the same at 50 obstacles (square-crossing: CrowdNav's
  circle-crossing spawner cannot place more than about 20 on its 4 m circle);
* ``batched + client``: with a websocket client connected and draining messages (the
  server then also serialises and sends every update on its event-loop thread);
* ``obstacles only``: moving the obstacles alone, as one batched-mesh update (shipped) and as
  the obvious alternative, one cylinder node per obstacle moved with one update each (the
  per-handle baseline), for the ratio.

Also the full app tick (``ViewerApp.step``: simulate one tick of both planners + redraw +
scrubber/metrics) at ``--obstacles``, with ORCA + straight and, when installed, with the two
bundled ONNX planners (``cd-lstm-rl`` + ``lstm-rl``). The aim is <= 5 ms per tick for 20 obstacles.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import io
import platform
import threading
import time

import numpy as np
import viser
import websockets

from cdplan.files import atomic_write_json
from cdplan.sim import installed_planners
from cdplan.viz import CaseSpec, SceneView, ViewerApp, free_port, live_model


def _server() -> viser.ViserServer:
    with contextlib.redirect_stdout(io.StringIO()):
        return viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)


def _episode(n_obstacles: int, scenario: str = "circle-crossing"):
    spec = CaseSpec(scenario=scenario, obstacles=n_obstacles, seed=0)
    model = live_model(spec, ["orca", "straight"])
    model.run_to_end()
    return model.episode


def time_show(view: SceneView, n_ticks: int, reps: int) -> list[float]:
    out = []
    for _ in range(reps):
        for i in range(n_ticks):
            t0 = time.perf_counter()
            view.show(i)
            out.append(time.perf_counter() - t0)
    return out


def time_batched_only(view: SceneView, episode, reps: int) -> list[float]:
    """The obstacle part alone in the shipped design: one batched-mesh update per tick."""
    mesh = view.handles["obstacles"]
    out = []
    for _ in range(reps):
        for f in episode.tracks[0].frames:
            t0 = time.perf_counter()
            with view.server.atomic():
                pos = np.zeros((f.obstacles.shape[0], 3), np.float32)
                pos[:, :2] = f.obstacles[:, :2]
                mesh.batched_positions = pos
            out.append(time.perf_counter() - t0)
    return out


def time_per_handle(server: viser.ViserServer, episode, reps: int) -> list[float]:
    """Baseline: one cylinder per obstacle, positions updated handle by handle."""
    n = episode.tracks[0].frames[0].obstacles.shape[0]
    nodes = [server.scene.add_cylinder(f"/baseline/o{i}", radius=0.3, height=1.0) for i in range(n)]
    out = []
    for _ in range(reps):
        for f in episode.tracks[0].frames:
            t0 = time.perf_counter()
            with server.atomic():
                for node, row in zip(nodes, f.obstacles, strict=True):
                    node.position = (float(row[0]), float(row[1]), 0.5)
            out.append(time.perf_counter() - t0)
    for node in nodes:
        node.remove()
    return out


class DrainingClient:
    """A websocket client on its own thread that reads and drops everything the server sends."""

    def __init__(self, port: int) -> None:
        self.received = 0
        self._stop = threading.Event()
        self._ready = threading.Event()
        self._thread = threading.Thread(target=lambda: asyncio.run(self._run(port)), daemon=True)
        self._thread.start()
        if not self._ready.wait(10):
            raise RuntimeError("bench: the websocket client did not connect")

    async def _run(self, port: int) -> None:
        async with websockets.connect(
            f"ws://127.0.0.1:{port}",
            subprotocols=[f"viser-v{viser.__version__}"],
            max_size=None,
        ) as ws:
            self._ready.set()
            while not self._stop.is_set():
                try:
                    await asyncio.wait_for(ws.recv(), timeout=0.1)
                    self.received += 1
                except asyncio.TimeoutError:
                    continue

    def close(self) -> None:
        self._stop.set()
        self._thread.join(5)


def time_app(app: ViewerApp, planners: list[str], reps: int) -> list[float]:
    """``ViewerApp.step`` over whole episodes: simulate all planners one tick, redraw, GUI."""
    ticks = []
    for _ in range(reps):
        app.new_episode(app.spec, planners)
        while True:
            t0 = time.perf_counter()
            moved = app.step()
            ticks.append(time.perf_counter() - t0)
            if not moved:
                break
    return ticks


def ms(xs: list[float]) -> float:
    return float(np.median(xs) * 1e3)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--obstacles", type=int, default=20, help="obstacle count (default 20)")
    ap.add_argument(
        "--scenario",
        default="circle-crossing",
        help="scenario of the main episode (default circle)",
    )
    ap.add_argument("--reps", type=int, default=20, help="passes over the episode (default 20)")
    ap.add_argument("--json", default=None, help="also write the results to this JSON file")
    args = ap.parse_args()

    ep = _episode(args.obstacles, args.scenario)
    ep50 = _episode(50, "square-crossing")  # circle-crossing cannot place more than ~20
    res: dict[str, float] = {"obstacles": args.obstacles, "ticks": ep.n_ticks}
    server = _server()
    try:
        view = SceneView(server)
        view.setup(ep)
        res["batched_ms"] = ms(time_show(view, ep.n_ticks, args.reps))
        view.show_obstacle_labels = False
        res["batched_no_labels_ms"] = ms(time_show(view, ep.n_ticks, args.reps))
        view.show_obstacle_labels = True
        res["obstacles_batched_ms"] = ms(time_batched_only(view, ep, args.reps))
        res["per_handle_baseline_ms"] = ms(time_per_handle(server, ep, args.reps))
        view.setup(ep50)
        res["batched_50_obstacles_ms"] = ms(time_show(view, ep50.n_ticks, args.reps))
        view.setup(ep)
        client = DrainingClient(server.get_port())
        try:
            time.sleep(0.5)  # let the initial scene go out
            res["batched_with_client_ms"] = ms(time_show(view, ep.n_ticks, args.reps))
        finally:
            client.close()
        res["client_messages"] = client.received
        view.clear()
    finally:
        with contextlib.redirect_stdout(io.StringIO()):
            server.stop()

    server = _server()
    try:
        app = ViewerApp(
            server=server,
            spec=CaseSpec(scenario=args.scenario, obstacles=args.obstacles, seed=0),
            planners=["orca", "straight"],
        )
        res["app_tick_ms"] = ms(time_app(app, app.planners, args.reps))
        bundled = installed_planners()
        if len(bundled) == 2:  # both bundled planners installed: the paper's comparison
            res["app_tick_bundled_ms"] = ms(time_app(app, bundled, args.reps))
    finally:
        with contextlib.redirect_stdout(io.StringIO()):
            server.stop()

    res["ratio_per_handle_over_batched"] = (
        res["per_handle_baseline_ms"] / res["obstacles_batched_ms"]
    )
    print(
        f"viewer tick cost, {args.obstacles} obstacles, compare mode (2 robots), "
        f"{ep.n_ticks} ticks x {args.reps} reps, medians:"
    )
    rows = [
        ("SceneView.show, batched (shipped)", "batched_ms"),
        ("  without obstacle labels", "batched_no_labels_ms"),
        ("  with a websocket client connected", "batched_with_client_ms"),
        ("  at 50 obstacles", "batched_50_obstacles_ms"),
        ("obstacles only: one batched-mesh update", "obstacles_batched_ms"),
        ("obstacles only: per-handle baseline", "per_handle_baseline_ms"),
        ("ViewerApp.step (simulate + redraw + GUI)", "app_tick_ms"),
    ]
    if "app_tick_bundled_ms" in res:
        rows.append(("  with cd-lstm-rl + lstm-rl (ONNX)", "app_tick_bundled_ms"))
    for label, key in rows:
        print(f"  {label:<44s} {res[key]:7.3f} ms")
    print(f"  obstacles, per-handle / batched: {res['ratio_per_handle_over_batched']:.1f}x")
    print(
        f"  machine: {platform.processor() or platform.machine()}, python "
        f"{platform.python_version()}, viser {viser.__version__}"
    )
    if args.json:
        atomic_write_json(args.json, res)


if __name__ == "__main__":
    main()
