"""Baseline robot policies and the small :class:`Policy` protocol the episode runner drives.

A policy is any object with ``reset()`` (called at the start of every episode) and
``__call__(obs) -> velocity``: ``obs`` is the env's observation mapping or a
:class:`cdplan.runtime.Observation`, the result a world-frame velocity (2,) in m/s.
:class:`PlannerPolicy` adapts anything with ``step(obs) -> Command`` (``.velocity``), such as the
runtime's ``Planner``.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, Protocol, cast, runtime_checkable

import numpy as np
import pyrvo

from ..runtime import Observation
from .crowd import (
    MAX_NEIGHBORS,
    NEIGHBOR_DIST,
    OTHERS_MAX_SPEED,
    RADIUS_MARGIN,
    TIME_HORIZON,
    TIME_HORIZON_OBST,
    preferred_velocity,
)
from .geometry import add_polygons


@runtime_checkable
class Policy(Protocol):
    """What :func:`cdplan.sim.metrics.run_episodes` drives."""

    def reset(self) -> None:
        """Forget the previous episode."""

    def __call__(self, obs: Mapping[str, Any] | Observation) -> np.ndarray:
        """World-frame velocity command (2,) in m/s for this tick."""
        ...


def unpack(obs: Mapping[str, Any] | Observation):
    """``(robot_pos, robot_vel, goal, v_pref, radius, obstacles (n, 5))`` as float64, from
    either layout, without validation (policies are fed the env's output)."""
    if isinstance(obs, Observation):
        return (
            obs.robot_pos,
            obs.robot_vel,
            obs.goal,
            obs.v_pref,
            obs.radius,
            obs.obstacles,
        )
    obstacles = np.asarray(obs.get("obstacles", np.zeros((0, 5))), dtype=np.float64).reshape(-1, 5)
    mask = obs.get("obstacle_mask")
    if mask is not None:
        obstacles = obstacles[np.asarray(mask).astype(bool)]
    return (
        np.asarray(obs["robot_pos"], dtype=np.float64),
        np.asarray(obs["robot_vel"], dtype=np.float64),
        np.asarray(obs["goal"], dtype=np.float64),
        float(np.asarray(obs.get("v_pref", 1.0)).reshape(-1)[0]),
        float(np.asarray(obs.get("radius", 0.3)).reshape(-1)[0]),
        obstacles,
    )


def walls_of(obs: Mapping[str, Any] | Observation) -> np.ndarray:
    """The wall segments (m, 4) of either layout (none when the mapping has no ``walls``)."""
    if isinstance(obs, Observation):
        return obs.walls if obs.walls is not None else np.zeros((0, 4))
    walls = np.asarray(obs.get("walls", np.zeros((0, 4))), dtype=np.float64).reshape(-1, 4)
    mask = obs.get("wall_mask")
    return walls if mask is None else walls[np.asarray(mask).astype(bool)]


class StraightPolicy:
    """Straight to the goal at ``v_pref``, slowing within 1 m like CrowdNav's ORCA preferred
    velocity (``goal - position``, capped at ``v_pref``). Ignores obstacles."""

    name = "straight"

    def reset(self) -> None:
        """Nothing to reset: the policy keeps no state."""
        pass

    def __call__(self, obs: Mapping[str, Any] | Observation) -> np.ndarray:
        """World-frame velocity (m/s) straight to the goal at ``v_pref``, slower within 1 m."""
        pos, _vel, goal, v_pref, _r, _obst = unpack(obs)
        v = preferred_velocity(goal - pos, v_pref)
        speed = float(np.hypot(v[0], v[1]))
        if speed > v_pref:
            v *= v_pref / speed
        return v


class ORCAPolicy:
    """CrowdNav's ORCA robot policy (``crowd_sim/envs/policy/orca.py``).

    Its own RVO2 simulator holds the robot (agent 0, max speed ``v_pref``) and every observed
    obstacle (max speed 1) with their positions and velocities from the observation; the
    obstacles' preferred velocities are zero (their goals are unknown), the robot's is
    ``goal - position`` scaled to ``v_pref`` beyond 1 m. Every radius is ``r + 0.01 +
    safety_space`` (CrowdNav adds the safety space to all agents of this simulator). The
    observation's walls are RVO2 obstacles of the simulator (pillars are obstacle rows, agents
    at rest). The simulator persists while the obstacle count and the walls stay the same
    (like CrowdNav).
    ``time_step`` must equal the env's (0.25 s by default).
    """

    name = "orca"

    def __init__(
        self,
        safety_space: float = 0.0,
        *,
        time_step: float = 0.25,
        neighbor_dist: float = NEIGHBOR_DIST,
        max_neighbors: int = MAX_NEIGHBORS,
        time_horizon: float = TIME_HORIZON,
        time_horizon_obst: float = TIME_HORIZON_OBST,
        max_speed: float = OTHERS_MAX_SPEED,
    ) -> None:
        if not np.isfinite(safety_space) or safety_space < 0:
            raise ValueError(f"safety_space: expected a finite value >= 0, got {safety_space}")
        if not np.isfinite(time_step) or time_step <= 0:
            raise ValueError(f"time_step: expected a finite value > 0, got {time_step}")
        self.safety_space = float(safety_space)
        self.time_step = float(time_step)
        self.params = (
            float(neighbor_dist),
            int(max_neighbors),
            float(time_horizon),
            float(time_horizon_obst),
        )
        self.max_speed = float(max_speed)
        self._sim: pyrvo.RVOSimulator | None = None
        self._n = -1
        self._walls = b""

    def reset(self) -> None:
        """Forget the RVO2 simulator; the next call builds a fresh one."""
        self._sim = None
        self._n = -1
        self._walls = b""

    def __call__(self, obs: Mapping[str, Any] | Observation) -> np.ndarray:
        """ORCA's world-frame velocity (m/s) for the robot of ``obs`` among its obstacles."""
        pos, vel, goal, v_pref, radius, obst = unpack(obs)
        n = obst.shape[0]
        pos_t = (float(pos[0]), float(pos[1]))
        vel_t = (float(vel[0]), float(vel[1]))
        rows = obst.tolist()
        walls = walls_of(obs)
        key = walls.tobytes()
        sim = self._sim
        if sim is None or n != self._n or key != self._walls:
            p = self.params
            sim = pyrvo.RVOSimulator(self.time_step, *p, 0.3, self.max_speed)
            sim.add_agent(pos_t, *p, radius + RADIUS_MARGIN + self.safety_space, v_pref, vel_t)
            for row in rows:
                sim.add_agent(
                    (row[0], row[1]),
                    *p,
                    row[4] + RADIUS_MARGIN + self.safety_space,
                    self.max_speed,
                    (row[2], row[3]),
                )
            add_polygons(sim, [[(w[0], w[1]), (w[2], w[3])] for w in walls.tolist()])
            self._sim, self._n, self._walls = sim, n, key
        else:
            sim.set_agent_position(0, pos_t)
            sim.set_agent_velocity(0, vel_t)
            for k, row in enumerate(rows, start=1):
                sim.set_agent_position(k, (row[0], row[1]))
                sim.set_agent_velocity(k, (row[2], row[3]))
        pref = preferred_velocity(goal - pos, v_pref)
        sim.set_agent_pref_velocity(0, (float(pref[0]), float(pref[1])))
        for k in range(1, n + 1):
            sim.set_agent_pref_velocity(k, (0.0, 0.0))
        sim.do_step()
        return np.array(sim.get_agent_velocity(0).to_tuple(), dtype=np.float64)


class PlannerPolicy:
    """Adapts an object with ``step(obs) -> Command`` (``.velocity``) and optionally
    ``reset()`` — e.g. the runtime ``Planner`` — to :class:`Policy`."""

    def __init__(self, planner: Any, name: str | None = None) -> None:
        if not callable(getattr(planner, "step", None)):
            raise ValueError(
                f"planner: expected an object with step(obs), got {type(planner).__name__}"
            )
        self.planner = planner
        self.name = name or type(planner).__name__

    def reset(self) -> None:
        """Call the planner's ``reset()`` if it has one (a new episode)."""
        reset = getattr(self.planner, "reset", None)
        if callable(reset):
            reset()

    def __call__(self, obs: Mapping[str, Any] | Observation) -> np.ndarray:
        """The planner's world-frame velocity command (m/s) for ``obs``, as a (2,) float64 array."""
        cmd = self.planner.step(obs)
        return np.asarray(getattr(cmd, "velocity", cmd), dtype=np.float64).reshape(2)


def as_policy(decider: Any) -> Policy:
    """``decider`` as a :class:`Policy`: a callable (a policy) as it is, anything else with
    ``step(obs)`` (the runtime ``Planner``) wrapped in :class:`PlannerPolicy`. The one adapter
    direction: consumers drive policies, planners are adapted to them."""
    return cast(Policy, decider) if callable(decider) else PlannerPolicy(decider)


def make_policy(name: str, *, safety_space: float = 0.0, time_step: float = 0.25) -> Policy:
    """A baseline by name: ``"orca"`` or ``"straight"``."""
    if name == "orca":
        return ORCAPolicy(safety_space, time_step=time_step)
    if name == "straight":
        return StraightPolicy()
    raise ValueError(f"policy: expected 'orca' or 'straight', got {name!r}")
