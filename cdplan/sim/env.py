"""``CrowdNavEnv``: CrowdNav's crowd simulator as a gymnasium environment.

Mechanics (CrowdNav ``CrowdSim.step``; docs/simulator.md, Mechanics), one call of
:meth:`CrowdNavEnv.step` with robot velocity ``v``:

1. every obstacle plans its velocity from the pre-step state
   (:class:`~cdplan.sim.crowd.ObstacleCrowd`, CrowdNav's per-agent ORCA view);
2. swept collision check: for each obstacle, the closest distance during the step between robot
   and obstacle, both moving at constant velocity for ``dt`` (distance from the origin to the
   relative-motion segment), minus both radii; ``< 0`` is a collision. The obstacle moves with
   the velocity it just planned (``collision_check="moving"``, default); CrowdNav's own code uses
   the obstacle's *previous* velocity here (``collision_check="crowdnav"``);
3. outcome and reward, in CrowdNav's order: ``time >= time_limit - 1`` -> timeout (reward 0);
   elif collision -> ``collision_penalty``; elif ``|p + v dt - goal| < robot radius`` -> success
   (``success_reward``); elif ``d_min < discomfort_dist`` ->
   ``(d_min - discomfort_dist) * discomfort_penalty_factor * dt``; else 0;
4. everyone moves, ``p += v dt`` (also on the last step), and time advances by ``dt``.

Success and collision end the episode as ``terminated``; a timeout as ``truncated``.

**Static geometry** (the geometry scenarios, :mod:`cdplan.sim.geometry`). Pillars are obstacle
rows with zero velocity after the pedestrians' rows (so the swept check of step 2 covers them);
walls are the observation's ``walls``, and the robot collides with one when its segment
``p -> p + v dt`` comes closer than its radius. ``d_min`` (reward and ``min_distance``) is the
minimum over pedestrians, pillars and walls.

**Time limit.** 25 s in the arena scenarios (CrowdNav's). In long-route and the geometry
scenarios it scales with the route: ``25 + 1.5 * |goal - start| / v_pref`` s per case
(:func:`route_time_limit`), i.e. the arena's allowance plus half as long again as driving the
route straight. An explicit ``time_limit`` overrides both.
"""

from __future__ import annotations

from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ..runtime import DEFAULT_REWARD, N_ACTIONS, Observation, action_set, goal_reached
from .cases import (
    GEOMETRY_SCENARIOS,
    Case,
    SpawnConfig,
    check_obstacles,
    check_scenario,
    sample_case,
)
from .crowd import ObstacleCrowd
from .geometry import segment_distances

OUTCOMES = ("success", "collision", "timeout")
COLLISION_CHECKS = ("moving", "crowdnav")
ACTION_MODES = ("velocity", "discrete")
#: CrowdNav's episode time limit (s), the arena scenarios' default.
ARENA_TIME_LIMIT = 25.0
#: Long-route allowance per second of straight driving (module docstring).
ROUTE_TIME_FACTOR = 1.5
#: Scenarios whose time limit is :func:`route_time_limit` of the case's start-to-goal distance.
ROUTE_SCENARIOS = frozenset({"long-route", *GEOMETRY_SCENARIOS})
#: Wall segments per case, per scenario (the observation's ``walls`` padding); 0 elsewhere.
WALLS_PER_SCENARIO = {"corridor": 2, "doorway": 2}


def route_time_limit(route_length: float, v_pref: float) -> float:
    """Long-route time limit (s): ``ARENA_TIME_LIMIT + ROUTE_TIME_FACTOR * route_length /
    v_pref`` (``route_length`` in m, ``v_pref`` in m/s, > 0)."""
    if not v_pref > 0:
        raise ValueError(f"v_pref: expected > 0 m/s for a long-route time limit, got {v_pref}")
    return ARENA_TIME_LIMIT + ROUTE_TIME_FACTOR * float(route_length) / float(v_pref)


def swept_distances(
    rel_pos: np.ndarray, rel_vel: np.ndarray, dt: float, radius_sum: np.ndarray | float
) -> np.ndarray:
    """Closest surface-to-surface distance over one step, per obstacle, (n,) float64.

    ``rel_pos`` (n, 2): obstacle minus robot position at the start of the step; ``rel_vel``
    (n, 2): obstacle minus robot velocity, both constant during ``dt``. The relative position
    moves along the segment ``rel_pos -> rel_pos + rel_vel * dt``; its distance to the origin,
    minus ``radius_sum``, is returned (negative means the two discs overlapped at some instant).
    """
    seg = rel_vel * dt
    seg_sq = np.einsum("ij,ij->i", seg, seg)
    dot = np.einsum("ij,ij->i", rel_pos, seg)
    t = np.zeros_like(seg_sq)
    moving = seg_sq > 0.0
    np.divide(-dot, seg_sq, out=t, where=moving)
    np.clip(t, 0.0, 1.0, out=t)
    closest = rel_pos + seg * t[:, None]
    return np.hypot(closest[:, 0], closest[:, 1]) - radius_sum


def padding_for(
    scenario: str, obstacles: int | tuple[int, int], spawn: SpawnConfig | None = None
) -> int:
    """The largest obstacle-row count of a drawn case: the count's upper bound, times
    ``spawn.route_patches`` in long-route (the count is per patch there), plus
    ``spawn.pillars`` in pillars (pillars are obstacle rows)."""
    high = check_obstacles(obstacles)[1]
    name = check_scenario(scenario)
    if name == "long-route":
        return high * (spawn or SpawnConfig()).route_patches
    if name == "pillars":
        return high + (spawn or SpawnConfig()).pillars
    return high


class CrowdNavEnv(gym.Env):
    """CrowdNav's circle-/square-crossing crowd with ORCA obstacles, and the long-route scenario.

    Options (keyword arguments; defaults are CrowdNav's):

    * ``scenario``: a name of :data:`cdplan.sim.SCENARIOS` (``"circle-crossing"``,
      ``"square-crossing"``, ``"long-route"``);
    * ``obstacles``: an int, or an inclusive ``(low, high)`` range drawn per episode (per
      patch in long-route);
    * ``max_obstacles``: padding size of the observation (default: the largest count, times
      ``route_patches`` in long-route, plus ``spawn.pillars`` in pillars);
    * ``max_walls``: padding size of the observation's ``walls`` (default: the scenario's
      :data:`WALLS_PER_SCENARIO`; with 0 the observation has no ``walls`` keys, as before);
    * ``robot_visible``: whether obstacles see (and avoid) the robot (default False);
    * ``time_step`` 0.25 s; ``time_limit``: None = the scenario's rule (module docstring);
    * ``spawn``: a :class:`~cdplan.sim.cases.SpawnConfig` (sizes, speeds, geometry). The
      per-field options ``robot_radius`` / ``obstacle_radius`` 0.3 m, ``v_pref`` (robot) /
      ``obstacle_v_pref`` 1 m/s, ``circle_radius`` 4 m, ``square_width`` 10 m and
      ``discomfort_dist`` 0.2 m replace single fields of it (None = keep);
    * rewards: ``success_reward`` 1, ``collision_penalty`` -0.25, ``discomfort_dist`` (the
      spawn's), ``discomfort_penalty_factor`` 0.5;
    * ``action_mode``: ``"velocity"`` (a (2,) world-frame velocity in m/s; its norm is capped at
      ``v_pref``) or ``"discrete"`` (an index into the 81-action set of
      :mod:`cdplan.runtime._actions`);
    * ``collision_check``: ``"moving"`` (default) or ``"crowdnav"`` (see the module docstring).

    ``reset(seed=..., options={"case": case})`` replays a :class:`~cdplan.sim.cases.Case`; without
    a case, one is drawn with :func:`~cdplan.sim.cases.sample_case` from ``np_random``.

    Observation: the mapping layout of :mod:`cdplan.runtime._observation` (float32; obstacles
    padded to ``max_obstacles`` rows with ``obstacle_mask``). Obstacles appear with their current
    position, the velocity of their last move, and radius; ``robot_vel`` is the last commanded
    velocity (zero at reset). ``info``: ``outcome`` (``"success"`` / ``"collision"`` /
    ``"timeout"``, None while running), ``min_distance`` (smallest surface-to-surface
    separation so far in the episode, m; inf without obstacles), ``time`` (s).

    The true state is on the env: :attr:`robot_pos`, :attr:`robot_vel`, :attr:`goal`,
    :attr:`crowd` (positions, velocities of the obstacles), :attr:`case`, :attr:`time`.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": [], "render_fps": 4}

    def __init__(
        self,
        scenario: str = "circle-crossing",
        obstacles: int | tuple[int, int] = 5,
        *,
        max_obstacles: int | None = None,
        max_walls: int | None = None,
        robot_visible: bool = False,
        time_step: float = 0.25,
        time_limit: float | None = None,
        spawn: SpawnConfig | None = None,
        robot_radius: float | None = None,
        obstacle_radius: float | None = None,
        v_pref: float | None = None,
        obstacle_v_pref: float | None = None,
        circle_radius: float | None = None,
        square_width: float | None = None,
        success_reward: float = DEFAULT_REWARD.success_reward,
        collision_penalty: float = DEFAULT_REWARD.collision_penalty,
        discomfort_dist: float | None = None,
        discomfort_penalty_factor: float = DEFAULT_REWARD.discomfort_factor,
        action_mode: str = "velocity",
        collision_check: str = "moving",
        render_mode: str | None = None,
    ) -> None:
        super().__init__()
        self.scenario = check_scenario(scenario)
        self.obstacles = check_obstacles(obstacles)
        # The one place the per-field options become the SpawnConfig.
        self.spawn = SpawnConfig.build(
            spawn,
            robot_radius=robot_radius,
            robot_v_pref=v_pref,
            obstacle_radius=obstacle_radius,
            obstacle_v_pref=obstacle_v_pref,
            circle_radius=circle_radius,
            square_width=square_width,
            discomfort_dist=discomfort_dist,
        )
        high = padding_for(self.scenario, self.obstacles, self.spawn)
        self.max_obstacles = high if max_obstacles is None else int(max_obstacles)
        if self.max_obstacles < high:
            raise ValueError(
                f"max_obstacles: expected >= {high} (the largest obstacle count of a case), "
                f"got {max_obstacles}"
            )
        self.max_walls = WALLS_PER_SCENARIO.get(self.scenario, 0)
        if max_walls is not None:
            if isinstance(max_walls, bool) or not isinstance(max_walls, (int, np.integer)):
                raise ValueError(f"max_walls: expected an int >= 0, got {max_walls!r}")
            if max_walls < self.max_walls:
                raise ValueError(
                    f"max_walls: expected >= {self.max_walls} (the walls of a {self.scenario} "
                    f"case), got {max_walls}"
                )
            self.max_walls = int(max_walls)
        for name, value in (
            ("time_step", time_step),
            ("time_limit", 1.0 if time_limit is None else time_limit),
        ):
            if not np.isfinite(value) or value <= 0:
                raise ValueError(f"{name}: expected a finite value > 0, got {value}")
        if action_mode not in ACTION_MODES:
            raise ValueError(
                f"action_mode: expected one of {list(ACTION_MODES)}, got {action_mode!r}"
            )
        if collision_check not in COLLISION_CHECKS:
            raise ValueError(
                f"collision_check: expected one of {list(COLLISION_CHECKS)}, "
                f"got {collision_check!r}"
            )
        if render_mode is not None:
            raise ValueError(f"render_mode: this env does not render, got {render_mode!r}")
        self.render_mode = None
        self.robot_visible = bool(robot_visible)
        self.time_step = float(time_step)
        self._time_limit_option = None if time_limit is None else float(time_limit)
        sp = self.spawn
        # Flat copies of the spawn fields: read by callers that predate SpawnConfig.
        self.robot_radius = sp.robot_radius
        self.obstacle_radius = sp.obstacle_radius
        self.v_pref = sp.robot_v_pref
        self.obstacle_v_pref = sp.obstacle_v_pref
        self.circle_radius = sp.circle_radius
        self.square_width = sp.square_width
        self.discomfort_dist = sp.discomfort_dist
        #: The current episode's limit (s); before the first reset, the configured route's.
        self.time_limit = self._episode_time_limit(sp.route_length, sp.robot_v_pref)
        self.success_reward = float(success_reward)
        self.collision_penalty = float(collision_penalty)
        self.discomfort_penalty_factor = float(discomfort_penalty_factor)
        self.action_mode = action_mode
        self.collision_check = collision_check

        m = self.max_obstacles
        inf = np.float32(np.inf)
        obst_low = np.full((m, 5), -inf, dtype=np.float32)
        obst_low[:, 4] = 0.0
        space = {
            "robot_pos": spaces.Box(-inf, inf, (2,), np.float32),
            "robot_vel": spaces.Box(-inf, inf, (2,), np.float32),
            "goal": spaces.Box(-inf, inf, (2,), np.float32),
            "v_pref": spaces.Box(0.0, inf, (1,), np.float32),
            "radius": spaces.Box(0.0, inf, (1,), np.float32),
            "obstacles": spaces.Box(obst_low, np.full((m, 5), inf, np.float32), (m, 5)),
            "obstacle_mask": spaces.Box(0, 1, (m,), np.int8),
        }
        if self.max_walls:
            w = self.max_walls
            space["walls"] = spaces.Box(-inf, inf, (w, 4), np.float32)
            space["wall_mask"] = spaces.Box(0, 1, (w,), np.int8)
        self.observation_space = spaces.Dict(space)
        if action_mode == "velocity":
            self.action_space = spaces.Box(-self.v_pref, self.v_pref, (2,), np.float32)
        else:
            self.action_space = spaces.Discrete(N_ACTIONS)
        self._actions = action_set(self.v_pref)

        # Episode state (set by reset).
        self.case: Case | None = None
        self.crowd: ObstacleCrowd | None = None
        self.robot_pos = np.zeros(2, dtype=np.float64)
        self.robot_vel = np.zeros(2, dtype=np.float64)
        self.goal = np.zeros(2, dtype=np.float64)
        self.steps = 0
        self.min_distance = float("inf")
        self.outcome: str | None = None
        self._radius_sum = np.zeros(0, dtype=np.float64)
        #: The case's pillars as obstacle rows (K, 5: px, py, 0, 0, r) and walls (m, 4).
        self._pillar_rows = np.zeros((0, 5), dtype=np.float64)
        self.walls = np.zeros((0, 4), dtype=np.float64)
        self._case_v_pref = self.v_pref
        self._case_radius = self.robot_radius

    # -- properties -------------------------------------------------------------------------
    @property
    def time(self) -> float:
        """Simulated time since reset (s)."""
        return self.steps * self.time_step

    def case_params(self) -> dict[str, float | int]:
        """The spawn parameters this env draws its cases with (``self.spawn`` as a dict)."""
        return self.spawn.to_dict()

    def _episode_time_limit(self, route_length: float, v_pref: float) -> float:
        """The explicit ``time_limit``, else the scenario's rule (module docstring)."""
        if self._time_limit_option is not None:
            return self._time_limit_option
        if self.scenario in ROUTE_SCENARIOS:
            return route_time_limit(route_length, v_pref)
        return ARENA_TIME_LIMIT

    # -- gymnasium API ----------------------------------------------------------------------
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Start an episode: replay ``options["case"]`` or draw a case from ``np_random``.

        Returns ``(observation, info)`` as gymnasium does; ``seed`` seeds ``np_random`` first.
        """
        super().reset(seed=seed)
        options = options or {}
        case = options.get("case")
        if case is None:
            case = sample_case(self.np_random, self.scenario, self.obstacles, spawn=self.spawn)
        elif not isinstance(case, Case):
            raise ValueError(f"options['case']: expected a Case, got {type(case).__name__}")
        if case.n_obstacles + case.n_pillars > self.max_obstacles:
            raise ValueError(
                f"options['case']: has {case.n_obstacles + case.n_pillars} obstacles (pillars "
                f"included), more than this env's max_obstacles={self.max_obstacles}"
            )
        if len(case.walls) > self.max_walls:
            raise ValueError(
                f"options['case']: has {len(case.walls)} walls, more than this env's "
                f"max_walls={self.max_walls}"
            )
        self.case = case
        self.crowd = ObstacleCrowd.from_case(
            case, time_step=self.time_step, robot_visible=self.robot_visible
        )
        self.robot_pos = np.array(case.robot_start, dtype=np.float64)
        self.goal = np.array(case.robot_goal, dtype=np.float64)
        self.robot_vel = np.zeros(2, dtype=np.float64)
        self._case_radius = float(case.robot_radius)
        self._case_v_pref = float(case.robot_v_pref)
        self._pillar_rows = np.zeros((case.n_pillars, 5), dtype=np.float64)
        if case.n_pillars:
            pillars = np.array(case.pillars, dtype=np.float64)
            self._pillar_rows[:, 0:2] = pillars[:, 0:2]
            self._pillar_rows[:, 4] = pillars[:, 2]
        self.walls = np.array(case.walls, dtype=np.float64).reshape(-1, 4)
        self._radius_sum = (
            np.concatenate([self.crowd.radii, self._pillar_rows[:, 4]]) + self._case_radius
        )
        self._actions = action_set(self._case_v_pref)
        route = float(np.hypot(*(self.goal - self.robot_pos)))
        self.time_limit = self._episode_time_limit(route, self._case_v_pref)
        self.steps = 0
        self.outcome = None
        at_rest = np.zeros((self.crowd.n, 2))
        self.min_distance = self._closest(at_rest, np.zeros(2), self.robot_pos, 0.0)
        return self._observation(), self._info()

    def step(self, action: Any) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        """Advance one tick (``time_step`` s) with the robot command ``action`` (see the module
        docstring for the order of events).

        Returns ``(observation, reward, terminated, truncated, info)``; stepping before ``reset`` or
        after the episode ended raises ``RuntimeError``.
        """
        if self.crowd is None:
            raise RuntimeError("step: call reset() first")
        if self.outcome is not None:
            raise RuntimeError(f"step: the episode ended ({self.outcome}); call reset()")
        v = self._velocity(action)
        dt = self.time_step
        crowd = self.crowd
        # 1. obstacles plan from the pre-step state (they see the robot's last velocity).
        planned = crowd.plan(self.robot_pos, self.robot_vel)
        # 2. swept collision check (pillars are rows at rest; walls against the robot's segment).
        obst_vel = planned if self.collision_check == "moving" else crowd.velocities
        end = self.robot_pos + v * dt
        d_min = self._closest(obst_vel, v, end, dt)
        collision = d_min < 0.0
        # the one arrival rule of the planner, the bridge and the viewer (cdplan.runtime)
        reaching_goal = goal_reached(end, self.goal, self._case_radius)
        # 3. outcome and reward, CrowdNav's order.
        terminated = truncated = False
        if self.time >= self.time_limit - 1:
            reward, truncated, self.outcome = 0.0, True, "timeout"
        elif collision:
            reward, terminated, self.outcome = self.collision_penalty, True, "collision"
        elif reaching_goal:
            reward, terminated, self.outcome = self.success_reward, True, "success"
        elif d_min < self.discomfort_dist:
            reward = (d_min - self.discomfort_dist) * self.discomfort_penalty_factor * dt
        else:
            reward = 0.0
        # 4. everyone moves.
        self.robot_pos = end
        self.robot_vel = v
        crowd.advance(dt)
        self.steps += 1
        if d_min < self.min_distance:
            self.min_distance = d_min
        return self._observation(), float(reward), terminated, truncated, self._info()

    # -- helpers ----------------------------------------------------------------------------
    def _closest(self, obst_vel: np.ndarray, v: np.ndarray, end: np.ndarray, dt: float) -> float:
        """Smallest surface distance of this step (m): pedestrians moving with ``obst_vel``,
        pillars at rest, the robot from ``robot_pos`` to ``end`` with velocity ``v``; inf if
        there is nothing."""
        crowd = self.crowd
        assert crowd is not None  # internal: called after reset set it
        d_min = float("inf")
        if crowd.n or self._pillar_rows.shape[0]:
            pos, vel = crowd.positions, obst_vel
            if self._pillar_rows.shape[0]:
                pos = np.concatenate([pos, self._pillar_rows[:, 0:2]])
                vel = np.concatenate([vel, self._pillar_rows[:, 2:4]])
            dist = swept_distances(pos - self.robot_pos, vel - v, dt, self._radius_sum)
            d_min = float(dist.min())
        if self.walls.shape[0]:
            wall = segment_distances(self.robot_pos, end, self.walls) - self._case_radius
            d_min = min(d_min, float(wall.min()))
        return d_min

    def _velocity(self, action: Any) -> np.ndarray:
        if self.action_mode == "discrete":
            try:
                idx = int(action)
            except (TypeError, ValueError) as exc:
                raise ValueError(
                    f"action: expected an index in [0, {N_ACTIONS}), got {action!r}"
                ) from exc
            if not 0 <= idx < N_ACTIONS or idx != action:
                raise ValueError(f"action: expected an index in [0, {N_ACTIONS}), got {action!r}")
            return self._actions[idx].copy()
        try:
            v = np.array(action, dtype=np.float64).reshape(-1)  # a copy: never alias the caller
        except (TypeError, ValueError) as exc:
            raise ValueError(f"action: expected a velocity (2,) in m/s, got {action!r}") from exc
        if v.shape != (2,):
            raise ValueError(f"action: expected a velocity of shape (2,), got {np.shape(action)}")
        if not (np.isfinite(v[0]) and np.isfinite(v[1])):
            raise ValueError(f"action: expected finite velocity, got {v.tolist()}")
        speed = float(np.hypot(v[0], v[1]))
        if speed > self._case_v_pref:
            v *= self._case_v_pref / speed
        return v

    def observation(self) -> Observation:
        """The current observation as a :class:`cdplan.runtime.Observation` (only real rows).

        ``step`` and ``reset`` return its mapping layout, ``to_dict(max_obstacles)``.
        """
        crowd = self.crowd
        if crowd is None:
            raise RuntimeError("observation: call reset() first")
        obstacles = np.concatenate([crowd.positions, crowd.velocities, crowd.radii[:, None]], 1)
        if self._pillar_rows.shape[0]:
            obstacles = np.concatenate([obstacles, self._pillar_rows])
        # Observation(...) validates and copies like Observation.create (no unvalidated one can
        # exist): a few microseconds per step, small beside the crowd's ORCA planning.
        return Observation(
            robot_pos=self.robot_pos,
            robot_vel=self.robot_vel,
            goal=self.goal,
            v_pref=self._case_v_pref,
            radius=self._case_radius,
            obstacles=obstacles,
            walls=self.walls,
        )

    def _observation(self) -> dict[str, np.ndarray]:
        walls = self.max_walls or None
        return self.observation().to_dict(self.max_obstacles, max_walls=walls)

    def _info(self) -> dict[str, Any]:
        return {"outcome": self.outcome, "min_distance": self.min_distance, "time": self.time}
