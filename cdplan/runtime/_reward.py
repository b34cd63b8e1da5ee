"""The reward constants and the discount: one definition for the simulator, the trainer and the
decision graph's look-ahead (CrowdNav's ``compute_reward``, docs/simulator.md).

R(S_t, a) on the step's end point, with d the smallest surface distance to an obstacle:
``d < 0`` -> :attr:`RewardConstants.collision_penalty`; else the robot within its radius of the
goal -> :attr:`~RewardConstants.success_reward`; else ``d < discomfort_dist`` ->
``(d - discomfort_dist) * discomfort_factor * dt``; else 0. Future rewards are discounted per
second of travel at the preferred speed: one tick of ``dt`` seconds weighs :func:`discount`
``= gamma ** (dt * v_pref)``.

Optional progress term (not in the paper; 0 = off, the default): potential-based shaping
``F = discount * Phi(s') - Phi(s)`` with ``Phi = -progress_kappa * d_goal`` (m, the robot's
distance to its goal), added to R both in the trainer's TD targets and in the decision
module's look-ahead, so a model trained with it is scored with it (docs/training.md,
"Experiments towards the fast preset").
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from typing import Any, Protocol, TypeVar


class _Scalar(Protocol):
    """What :func:`discount` needs of its operands: floats, numpy arrays, torch tensors."""

    def __mul__(self, other: Any, /) -> Any: ...

    def __rpow__(self, other: float, /) -> Any: ...


T = TypeVar("T", bound=_Scalar)


@dataclass(frozen=True, kw_only=True)
class RewardConstants:
    """``success_reward`` (1), ``collision_penalty`` (-0.25), ``discomfort_dist`` (m, 0.2, >= 0),
    ``discomfort_factor`` (0.5 per m and s) and ``progress_kappa`` (per m, 0 = no progress
    term, >= 0); see the module docstring for how R uses them.

    :meth:`to_dict` leaves ``progress_kappa`` out when it is 0 and :meth:`from_dict` reads its
    absence as 0, so a model without the term has the same spec as before the field existed
    (format-2 files written then load unchanged)."""

    success_reward: float = 1.0
    collision_penalty: float = -0.25
    discomfort_dist: float = 0.2
    discomfort_factor: float = 0.5
    progress_kappa: float = 0.0

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                raise ValueError(f"reward: field {f.name!r} expected a finite number, got {v!r}")
            object.__setattr__(self, f.name, float(v))
        for name in ("discomfort_dist", "progress_kappa"):
            if getattr(self, name) < 0:
                raise ValueError(
                    f"reward: field {name!r} expected a value >= 0, got {getattr(self, name)}"
                )

    def to_dict(self) -> dict[str, float]:
        d = asdict(self)
        if d["progress_kappa"] == 0.0:
            del d["progress_kappa"]  # the paper's reward: the spec it had before the field
        return d

    def progress(self, d_goal: T, d_goal_next: T, discount: T) -> T:
        """The progress term ``F = discount * Phi(s') - Phi(s)``, ``Phi = -progress_kappa * d``.

        ``d_goal`` / ``d_goal_next``: the robot's distance to its goal (m) before and after the
        step; ``discount``: :func:`discount` of the step. Floats, numpy arrays or torch tensors
        (broadcast); the trainer's TD rewards and the look-ahead both call this.
        """
        return self.progress_kappa * (d_goal - discount * d_goal_next)

    @classmethod
    def from_dict(cls, d: Any) -> RewardConstants:
        """From :meth:`to_dict`'s mapping; ``ValueError`` naming a missing or unknown field."""
        if not isinstance(d, dict):
            raise ValueError(f"reward: expected a JSON object, got {type(d).__name__}")
        names = {f.name for f in fields(cls)}
        required = names - set(_OPTIONAL)
        missing, unknown = sorted(required - set(d)), sorted(set(d) - names)
        if missing or unknown:
            raise ValueError(
                f"reward: expected fields {sorted(required)}, missing {missing}, unknown {unknown}"
            )
        return cls(**d)


#: Fields that a spec may leave out (read as their defaults): added after format 2 was fixed.
_OPTIONAL = ("progress_kappa",)

#: The constants of the paper / CrowdNav, used wherever none are given.
DEFAULT_REWARD = RewardConstants()


def discount(gamma: float, dt: T, v_pref: T) -> T:
    """``gamma ** (dt * v_pref)``: the weight of the value one tick (``dt`` s) ahead.

    ``gamma`` is the discount per second of travel at ``v_pref`` (m/s); ``dt`` and ``v_pref``
    may be floats, numpy arrays or torch tensors (the result has their type and broadcast
    shape; in an exported graph it is one ``Pow``).
    """
    return gamma ** (dt * v_pref)
