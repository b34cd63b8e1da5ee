"""The paper's position-disturbance attack (eq. 9, section 6.3), on what the planner sees only.

With probability ``p_d`` per tick, the robot position in the observation is replaced by a
uniform sample in ``[p - delta, p + delta]`` per axis. The env's true state and physics are
untouched: only the observation handed to the policy changes (every observation, the one from
``reset`` included).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

#: Stream id mixed into the attack's seed so it never shares a stream with the env's.
_ATTACK_STREAM = 0xA77AC


def attack_episode_seed(attack_seed: int, index: int) -> int:
    """The ``reset(seed=...)`` of case ``index``'s episode under an attack: the first word of
    ``SeedSequence([attack_seed, index])``.

    The one rule every runner uses (``run_episodes``, ``cdplan eval``, the viewer), so an
    attacked episode depends only on ``(attack_seed, index)``: not on chunking, worker count or
    which tool shows it. ``index`` is the case index within its stream (``make_cases``' ``start``
    plus the position); ``cdplan sim`` / ``cdplan eval`` use the case-set seed as
    ``attack_seed`` unless told otherwise.
    """
    for name, value in (("attack_seed", attack_seed), ("index", index)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
            raise ValueError(f"{name}: expected an integer >= 0, got {value!r}")
    return int(np.random.SeedSequence([int(attack_seed), int(index)]).generate_state(1)[0])


@dataclass(frozen=True)
class Attack:
    """Attack strength: ``p_d`` in [0, 1] (probability per tick), ``delta`` >= 0 (m)."""

    p_d: float
    delta: float

    def __post_init__(self) -> None:
        if not 0.0 <= float(self.p_d) <= 1.0:
            raise ValueError(f"p_d: expected a probability in [0, 1], got {self.p_d}")
        if not np.isfinite(self.delta) or float(self.delta) < 0.0:
            raise ValueError(f"delta: expected a finite value >= 0, got {self.delta}")

    def disturb(self, robot_pos: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, bool]:
        """``(seen position, attacked?)`` for one tick; ``robot_pos`` is not modified."""
        pos = np.array(robot_pos, copy=True)
        if self.p_d > 0.0 and rng.random() < self.p_d:
            pos += rng.uniform(-self.delta, self.delta, size=2).astype(pos.dtype)
            return pos, True
        return pos, False


class PositionAttack(gym.ObservationWrapper):
    """Wrap a :class:`~cdplan.sim.env.CrowdNavEnv` so the policy sees attacked robot positions.

    Its generator is seeded from ``reset(seed=...)`` (``SeedSequence([seed, stream])``) or, when
    reset without a seed, keeps drawing from the generator it has. ``attacked`` tells whether the
    last observation was disturbed; ``n_ticks`` / ``n_attacked`` count them over the episode.
    """

    def __init__(
        self,
        env: gym.Env,
        attack: Attack | None = None,
        *,
        p_d: float | None = None,
        delta: float | None = None,
        seed: int | None = None,
    ) -> None:
        super().__init__(env)
        if attack is None:
            if p_d is None or delta is None:
                raise ValueError("attack: pass an Attack or both p_d and delta")
            attack = Attack(float(p_d), float(delta))
        self.attack = attack
        self._rng = np.random.default_rng(
            None if seed is None else np.random.SeedSequence([int(seed), _ATTACK_STREAM])
        )
        self.attacked = False
        self.n_ticks = 0
        self.n_attacked = 0

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """Reset the env and the episode counters; a ``seed`` also reseeds the attack stream."""
        if seed is not None:
            self._rng = np.random.default_rng(np.random.SeedSequence([int(seed), _ATTACK_STREAM]))
        self.n_ticks = 0
        self.n_attacked = 0
        return super().reset(seed=seed, options=options)

    def observation(self, observation: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """``observation`` with ``robot_pos`` replaced by a disturbed copy with probability ``p_d``.

        Sets :attr:`attacked` and counts the tick; the input mapping is never modified.
        """
        seen, self.attacked = self.attack.disturb(observation["robot_pos"], self._rng)
        self.n_ticks += 1
        self.n_attacked += int(self.attacked)
        if not self.attacked:
            return observation
        out = dict(observation)
        out["robot_pos"] = seen
        return out
