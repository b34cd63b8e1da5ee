"""Open-space goals far from the arena: whether and how fast the planner arrives.

Drives a planner with exact holonomic kinematics (``p += v * dt``, the command is the next
velocity) from rest toward straight goals of several distances, at several world offsets and
headings, with no obstacles, and prints the arrival time over the straight-line time
``d / v_pref`` for each. This is the open-space check of docs/runtime.md ("Outside the arena")::

    python tools/outside_arena.py                       # both bundled planners, 36 goals each
    python tools/outside_arena.py --models runs/x/model.onnx --distances 8 30

A goal counts as arrived when the robot is within its radius (``Command.reached``).
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from cdplan import Planner

OFFSETS = ((0.0, 0.0), (4.5e5, 5.2e6), (1e7, -1e7))
HEADINGS = (0.3, 2.0, 4.4)  # rad: three headings, none on an action-set direction


def drive(
    planner: Planner, *, start: np.ndarray, goal: np.ndarray, time_limit: float
) -> tuple[float | None, float]:
    """``(arrival time s or None, path length m)`` of one open-space run from rest."""
    dt = planner.spec.dt
    planner.reset()
    pos, vel, t, path = start.astype(np.float64), np.zeros(2), 0.0, 0.0
    while t < time_limit:
        cmd = planner.step({"robot_pos": pos, "robot_vel": vel, "goal": goal})
        if cmd.reached:
            return t, path
        vel = np.asarray(cmd.velocity)
        pos = pos + vel * dt
        path += float(np.hypot(*vel)) * dt
        t += dt
    return None, path


def time_ratios(planner: Planner, distance_m: float) -> list[float]:
    """Arrival time over the straight-line time ``d / v_pref`` (v_pref = 1 m/s) of a goal
    ``distance_m`` away from rest, for each of :data:`OFFSETS` x :data:`HEADINGS`
    (``inf``: not arrived within ``3 d + 60`` s)."""
    out = []
    for off in OFFSETS:
        for h in HEADINGS:
            start = np.asarray(off)
            goal = start + distance_m * np.array([math.cos(h), math.sin(h)])
            t, _ = drive(planner, start=start, goal=goal, time_limit=3 * distance_m + 60)
            out.append(math.inf if t is None else t / distance_m)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--models", nargs="+", default=["cd-lstm-rl", "lstm-rl"])
    ap.add_argument("--distances", nargs="+", type=float, default=[8.0, 30.0, 100.0, 1000.0])
    ap.add_argument("--bound", type=float, default=1.25, help="time ratio that counts as good")
    args = ap.parse_args(argv)
    for name in args.models:
        planner = Planner.load(name)
        ratios = []
        print(
            f"{name}: carrot {planner.carrot_m:g} m, trained goal distance "
            f"{planner.spec.goal_range_m:g} m"
        )
        for d in args.distances:
            row = time_ratios(planner, d)
            ratios += row
            print(
                f"  {d:7.0f} m: time / straight-line time  worst {max(row):.3f}  "
                f"median {float(np.median(row)):.3f}"
            )
        good = sum(r <= args.bound for r in ratios)
        arrived = sum(math.isfinite(r) for r in ratios)
        print(f"  arrived {arrived}/{len(ratios)}, within {args.bound}x: {good}/{len(ratios)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
