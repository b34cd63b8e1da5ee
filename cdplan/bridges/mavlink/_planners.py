"""What ``--planner`` names: the bundled causal planner, an .onnx file, or a baseline.

The bridge needs only ``reset()`` and ``step(obs) -> object with .velocity`` (world frame, m/s),
which :class:`cdplan.runtime.Planner` provides. The baselines are the simulator's own policies
(``cdplan.sim.policies``): ``straight`` (straight to the goal at ``v_pref``, ignores obstacles) and
``orca`` (CrowdNav's ORCA robot policy), adapted to that interface by :class:`PolicyPlanner`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np

BASELINES = ("straight", "orca")


class PlannerLike(Protocol):
    def reset(self) -> None: ...

    def step(self, obs: Any) -> Any: ...


@dataclass(frozen=True, slots=True)
class VelocityCommand:
    """A baseline's command: world-frame velocity (m/s), no action index."""

    velocity: np.ndarray
    action: int | None = None


class PolicyPlanner:
    """Wraps a simulator policy (``policy(obs) -> velocity``) as ``reset()`` / ``step(obs)``."""

    def __init__(self, policy: Any, *, name: str) -> None:
        self.policy = policy
        self.name = name

    def reset(self) -> None:
        self.policy.reset()

    def step(self, obs: Any) -> VelocityCommand:
        return VelocityCommand(np.asarray(self.policy(obs), dtype=np.float64).reshape(2))


def load_planner(spec: str, *, dt: float = 0.25) -> tuple[PlannerLike, str]:
    """Resolve ``--planner``: ``bundled`` (the default causal planner), a bundled model name
    (``cd-lstm-rl``, ``lstm-rl``), a path to an ``.onnx`` file, ``straight`` or ``orca``.

    Returns ``(planner, label)``; ``ValueError`` with the reason when it cannot be loaded.
    ``dt`` is the tick (s) the ORCA baseline plans with.
    """
    if not isinstance(spec, str) or not spec:
        raise ValueError(
            "planner: expected bundled, a model name, an .onnx path, straight or orca, "
            f"got {spec!r}"
        )
    if spec in BASELINES:
        from cdplan.sim.policies import make_policy

        return PolicyPlanner(make_policy(spec, time_step=dt), name=spec), spec
    from cdplan.runtime import Planner

    model = None if spec == "bundled" else spec
    try:
        planner = Planner.load(model)
    except FileNotFoundError as exc:
        raise ValueError(f"planner: {exc}") from None
    if model is None:
        return planner, "bundled"
    return planner, Path(spec).name if spec.endswith(".onnx") else spec
