"""Static geometry of the simulator: wall segments and pillars (world frame, metres).

A wall is a line segment ``(x1, y1, x2, y2)``; a pillar a circle ``(x, y, r)``. The crowd's
RVO2 simulators get both as obstacles (:func:`rvo_polygons`): a wall as a two-vertex obstacle
(RVO2's line segment), a pillar as the regular polygon of :data:`PILLAR_SIDES` sides
circumscribed about its circle, counterclockwise (RVO2's solid convex obstacle), so an ORCA
pedestrian never cuts into the true circle. The robot collides with a wall when its swept
segment over a tick comes closer than its radius (:func:`segment_distances`); pillars are
obstacle rows with zero velocity, so the env's ordinary swept check covers them.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

#: Sides of the polygon a pillar is given to RVO2 as.
PILLAR_SIDES = 12


def _point_segment(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(m,) distance of points ``p`` (m, 2) to segments ``a -> b`` (m, 2 each)."""
    ab = b - a
    len_sq = np.einsum("ij,ij->i", ab, ab)
    t = np.zeros_like(len_sq)
    np.divide(np.einsum("ij,ij->i", p - a, ab), len_sq, out=t, where=len_sq > 0.0)
    np.clip(t, 0.0, 1.0, out=t)
    d = p - (a + ab * t[:, None])
    return np.hypot(d[:, 0], d[:, 1])


def _cross(o: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return (a[..., 0] - o[..., 0]) * (b[..., 1] - o[..., 1]) - (a[..., 1] - o[..., 1]) * (
        b[..., 0] - o[..., 0]
    )


def segment_distances(p0: np.ndarray, p1: np.ndarray, walls: np.ndarray) -> np.ndarray:
    """(m,) float64: the smallest distance between the segment ``p0 -> p1`` (2,) each, the
    robot's motion over one tick) and each wall ``walls`` (m, 4); 0 where they cross."""
    m = walls.shape[0]
    a = np.broadcast_to(np.asarray(p0, np.float64), (m, 2))
    b = np.broadcast_to(np.asarray(p1, np.float64), (m, 2))
    c, d = walls[:, 0:2], walls[:, 2:4]
    dist = np.minimum(
        np.minimum(_point_segment(a, c, d), _point_segment(b, c, d)),
        np.minimum(_point_segment(c, a, b), _point_segment(d, a, b)),
    )
    # proper crossings (the end points on strictly opposite sides of each other's line)
    d1, d2 = _cross(c, d, a), _cross(c, d, b)
    d3, d4 = _cross(a, b, c), _cross(a, b, d)
    crossing = (d1 * d2 < 0) & (d3 * d4 < 0)
    dist[crossing] = 0.0
    return dist


def pillar_polygon(x: float, y: float, r: float) -> list[tuple[float, float]]:
    """The counterclockwise polygon of :data:`PILLAR_SIDES` sides circumscribed about the
    circle ``(x, y, r)`` (its edges touch the circle)."""
    rv = r / math.cos(math.pi / PILLAR_SIDES)
    return [
        (
            x + rv * math.cos(2 * math.pi * k / PILLAR_SIDES),
            y + rv * math.sin(2 * math.pi * k / PILLAR_SIDES),
        )
        for k in range(PILLAR_SIDES)
    ]


def rvo_polygons(
    walls: Sequence[Sequence[float]], pillars: Sequence[Sequence[float]]
) -> list[list[tuple[float, float]]]:
    """RVO2 obstacles (vertex lists) for ``walls`` (x1, y1, x2, y2) and ``pillars`` (x, y, r)."""
    out = [[(float(w[0]), float(w[1])), (float(w[2]), float(w[3]))] for w in walls]
    out += [pillar_polygon(float(p[0]), float(p[1]), float(p[2])) for p in pillars]
    return out


def add_polygons(sim: object, polygons: Sequence[Sequence[tuple[float, float]]]) -> None:
    """Add ``polygons`` to an RVO2 simulator and build its obstacle tree (nothing if none)."""
    if not polygons:
        return
    for poly in polygons:
        sim.add_obstacle(list(poly))  # type: ignore[attr-defined]
    sim.process_obstacles()  # type: ignore[attr-defined]
