"""Probe whether a global route around static geometry helps the learned planners (it did not).

A robot stack usually pairs a global planner over the known map with a local planner for the
crowd. This probe tries that on the planners as they are: each tick a visibility graph over the
static geometry (the wall segments and the *still* obstacle rows, speed < 0.05 m/s, as circles)
gives the shortest free route from the robot to its goal, with clearance ``radius + margin``;
when the straight line is blocked, the planner is handed a point on that route instead of the
goal (the first corner, or ``--extend`` m further along the route), else the goal itself.
Validation cases only (split ``val``, the indices of tools/safety_horizon.py), every world-suite
family named by ``--entries``::

    python tools/route_probe.py --model cd-lstm-rl --cases 60 \
        --json results/benchmark/route_probe.json

Measured (2026-12-23, docs/design-decisions.md "No global route in the runtime"): it makes the
bundled planners worse at doorways and among pillars. They were trained with the goal as the
only target and never with a goal next to a wall corner, where their values are flat; a route
would have to be part of training. Needs the ``[sim]`` extra.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib.util
import math
import sys
import time
from pathlib import Path

import numpy as np

#: Route nodes sit this much outside the clearance, so legs between them are free with margin.
NODE_SLACK = 1.05
#: Obstacle rows slower than this (m/s) are static geometry for the route.
STILL_SPEED = 0.05
DEFAULT_ENTRIES = ("doorway 1-10", "pillars 1-10")
_OCTAGON = np.stack([np.cos(np.arange(8) * math.pi / 4), np.sin(np.arange(8) * math.pi / 4)], 1)


def _point_segment(x: np.ndarray, s0: np.ndarray, s1: np.ndarray) -> np.ndarray:
    d = s1 - s0
    t = np.clip(((x - s0) * d).sum(-1) / np.maximum((d * d).sum(-1), 1e-18), 0.0, 1.0)
    e = x - (s0 + t[..., None] * d)
    return np.sqrt((e * e).sum(-1))


def _cross(o: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    return (u[..., 0] - o[..., 0]) * (v[..., 1] - o[..., 1]) - (u[..., 1] - o[..., 1]) * (
        v[..., 0] - o[..., 0]
    )


def leg_wall_distances(p: np.ndarray, q: np.ndarray, walls: np.ndarray) -> np.ndarray:
    """Distances (E, W) between legs ``p[i] -> q[i]`` (E, 2) and wall segments (W, 4)."""
    p, q = p[:, None], q[:, None]
    a, b = walls[None, :, 0:2], walls[None, :, 2:4]
    d = np.minimum(
        np.minimum(_point_segment(p, a, b), _point_segment(q, a, b)),
        np.minimum(_point_segment(a, p, q), _point_segment(b, p, q)),
    )
    crossing = (_cross(a, b, p) * _cross(a, b, q) < 0) & (_cross(p, q, a) * _cross(p, q, b) < 0)
    return np.where(crossing, 0.0, d)


def _free(p, q, walls, circles, wall_need, circle_need) -> np.ndarray:
    ok = np.ones(p.shape[0], dtype=bool)
    if walls.shape[0]:
        ok &= (leg_wall_distances(p, q, walls) >= wall_need).all(axis=1)
    if circles.shape[0]:
        ok &= (_point_segment(circles[None, :, 0:2], p[:, None], q[:, None]) >= circle_need).all(1)
    return ok


def _needs(x: np.ndarray, walls: np.ndarray, circles: np.ndarray, c: float):
    """Clearances a leg from (or to) ``x`` must keep, lowered to where ``x`` already is."""
    w = np.full(walls.shape[0], c)
    if walls.shape[0]:
        w = np.minimum(w, 0.999 * leg_wall_distances(x[None], x[None], walls)[0])
    s = circles[:, 2] + c
    if circles.shape[0]:
        s = np.minimum(s, 0.999 * np.hypot(*(circles[:, 0:2] - x).T))
    return w, s


def route(
    start: np.ndarray, goal: np.ndarray, *, walls: np.ndarray, circles: np.ndarray, clearance: float
) -> np.ndarray | None:
    """The shortest free route ``start, corners..., goal`` (k, 2) around ``walls`` (W, 4) and
    ``circles`` (S, 3: x, y, r) with ``clearance`` (m); None when the straight line is free or
    no route exists. Nodes: two beside each wall end, eight around each circle."""
    c = float(clearance)
    w0, s0 = _needs(start, walls, circles, c)
    wg, sg = _needs(goal, walls, circles, c)
    if _free(start[None], goal[None], walls, circles, np.minimum(w0, wg), np.minimum(s0, sg))[0]:
        return None
    nodes = []
    if walls.shape[0]:
        a, b = walls[:, 0:2], walls[:, 2:4]
        u = (b - a) / np.maximum(np.hypot(*(b - a).T), 1e-12)[:, None]
        n = np.stack([-u[:, 1], u[:, 0]], axis=1)
        for end, out in ((a, -u), (b, u)):
            nodes += [end + NODE_SLACK * c * (out + n), end + NODE_SLACK * c * (out - n)]
    if circles.shape[0]:
        r = NODE_SLACK * (circles[:, 2] + c) / math.cos(math.pi / 8)  # the octagon clears it
        nodes.append((circles[:, None, 0:2] + r[:, None, None] * _OCTAGON).reshape(-1, 2))
    pts = np.concatenate([start[None], *nodes, goal[None]])
    keep = _free(pts, pts, walls, circles, c, circles[:, 2] + c)
    keep[0] = keep[-1] = True
    pts = pts[keep]
    k = pts.shape[0]
    i, j = np.triu_indices(k, 1)
    wall_need = np.full((i.size, walls.shape[0]), c)
    circle_need = np.tile(circles[:, 2] + c, (i.size, 1))
    for end, (w, s) in ((0, (w0, s0)), (k - 1, (wg, sg))):
        at = (i == end) | (j == end)
        wall_need[at] = np.minimum(wall_need[at], w)
        circle_need[at] = np.minimum(circle_need[at], s)
    ok = _free(pts[i], pts[j], walls, circles, wall_need, circle_need)
    length = np.full((k, k), np.inf)
    length[i[ok], j[ok]] = length[j[ok], i[ok]] = np.hypot(*(pts[j[ok]] - pts[i[ok]]).T)
    dist, prev, done = np.full(k, np.inf), np.full(k, -1), np.zeros(k, dtype=bool)
    dist[0] = 0.0
    for _ in range(k):  # Dijkstra on a dense graph of a few dozen nodes
        v = int(np.argmin(np.where(done, np.inf, dist)))
        if not math.isfinite(dist[v]) or v == k - 1:
            break
        done[v] = True
        better = (dist[v] + length[v] < dist) & ~done
        dist[better] = dist[v] + length[v][better]
        prev[better] = v
    if not math.isfinite(dist[-1]):
        return None
    path = [k - 1]
    while path[-1] != 0:
        path.append(int(prev[path[-1]]))
    return pts[path[::-1]]


def point_along(path: np.ndarray, s: float) -> np.ndarray:
    """The point ``s`` m along the polyline ``path`` (its end when ``s`` is past it)."""
    legs = np.hypot(*np.diff(path, axis=0).T)
    cum = np.concatenate([[0.0], np.cumsum(legs)])
    if s >= cum[-1]:
        return path[-1]
    m = int(np.searchsorted(cum, s, side="right")) - 1
    return path[m] + (path[m + 1] - path[m]) * ((s - cum[m]) / max(legs[m], 1e-12))


class RoutedPolicy:
    """The planner, handed a point of the route instead of the goal when geometry blocks the
    straight line: ``extend`` m past the route's first corner (0 = the corner itself)."""

    def __init__(self, planner, *, extend: float, margin: float) -> None:
        self.planner, self.extend, self.margin = planner, extend, margin
        self.spec = planner.spec  # run_episode checks the model's tick against the env's

    def reset(self) -> None:
        self.planner.reset()

    def __call__(self, obs) -> np.ndarray:
        from cdplan.runtime import as_observation

        o = as_observation(obs)
        rows = o.obstacles
        circles = rows[np.hypot(rows[:, 2], rows[:, 3]) < STILL_SPEED][:, [0, 1, 4]]
        path = None
        if o.walls.shape[0] or circles.shape[0]:
            path = route(
                o.robot_pos,
                o.goal,
                walls=o.walls,
                circles=circles,
                clearance=o.radius + self.margin,
            )
        if path is not None:
            first = float(np.hypot(*(path[1] - path[0])))
            # never a point within the arrival distance, which the planner would answer with stop
            target = point_along(path, max(first + self.extend, 2.0 * o.radius))
            o = dataclasses.replace(o, goal=target)
        return np.asarray(self.planner.step(o).velocity, dtype=np.float64)


def _safety_horizon_tool():
    path = Path(__file__).with_name("safety_horizon.py")
    spec = importlib.util.spec_from_file_location("safety_horizon", path)
    module = importlib.util.module_from_spec(spec)  # type: ignore[arg-type]
    spec.loader.exec_module(module)  # type: ignore[union-attr]
    return module


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--model", default="cd-lstm-rl", help="planner (bundled name or path)")
    ap.add_argument("--extend", default="0,2", help="m past the first corner, comma list")
    ap.add_argument("--margin", type=float, default=0.1, help="clearance beyond the radius, m")
    ap.add_argument("--cases", type=int, default=60, help="validation cases per family")
    ap.add_argument("--seed", type=int, default=0, help="case seed (split val)")
    ap.add_argument("--entries", default=",".join(DEFAULT_ENTRIES), help="world-suite labels")
    ap.add_argument("--json", default=None, help="write the rows here")
    args = ap.parse_args(argv)
    from cdplan.eval.suites import suite_entries
    from cdplan.runtime import Planner

    labels = [s.strip() for s in args.entries.split(",")]
    known = [e.label for e in suite_entries("world")]
    extends = [float(x) for x in args.extend.split(",")]
    if any(x not in known for x in labels) or args.cases < 1 or min(extends) < 0:
        print(f"error: entries must be in {known}, cases >= 1, extends >= 0", file=sys.stderr)
        return 2
    tool = _safety_horizon_tool()
    rows, t0 = [], time.perf_counter()
    for variant in [None, *extends]:
        fam = []
        for label in labels:
            planner = Planner.load(args.model)
            if variant is not None:
                planner = RoutedPolicy(planner, extend=variant, margin=args.margin)
            fam.append(tool.run_entry(planner, label, args.cases, args.seed))
        name = "no route" if variant is None else f"route, {variant:g} m past the corner"
        rows.append({"variant": name, "extend_m": variant, "families": fam})
        print(f"{name:<30} {tool.cells(fam)}", flush=True)
    tool.finish(args, labels, rows, t0, margin_m=args.margin)
    return 0


if __name__ == "__main__":
    sys.exit(main())
