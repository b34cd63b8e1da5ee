"""The reward constants and the discount: one definition for the simulator, the trainer and the
decision graph's look-ahead (CrowdNav's ``compute_reward``, docs/simulator.md).

R(S_t, a) on the step's end point, with d the smallest surface distance to an obstacle:
``d < 0`` -> :attr:`RewardConstants.collision_penalty`; else the robot within its radius of the
goal -> :attr:`~RewardConstants.success_reward`; else ``d < discomfort_dist`` ->
``(d - discomfort_dist) * discomfort_factor * dt``; else 0. Future rewards are discounted per
second of travel at the preferred speed: one tick of ``dt`` seconds weighs :func:`discount`
``= gamma ** (dt * v_pref)``.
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
    """``success_reward`` (1), ``collision_penalty`` (-0.25), ``discomfort_dist`` (m, 0.2, >= 0)
    and ``discomfort_factor`` (0.5 per m and s); see the module docstring for how R uses them."""

    success_reward: float = 1.0
    collision_penalty: float = -0.25
    discomfort_dist: float = 0.2
    discomfort_factor: float = 0.5

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                raise ValueError(f"reward: field {f.name!r} expected a finite number, got {v!r}")
            object.__setattr__(self, f.name, float(v))
        if self.discomfort_dist < 0:
            raise ValueError(
                f"reward: field 'discomfort_dist' expected a value >= 0, got {self.discomfort_dist}"
            )

    def to_dict(self) -> dict[str, float]:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: Any) -> RewardConstants:
        """From :meth:`to_dict`'s mapping; ``ValueError`` naming a missing or unknown field."""
        if not isinstance(d, dict):
            raise ValueError(f"reward: expected a JSON object, got {type(d).__name__}")
        names = {f.name for f in fields(cls)}
        missing, unknown = sorted(names - set(d)), sorted(set(d) - names)
        if missing or unknown:
            raise ValueError(
                f"reward: expected fields {sorted(names)}, missing {missing}, unknown {unknown}"
            )
        return cls(**d)


#: The constants of the paper / CrowdNav, used wherever none are given.
DEFAULT_REWARD = RewardConstants()


def discount(gamma: float, dt: T, v_pref: T) -> T:
    """``gamma ** (dt * v_pref)``: the weight of the value one tick (``dt`` s) ahead.

    ``gamma`` is the discount per second of travel at ``v_pref`` (m/s); ``dt`` and ``v_pref``
    may be floats, numpy arrays or torch tensors (the result has their type and broadcast
    shape; in an exported graph it is one ``Pow``).
    """
    return gamma ** (dt * v_pref)
