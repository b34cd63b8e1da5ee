"""Episodes stepped in lockstep: several envs advance together, decisions batched.

One runner serves the three uses of the trainer: ORCA demonstrations (imitation warm start),
epsilon-greedy RL episodes and greedy validation. Each env slot keeps its own
:class:`cdplan.runtime.HistoryBuffer`; each tick, the causal state C_t of every active episode
is recorded (:func:`cdplan.train.causal.causal_state`) and, for the learned policy, the
decision module scores all active episodes in one forward pass.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
import torch

from cdplan.runtime import N_ACTIONS, as_observation, pack_inputs, unit_action_set

from .causal import CausalArrays, causal_state, history_buffer
from .config import MIX, TrainConfig
from .decision import DecisionModule

if TYPE_CHECKING:
    from cdplan.sim import ORCAPolicy

    from .session import SessionDecision


#: Tag of the exploration streams in their SeedSequence (``exploration_seeding="episode"``).
EXPLORATION_STREAM = 0x45585052  # "EXPR"


def exploration_rngs(cfg: TrainConfig, case_indices: Sequence[int]) -> list[np.random.Generator]:
    """One epsilon-greedy stream per RL episode (``exploration_seeding="episode"``): numpy's
    SeedSequence of ``(seed, EXPLORATION_STREAM, case index)``, so an episode draws the same
    numbers in whichever process and lockstep group it runs."""
    return [np.random.default_rng([cfg.seed, EXPLORATION_STREAM, int(i)]) for i in case_indices]


@dataclass
class EpisodeResult:
    """One finished episode: causal states C_0..C_T, rewards r_0..r_{T-1}, outcome."""

    case_index: int
    states: list[CausalArrays]
    rewards: list[float]
    outcome: str
    time: float
    n_obstacles: int
    v_pref: float
    #: the robot's distance to its goal (m) at ticks 0..T (recorded with the states)
    goal_distances: list[float] = field(default_factory=list)

    @property
    def terminal(self) -> bool:
        """Ended by success or collision; a timeout is a truncation (stored only with
        ``timeout_episodes="store"``, its last transition bootstrapped)."""
        return self.outcome in ("success", "collision")


def make_envs(cfg: TrainConfig, n: int) -> list:
    """``n`` velocity-mode envs configured like the training scenario.

    With scenario mix the envs replay cases of any family of the mix: padded to its rows and
    walls (:mod:`cdplan.train.mix`), each episode's time limit set by :func:`run_group`.
    """
    from cdplan.sim import CrowdNavEnv

    if cfg.scenario == MIX:
        from .mix import mix_walls

        max_walls: int | None = mix_walls(cfg.scenario_mix)
        scenario, obstacles = "circle-crossing", 0  # replayed cases only: never drawn here
    else:
        max_walls = None  # the env's default: the scenario's own walls
        scenario, obstacles = cfg.scenario, (cfg.obstacles_low, cfg.obstacles_high)
    return [
        CrowdNavEnv(
            scenario=scenario,
            obstacles=obstacles,
            time_step=cfg.time_step,
            time_limit=cfg.time_limit,
            action_mode="velocity",
            max_obstacles=cfg.max_obstacles,
            max_walls=max_walls,
        )
        for _ in range(n)
    ]


def run_group(
    envs: list,
    cases: Sequence,
    case_indices: Sequence[int],
    cfg: TrainConfig,
    *,
    module: DecisionModule | None = None,
    demonstrator: str | None = None,
    epsilons: Sequence[float] | None = None,
    generator: torch.Generator | None = None,
    record: bool = True,
    oracle: bool = False,
    session: SessionDecision | None = None,
    rngs: Sequence[np.random.Generator] | None = None,
) -> list[EpisodeResult]:
    """Run ``len(cases)`` episodes (<= ``len(envs)``) together to their ends.

    Exactly one of ``module`` (learned policy; epsilon-greedy when ``epsilons`` given, drawing
    from ``generator``, or per episode from ``rngs``: one numpy generator per case, each tick
    a uniform draw then an action index) or ``demonstrator="orca"`` (CrowdNav ORCA,
    ``cfg.il_safety_space``).
    ``record``: keep the causal states (training); validation passes False.
    ``oracle``: the module's look-ahead gets the obstacles' true next velocities
    (:func:`next_obstacle_velocities`) instead of assuming constant velocity.
    ``session``: ``module``'s decision as an onnxruntime session (:mod:`cdplan.train.session`,
    the trainer's ``onnx_rollouts``), used for every decision but the oracle's.
    """
    if (module is None) == (demonstrator is None):
        raise ValueError("run_group: pass exactly one of module or demonstrator")
    n = len(cases)
    if n > len(envs):
        raise ValueError(f"cases: expected at most {len(envs)} (the env count), got {n}")
    spec = module.spec if module is not None else _spec_of(cfg)
    m_max = cfg.max_obstacles
    walls = cfg.wall_rows if module is None else module.wall_rows
    unit = unit_action_set()
    policies: list[ORCAPolicy] = []  # with a demonstrator: one per env
    if demonstrator is not None:
        from cdplan.sim import ORCAPolicy

        policies = [ORCAPolicy(cfg.il_safety_space, time_step=cfg.time_step) for _ in range(n)]
    obs = []
    bufs = [history_buffer(spec) for _ in range(n)]
    states: list[list[CausalArrays]] = [[] for _ in range(n)]
    goal_d: list[list[float]] = [[] for _ in range(n)]
    rewards: list[list[float]] = [[] for _ in range(n)]
    results: list[EpisodeResult | None] = [None] * n
    for i in range(n):
        o, _ = envs[i].reset(options={"case": cases[i]})
        if cfg.scenario == MIX:  # the env's own rule would be its (arena) scenario's
            from .mix import case_time_limit

            envs[i].time_limit = case_time_limit(cfg, cases[i])
        obs.append(as_observation(o))
    active = list(range(n))
    while active:
        if record:
            for i in active:
                states[i].append(causal_state(spec, obs[i], bufs[i], m_max, wall_rows=walls))
                goal_d[i].append(_goal_distance(obs[i]))
        else:
            for i in active:
                bufs[i].begin(obs[i])
        if module is not None:
            nxt = next_obstacle_velocities([envs[i] for i in active], m_max) if oracle else None
            vels = _decide(
                module,
                [obs[i] for i in active],
                [bufs[i] for i in active],
                m_max,
                nxt,
                session=None if oracle else session,
            )
            if epsilons is not None and rngs is not None:
                for j, i in enumerate(active):
                    if rngs[i].random() < epsilons[i]:
                        vels[j] = unit[int(rngs[i].integers(N_ACTIONS))] * obs[i].v_pref
            elif epsilons is not None:
                u = torch.rand(len(active), generator=generator)
                rand_a = torch.randint(0, N_ACTIONS, (len(active),), generator=generator)
                for j, i in enumerate(active):
                    if float(u[j]) < epsilons[i]:
                        vels[j] = unit[int(rand_a[j])] * obs[i].v_pref
        else:
            vels = np.stack([policies[i](obs[i]) for i in active])
        still = []
        for j, i in enumerate(active):
            o, r, term, trunc, info = envs[i].step(vels[j])
            bufs[i].push(obs[i], envs[i].robot_vel)
            rewards[i].append(float(r))
            obs[i] = as_observation(o)
            if term or trunc:
                if record:
                    states[i].append(causal_state(spec, obs[i], bufs[i], m_max, wall_rows=walls))
                    goal_d[i].append(_goal_distance(obs[i]))
                results[i] = EpisodeResult(
                    case_index=int(case_indices[i]),
                    states=states[i],
                    rewards=rewards[i],
                    outcome=str(info["outcome"]),
                    time=float(info["time"]),
                    n_obstacles=int(cases[i].n_obstacles),
                    v_pref=float(cases[i].robot_v_pref),
                    goal_distances=goal_d[i],
                )
            else:
                still.append(i)
        active = still
    return [r for r in results if r is not None]


def _spec_of(cfg: TrainConfig):
    from cdplan.runtime import state_spec

    return state_spec(cfg.state)


def _goal_distance(o) -> float:
    return float(np.hypot(*(np.asarray(o.goal) - np.asarray(o.robot_pos))))


def next_obstacle_velocities(envs: Sequence, m_max: int) -> torch.Tensor:
    """The obstacles' velocities over the coming step [len(envs), m_max, 2] (0-padded).

    Read from each env's crowd before it steps (:meth:`cdplan.sim.ObstacleCrowd.plan`, which
    moves nothing, from the same pre-step state the env's ``step`` plans from): exact, since
    what the obstacles do next does not depend on the robot's coming action. Rows follow the
    observation's obstacle order, as :func:`cdplan.runtime.pack_inputs` packs them.
    """
    out = torch.zeros(len(envs), m_max, 2)
    for j, env in enumerate(envs):
        planned = env.crowd.plan(env.robot_pos, env.robot_vel)
        out[j, : planned.shape[0]] = torch.from_numpy(planned)
    return out


@torch.no_grad()
def _decide(
    module: DecisionModule,
    obs_list,
    bufs,
    m_max: int,
    next_vel: torch.Tensor | None = None,
    *,
    session: SessionDecision | None = None,
) -> np.ndarray:
    """Greedy velocities [n, 2] (float64, world frame) for a batch of observations: the
    module's ``velocity`` output, packed exactly as :class:`cdplan.runtime.Planner` packs
    (``next_vel``: the oracle look-ahead's next obstacle velocities, or None; ``session``: run
    the module's graph in onnxruntime instead, never with ``next_vel``)."""
    feed = pack_inputs(
        module.spec, obs_list, histories=bufs, rows=m_max, wall_rows=module.wall_rows
    )
    if session is not None:
        if next_vel is not None:
            raise ValueError("session: the graph has no oracle look-ahead; decide in torch")
        return session.velocities(feed).astype(np.float64)
    inputs = (torch.from_numpy(x) for x in feed.values())
    _, _, velocity = module.decide(*inputs, next_obstacle_velocity=next_vel)
    return velocity.numpy().astype(np.float64)
