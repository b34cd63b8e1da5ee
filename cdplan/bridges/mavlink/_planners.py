"""What ``--planner`` names: any model :func:`cdplan.sim.resolve_model` accepts (``bundled``,
the default causal planner; a bundled name; an ``.onnx`` path or run directory; the baselines
``straight`` and ``orca``), loaded as a :class:`cdplan.sim.Policy`.

The bridge drives a policy (``reset()``, ``policy(obs) -> velocity``, world frame, m/s); a
:class:`cdplan.runtime.Planner` handed to it directly is adapted by :func:`cdplan.sim.as_policy`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Union

if TYPE_CHECKING:
    from cdplan.runtime import Planner
    from cdplan.sim import Policy

#: What :class:`MavlinkBridge` accepts: a simulator policy, or a runtime planner (adapted).
PlannerLike = Union["Policy", "Planner"]


def load_planner(spec: str, *, dt: float = 0.25) -> tuple[Policy, str]:
    """Resolve ``--planner`` with :func:`cdplan.sim.resolve_model`; returns ``(policy, label)``.

    ``ValueError`` with the reason (and the choices) when it cannot be resolved. ``dt`` is the
    tick (s) the ORCA baseline plans with.
    """
    from cdplan.sim import resolve_model

    ref = resolve_model(spec, option="planner")
    return ref.load(time_step=dt), ref.label
