"""ORCA obstacles with CrowdNav's per-agent view, usable without the gymnasium env.

CrowdNav moves each human with its ``ORCA`` policy: every human plans in its **own** RVO2
simulator holding itself and the agents it observes (the other humans, plus the robot only when
the robot is visible), with their current positions and velocities; the others' preferred
velocities are zero (their goals are unknown to it) and its own preferred velocity is
``goal - position``, scaled to ``v_pref`` when farther than 1 m from the goal (so it slows down
near the goal; obstacles do not respawn). RVO2 parameters: ``time_step = dt``, neighbor_dist 10,
max_neighbors 10, time_horizon 5, time_horizon_obst 5, radius ``r + 0.01``, max speed ``v_pref``
(its own) or 1 (the others). :class:`ObstacleCrowd` keeps one such simulator per obstacle alive
across steps and only updates positions, velocities and the preferred velocity, like CrowdNav.

Typical use (also what the MAVLink mock autopilot and the viewer do)::

    crowd = ObstacleCrowd.from_case(case, time_step=0.25)
    while ...:
        crowd.step(robot_pos, robot_vel)      # plan from the current state, then move
        crowd.positions, crowd.velocities     # (n, 2) float64, world frame

With ``round_trip`` (the long-route scenario's patches), an obstacle that comes within its
radius of its goal turns around: its goal becomes the point it started from, so the patch keeps
crossing the route for as long as the episode lasts. CrowdNav's obstacles stop at their goal
(the arena scenarios).

Static geometry (the geometry scenarios' walls and pillars, :mod:`cdplan.sim.geometry`) goes
into every one of these simulators as RVO2 obstacles (``polygons``), so the pedestrians avoid
it like CrowdNav's ORCA avoids its obstacles. Pedestrians with ``v_pref`` 0 stand still (their
own max speed is 0); the others see them as agents at rest.

The env needs the planned velocities *before* the move (for its swept collision check), so it
calls :meth:`plan` and :meth:`advance` separately; :meth:`step` is the two together.
"""

from __future__ import annotations

import numpy as np
import pyrvo

from .cases import GEOMETRY_SCENARIOS, Case
from .geometry import add_polygons, rvo_polygons

#: CrowdNav's ORCA parameters (``crowd_sim/envs/policy/orca.py``).
NEIGHBOR_DIST = 10.0
MAX_NEIGHBORS = 10
TIME_HORIZON = 5.0
TIME_HORIZON_OBST = 5.0
#: Added to every radius inside RVO2 (CrowdNav's ``radius + 0.01``).
RADIUS_MARGIN = 0.01
#: Max speed CrowdNav's ORCA assumes for the *other* agents of a simulator.
OTHERS_MAX_SPEED = 1.0
#: Scenarios whose obstacles walk back and forth (:class:`ObstacleCrowd`'s ``round_trip``).
ROUND_TRIP_SCENARIOS = frozenset({"long-route", *GEOMETRY_SCENARIOS})


def preferred_velocity(goal_minus_pos: np.ndarray, v_pref: float) -> np.ndarray:
    """CrowdNav's ORCA preferred velocity: ``d`` if ``|d| <= 1`` m, else ``d / |d| * v_pref``."""
    d = np.asarray(goal_minus_pos, dtype=np.float64)
    dist = float(np.hypot(d[0], d[1]))
    if dist > 1.0:
        return d * (float(v_pref) / dist)
    return d.copy()


def _params() -> tuple[float, int, float, float]:
    return NEIGHBOR_DIST, MAX_NEIGHBORS, TIME_HORIZON, TIME_HORIZON_OBST


class ObstacleCrowd:
    """``n`` ORCA obstacles moving toward their goals (CrowdNav's per-agent view).

    Attributes (float64 arrays, world frame, updated in place; read, do not write):
    ``positions`` (n, 2) m, ``velocities`` (n, 2) m/s (the velocity of the last move; zero at
    start), ``goals`` (n, 2), ``radii`` (n,), ``v_pref`` (n,). ``planned`` (n, 2) holds the
    velocities of the last :meth:`plan` (what the next :meth:`advance` moves with).

    ``robot_visible``: whether obstacles see the robot (CrowdNav default: invisible). The robot's
    state is passed to :meth:`plan` / :meth:`step` each tick; ``robot_radius`` is its radius.
    ``round_trip``: obstacles walk back and forth between start and goal (module docstring);
    default False, CrowdNav's stop at the goal. ``polygons``: static RVO2 obstacles (vertex
    lists, :func:`cdplan.sim.geometry.rvo_polygons`), none by default.
    """

    def __init__(
        self,
        starts: np.ndarray,
        goals: np.ndarray,
        radii: np.ndarray | float = 0.3,
        v_pref: np.ndarray | float = 1.0,
        *,
        time_step: float = 0.25,
        robot_visible: bool = False,
        robot_radius: float = 0.3,
        round_trip: bool = False,
        polygons: list[list[tuple[float, float]]] | None = None,
    ) -> None:
        self.positions = np.array(starts, dtype=np.float64).reshape(-1, 2)
        n = self.positions.shape[0]
        self.goals = np.array(goals, dtype=np.float64).reshape(n, 2)
        self.round_trip = bool(round_trip)
        # The turn-around points of round trips: swapped with ``goals`` on arrival.
        self._returns = self.positions.copy()
        self.radii = np.broadcast_to(np.asarray(radii, dtype=np.float64), (n,)).copy()
        self.v_pref = np.broadcast_to(np.asarray(v_pref, dtype=np.float64), (n,)).copy()
        self.velocities = np.zeros((n, 2), dtype=np.float64)
        self.planned = np.zeros((n, 2), dtype=np.float64)
        if time_step <= 0:
            raise ValueError(f"time_step: expected > 0, got {time_step}")
        self.time_step = float(time_step)
        self.robot_visible = bool(robot_visible)
        self.robot_radius = float(robot_radius)
        #: Static RVO2 obstacles (vertex lists) every simulator holds.
        self.polygons = list(polygons or [])
        self._build()

    @classmethod
    def from_case(
        cls, case: Case, *, time_step: float = 0.25, robot_visible: bool = False
    ) -> ObstacleCrowd:
        """The case's obstacles and static geometry; round trips in the scenarios of
        :data:`ROUND_TRIP_SCENARIOS`."""
        starts, goals, radii, v_pref = case.obstacle_arrays()
        return cls(
            starts,
            goals,
            radii,
            v_pref,
            time_step=time_step,
            robot_visible=robot_visible,
            robot_radius=case.robot_radius,
            round_trip=case.scenario in ROUND_TRIP_SCENARIOS,
            polygons=rvo_polygons(case.walls, case.pillars),
        )

    @property
    def n(self) -> int:
        """Number of obstacles."""
        return int(self.positions.shape[0])

    def _build(self) -> None:
        """One RVO2 simulator per obstacle; agent 0 is that obstacle, then the others in index
        order, then the robot (when visible). The others' preferred velocities stay zero."""
        n = self.n
        params = _params()
        self._sims: list[pyrvo.RVOSimulator] = []
        # _order[i]: the obstacle index of agent k >= 1 of simulator i.
        self._order: list[list[int]] = []
        for i in range(n):
            sim = pyrvo.RVOSimulator(self.time_step, *params, 0.3 + RADIUS_MARGIN, OTHERS_MAX_SPEED)
            sim.add_agent(
                tuple(self.positions[i]),
                *params,
                float(self.radii[i]) + RADIUS_MARGIN,
                float(self.v_pref[i]),
                (0.0, 0.0),
            )
            others = [j for j in range(n) if j != i]
            for j in others:
                sim.add_agent(
                    tuple(self.positions[j]),
                    *params,
                    float(self.radii[j]) + RADIUS_MARGIN,
                    OTHERS_MAX_SPEED,
                    (0.0, 0.0),
                )
                sim.set_agent_pref_velocity(sim.get_num_agents() - 1, (0.0, 0.0))
            if self.robot_visible:
                sim.add_agent(
                    (0.0, 0.0),
                    *params,
                    self.robot_radius + RADIUS_MARGIN,
                    OTHERS_MAX_SPEED,
                    (0.0, 0.0),
                )
                sim.set_agent_pref_velocity(sim.get_num_agents() - 1, (0.0, 0.0))
            add_polygons(sim, self.polygons)
            self._sims.append(sim)
            self._order.append(others)

    def set_time_step(self, time_step: float) -> None:
        """Change the planning step (RVO2's ``time_step``) of every simulator."""
        if time_step <= 0:
            raise ValueError(f"time_step: expected > 0, got {time_step}")
        self.time_step = float(time_step)
        for sim in self._sims:
            sim.set_time_step(self.time_step)

    def plan(self, robot_pos: np.ndarray | None = None, robot_vel: np.ndarray | None = None):
        """Compute every obstacle's next velocity from the current state (nothing moves).

        Each obstacle sees the others' current positions and velocities (the velocity of their
        last move) and, when ``robot_visible``, the robot's ``robot_pos`` / ``robot_vel``.
        Returns :attr:`planned`, (n, 2) float64 m/s.
        """
        n = self.n
        if n == 0:
            return self.planned
        pos = self.positions.tolist()
        vel = self.velocities.tolist()
        d = self.goals - self.positions
        dist = np.hypot(d[:, 0], d[:, 1])
        far = dist > 1.0
        scale = np.where(far, self.v_pref / np.where(far, dist, 1.0), 1.0)
        pref = (d * scale[:, None]).tolist()
        if self.robot_visible:
            if robot_pos is None or robot_vel is None:
                raise ValueError("robot_pos: the robot is visible, pass its position and velocity")
            rp = (float(robot_pos[0]), float(robot_pos[1]))
            rv = (float(robot_vel[0]), float(robot_vel[1]))
        out = self.planned
        for i, sim in enumerate(self._sims):
            sim.set_agent_position(0, pos[i])
            sim.set_agent_velocity(0, vel[i])
            sim.set_agent_pref_velocity(0, pref[i])
            k = 1
            for j in self._order[i]:
                sim.set_agent_position(k, pos[j])
                sim.set_agent_velocity(k, vel[j])
                k += 1
            if self.robot_visible:
                sim.set_agent_position(k, rp)
                sim.set_agent_velocity(k, rv)
            sim.do_step()
            out[i] = sim.get_agent_velocity(0).to_tuple()
        return out

    def advance(self, dt: float | None = None) -> None:
        """Move every obstacle with its planned velocity: ``p += v * dt``; ``v = planned``."""
        step = self.time_step if dt is None else float(dt)
        self.velocities[:] = self.planned
        self.positions += self.planned * step
        if self.round_trip and self.n:
            turn = self.reached_goal()
            if turn.any():
                self.goals[turn], self._returns[turn] = self._returns[turn], self.goals[turn]

    def step(
        self,
        robot_pos: np.ndarray | None = None,
        robot_vel: np.ndarray | None = None,
        dt: float | None = None,
    ) -> np.ndarray:
        """:meth:`plan` from the current state, then :meth:`advance` by ``dt`` (default
        ``time_step``; a different ``dt`` also becomes RVO2's planning step). Returns
        :attr:`velocities`."""
        if dt is not None and float(dt) != self.time_step:
            self.set_time_step(float(dt))
        self.plan(robot_pos, robot_vel)
        self.advance(dt)
        return self.velocities

    def reached_goal(self, tolerance: np.ndarray | float | None = None) -> np.ndarray:
        """(n,) bool: within ``tolerance`` (default: each radius) of the goal."""
        tol = self.radii if tolerance is None else tolerance
        d = self.goals - self.positions
        return np.hypot(d[:, 0], d[:, 1]) < tol
