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
    ``dt`` is the bridge's tick (s): the ORCA baseline plans with it, a model must have been
    trained at it (:func:`check_planner_dt`).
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
    check_planner_dt(planner, dt)
    if model is None:
        return planner, "bundled"
    return planner, Path(spec).name if spec.endswith(".onnx") else spec


def check_planner_dt(planner: PlannerLike, dt: float) -> None:
    """``ValueError`` unless a model planner's ``spec.dt`` equals the tick ``dt`` (s).

    A model's velocities and its history are learned at its own tick, so flying it at another
    one is a different, untested controller. Planners without a ``spec`` (the baselines orca and
    straight) plan at any tick.
    """
    model_dt = getattr(getattr(planner, "spec", None), "dt", None)
    if model_dt is not None and abs(float(model_dt) - float(dt)) > 1e-9:
        raise ValueError(
            f"dt (--dt): expected the model's dt {float(model_dt):g} s (planner.spec.dt, the "
            f"tick it was trained at), got {float(dt):g} s; only the baselines orca and straight "
            "plan at another tick"
        )


def plan_velocity(
    planner: PlannerLike,
    *,
    pos_world: np.ndarray,
    vel_world: np.ndarray,
    goal_world: np.ndarray,
    v_pref: float,
    radius: float,
    obstacles_world: np.ndarray,
) -> np.ndarray:
    """One planner call: the (2,) world-frame velocity (m/s). Raises whatever the planner raises,
    ``ValueError`` when its velocity is not a 2-vector."""
    from cdplan.runtime import Observation

    obs = Observation.create(
        robot_pos=pos_world,
        robot_vel=vel_world,
        goal=goal_world,
        v_pref=v_pref,
        radius=radius,
        obstacles=obstacles_world,
    )
    return np.asarray(planner.step(obs).velocity, dtype=np.float64).reshape(2)
