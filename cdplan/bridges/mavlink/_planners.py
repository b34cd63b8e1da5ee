"""What ``--planner`` names: any model :func:`cdplan.sim.resolve_model` accepts (``bundled``,
the default causal planner; a bundled name; an ``.onnx`` path or run directory; the baselines
``straight`` and ``orca``), loaded as a :class:`cdplan.sim.Policy`.

The bridge drives a policy (``reset()``, ``policy(obs) -> velocity``, world frame, m/s); a
:class:`cdplan.runtime.Planner` handed to it directly is adapted by :func:`cdplan.sim.as_policy`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Union

import numpy as np

if TYPE_CHECKING:
    from cdplan.runtime import Observation, Planner
    from cdplan.sim import Policy

#: What :class:`MavlinkBridge` accepts: a simulator policy, or a runtime planner (adapted).
PlannerLike = Union["Policy", "Planner"]


def load_planner(spec: str, *, dt: float = 0.25) -> tuple[Policy, str]:
    """Resolve ``--planner`` with :func:`cdplan.sim.resolve_model`; returns ``(policy, label)``.

    ``ValueError`` with the reason (and the choices) when it cannot be resolved, or when a
    model's tick differs from ``dt`` (:func:`check_planner_dt`). ``dt`` is the tick (s) the
    ORCA baseline plans with.
    """
    from cdplan.sim import resolve_model

    ref = resolve_model(spec, option="planner")
    policy = ref.load(time_step=dt)
    check_planner_dt(policy, dt)
    return policy, ref.label


def model_spec_of(planner: Any) -> Any:
    """The model spec behind a planner or a policy adapting one (``PlannerPolicy``); or None."""
    inner = getattr(planner, "planner", planner)
    return getattr(inner, "spec", None)


def check_planner_dt(planner: Any, dt: float) -> None:
    """``ValueError`` unless a model planner's ``spec.dt`` equals the tick ``dt`` (s).

    A model's velocities and its history are learned at its own tick, so flying it at another
    one is a different, untested controller. Planners without a ``spec`` (the baselines orca and
    straight) plan at any tick.
    """
    model_dt = getattr(model_spec_of(planner), "dt", None)
    if model_dt is not None and abs(float(model_dt) - float(dt)) > 1e-9:
        raise ValueError(
            f"dt (--dt): expected the model's dt {float(model_dt):g} s (planner.spec.dt, the "
            f"tick it was trained at), got {float(dt):g} s; only the baselines orca and straight "
            "plan at another tick"
        )


def plan_velocity(policy: Policy, obs: Observation) -> np.ndarray:
    """One policy call on ``obs``: the (2,) world-frame velocity (m/s). Raises whatever the
    policy raises, ``ValueError`` when its velocity is not a 2-vector."""
    v = np.asarray(policy(obs), dtype=np.float64)
    if v.shape != (2,):
        raise ValueError(f"planner: expected a (2,) velocity, got shape {v.shape}")
    return v
