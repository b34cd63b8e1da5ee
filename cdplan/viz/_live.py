"""Live episodes: run planners in :class:`cdplan.sim.CrowdNavEnv` and log them as tracks.

Planner names (what the GUI's dropdown and ``cdplan view --planner`` accept) are those of
:func:`cdplan.sim.resolve_model`: the bundled planners (``cd-lstm-rl`` causal, ``lstm-rl``),
the baselines (``orca``, ``straight``), an ``.onnx`` path or a run directory; the dropdown
offers :func:`cdplan.sim.available_models`.

Compare mode runs two planners on the same case in two envs. The robot is invisible to the
obstacles (the paper's setting), so both envs move the obstacles identically; with an attack
both tracks draw their disturbances (:class:`cdplan.sim.PositionAttack`, paper eq. 9) from
the stream ``cdplan eval`` uses for that case (:func:`cdplan.sim.attack_episode_seed` with the
case-set seed), so the viewer shows the very episode eval scores.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ._episode import Episode, Frame, Track
from ._model import ViewerModel


@dataclass(frozen=True, slots=True)
class CaseSpec:
    """Which case to show: the ``index``-th test case of ``make_cases(scenario, ...)``.

    ``seed`` is the case-set seed (cdplan.sim's seeding scheme), ``attack_p`` the probability
    P_D that the planner's robot position is disturbed on a tick and ``attack_delta`` (m) the
    disturbance radius delta (paper eq. 9: uniform in [p - delta, p + delta] per axis).
    """

    scenario: str = "circle-crossing"
    obstacles: int = 5
    seed: int = 0
    index: int = 0
    split: str = "test"
    attack_p: float = 0.0
    attack_delta: float = 0.0

    def __post_init__(self) -> None:
        if not isinstance(self.obstacles, (int, np.integer)) or self.obstacles < 0:
            raise ValueError(f"obstacles: expected an integer >= 0, got {self.obstacles!r}")
        if int(self.seed) < 0 or int(self.index) < 0:
            raise ValueError(f"seed/index: expected >= 0, got {self.seed}, {self.index}")
        if not (0.0 <= float(self.attack_p) <= 1.0):
            raise ValueError(f"attack_p: expected a probability in [0, 1], got {self.attack_p}")
        if not (float(self.attack_delta) >= 0.0 and math.isfinite(float(self.attack_delta))):
            raise ValueError(
                f"attack_delta: expected a finite value >= 0 m, got {self.attack_delta}"
            )

    @classmethod
    def from_args(cls, args: Any) -> CaseSpec:
        """From parsed ``cdplan view``-style options (an ``argparse.Namespace``): ``scenario``,
        ``obstacles``, ``seed``, ``case`` (the index), ``attack_p``, ``attack_delta``."""
        same_names = ("scenario", "obstacles", "seed", "attack_p", "attack_delta")
        return cls(index=args.case, **{name: getattr(args, name) for name in same_names})

    def to_json(self) -> dict[str, Any]:
        return {
            "scenario": self.scenario,
            "obstacles": int(self.obstacles),
            "seed": int(self.seed),
            "index": int(self.index),
            "split": self.split,
            "attack_p": float(self.attack_p),
            "attack_delta": float(self.attack_delta),
        }


class SimRunner:
    """Steps one policy in one env and appends a :class:`Frame` per tick to ``track``.

    ``env`` is a :class:`cdplan.sim.CrowdNavEnv`, possibly wrapped in
    :class:`cdplan.sim.PositionAttack`: the policy gets the (maybe attacked) observation, the
    frame keeps the true state (read from ``env.unwrapped``) and, on attacked ticks, the robot
    position the planner was given. ``seed`` is the ``reset`` seed (the attack stream's).
    """

    def __init__(
        self, *, env: Any, case: Any, policy: Any, name: str, seed: int | None = None
    ) -> None:
        self.env = env
        self.policy = policy
        obs, _ = env.reset(seed=seed, options={"case": case})
        policy.reset()
        self.track = Track(
            name=name,
            goal=np.asarray(env.unwrapped.goal, dtype=np.float64),
            radius=float(obs["radius"][0]),
            v_pref=float(obs["v_pref"][0]),
        )
        self._append(obs, reward=0.0)

    def _append(self, obs: Mapping[str, np.ndarray], *, reward: float) -> None:
        """Log the env's true state as a frame; keep ``obs`` for the next decision."""
        self.seen = obs
        env = self.env.unwrapped
        crowd = env.crowd
        if crowd.n:
            obst = np.concatenate([crowd.positions, crowd.velocities, crowd.radii[:, None]], 1)
        else:
            obst = np.zeros((0, 5))
        attacked = bool(getattr(self.env, "attacked", False))
        self.track.frames.append(
            Frame.create(
                t=env.time,
                robot_pos=env.robot_pos,
                robot_vel=env.robot_vel,
                obstacles=obst,
                reward=reward,
                perceived_pos=np.asarray(obs["robot_pos"], np.float64) if attacked else None,
                min_distance_so_far=env.min_distance if math.isfinite(env.min_distance) else None,
            )
        )

    def step(self) -> None:
        """Decide on the perceived observation, step the env, log the new tick."""
        if self.track.done:
            return
        velocity = self.policy(self.seen)
        obs, reward, terminated, truncated, info = self.env.step(velocity)
        self._append(obs, reward=float(reward))
        if terminated or truncated:
            self.track.outcome = str(info["outcome"])


def live_model(
    spec: CaseSpec, planners: Sequence[str], *, env_kwargs: Mapping[str, Any] | None = None
) -> ViewerModel:
    """A :class:`ViewerModel` running ``planners`` (one or two) on the case ``spec`` names."""
    from ..sim import CrowdNavEnv, PositionAttack, attack_episode_seed, make_cases, resolve_model

    if not 1 <= len(planners) <= 2:
        raise ValueError(f"planners: expected one or two (compare mode), got {list(planners)}")
    kwargs = dict(env_kwargs or {})
    (case,) = make_cases(
        spec.scenario,
        1,
        spec.obstacles,
        spec.split,
        spec.seed,
        start=spec.index,
        spawn=kwargs.get("spawn"),  # e.g. a long route's length and patches
    )
    attacked = spec.attack_p > 0 and spec.attack_delta > 0
    # cdplan eval's stream for this case (attack seed = case-set seed); compare mode: both
    # planners see the same disturbances.
    seed = attack_episode_seed(spec.seed, spec.index) if attacked else None
    runners = []
    refs = [resolve_model(name, option="planner") for name in planners]
    for ref in refs:
        env = CrowdNavEnv(spec.scenario, spec.obstacles, **kwargs)
        policy = ref.load(time_step=env.time_step)
        if attacked:
            env = PositionAttack(env, p_d=spec.attack_p, delta=spec.attack_delta)
        runners.append(SimRunner(env=env, case=case, policy=policy, name=ref.label, seed=seed))
    if len(runners) == 2 and runners[0].track.name == runners[1].track.name:
        runners[1].track.name += " #2"
    episode = Episode(
        dt=runners[0].env.unwrapped.time_step,
        tracks=[r.track for r in runners],
        case={**spec.to_json(), "planners": list(planners)},
        walls=np.array(case.walls, dtype=np.float64).reshape(-1, 4),
        pillars=np.array(case.pillars, dtype=np.float64).reshape(-1, 3),
    )
    return ViewerModel(episode, runners)
