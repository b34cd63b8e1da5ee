"""torch decision module -> one ONNX planner graph with the versioned spec in ``metadata_props``.

The trainer's ``DecisionModule`` is the whole decision (features, obstacle ordering, lookahead,
reward, value network, argmax); this module only traces it, cleans the graph up and attaches
the :class:`cdplan.runtime.ModelSpec` JSON. Nothing of the decision is re-implemented here.
"""

from __future__ import annotations

import datetime as _dt
import os
import warnings
from collections.abc import Mapping
from typing import Any

from cdplan import __version__
from cdplan.files import atomic_write, sha256_file
from cdplan.runtime import (
    ARENA_GOAL_DISTANCE_M,
    DEFAULT_REWARD,
    METADATA_KEY,
    NEAREST_POINT,
    OUTPUT_NAMES,
    ModelSpec,
    RewardConstants,
    StateSpec,
    WallRows,
    graph_input_names,
)


def module_spec(module: Any) -> dict[str, Any]:
    """The :class:`ModelSpec` fields a decision module fixes, read off it: ``backbone``,
    ``state_name``, ``state`` (its StateSpec), ``dt`` and ``gamma``; checks its names."""
    missing = [a for a in ("backbone", "state", "spec", "dt", "gamma") if not hasattr(module, a)]
    if missing:
        raise ValueError(
            f"module: expected a cdplan decision module with attributes backbone, state, spec, "
            f"dt, gamma; {type(module).__name__} lacks {missing}"
        )
    spec = module.spec
    if not isinstance(spec, StateSpec):
        raise ValueError(f"module.spec: expected a cdplan.runtime.StateSpec, got {spec!r}")
    expected = graph_input_names(spec)
    got = tuple(getattr(module, "input_names", expected))
    if got != expected:
        raise ValueError(
            f"module.input_names: expected {list(expected)} for {spec}, got {list(got)}"
        )
    outs = tuple(getattr(module, "output_names", OUTPUT_NAMES))
    if outs != OUTPUT_NAMES:
        raise ValueError(f"module.output_names: expected {list(OUTPUT_NAMES)}, got {list(outs)}")
    return {
        "backbone": str(module.backbone),
        "state_name": str(module.state),
        "state": spec,
        "dt": float(module.dt),
        "gamma": float(module.gamma),
    }


def module_wall_rows(module: Any) -> WallRows:
    """How the module's inputs show walls (``module.wall_rows``; absent: one nearest point)."""
    walls = getattr(module, "wall_rows", NEAREST_POINT)
    if not isinstance(walls, WallRows):
        raise ValueError(f"module.wall_rows: expected a cdplan.runtime.WallRows, got {walls!r}")
    return walls


def module_reward(module: Any) -> RewardConstants:
    """The module's look-ahead reward constants (``module.reward``; absent: the defaults)."""
    reward = getattr(module, "reward", DEFAULT_REWARD)
    if not isinstance(reward, RewardConstants):
        raise ValueError(
            f"module.reward: expected a cdplan.runtime.RewardConstants, got {reward!r}"
        )
    return reward


def _optimize(model: Any) -> Any:
    """Standard-ONNX clean-up (constant folding, dead nodes); never ORT-specific fused ops, so
    the file stays portable (C++ ORT, other runtimes, onnx.reference)."""
    import onnxscript.optimizer

    try:
        return onnxscript.optimizer.optimize(model)
    except Exception as exc:  # an optimizer failure must not lose a correct export
        warnings.warn(
            f"onnxscript optimizer failed, keeping the unoptimised graph: {exc}", stacklevel=2
        )
        return model


def provenance(checkpoint: str | os.PathLike[str] | None = None) -> dict[str, Any]:
    """Versions, date and (when given) the source checkpoint's path and sha256."""
    import onnx
    import torch

    out: dict[str, Any] = {
        "cdplan_version": __version__,
        "torch_version": torch.__version__,
        "onnx_version": onnx.__version__,
        "exported_at": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
    }
    if checkpoint is not None:
        out["source_checkpoint"] = str(checkpoint)
        out["source_checkpoint_sha256"] = sha256_file(checkpoint)
    return out


def set_spec_metadata(model: Any, spec: ModelSpec) -> None:
    """Replace the :data:`METADATA_KEY` entry of an ``onnx.ModelProto`` with ``spec``."""
    keep = [p for p in model.metadata_props if p.key != METADATA_KEY]
    del model.metadata_props[:]
    model.metadata_props.extend(keep)
    entry = model.metadata_props.add()
    entry.key = METADATA_KEY
    entry.value = spec.to_json()


def _pair(value: Any) -> tuple[float, float] | None:
    return None if value is None else (float(value[0]), float(value[1]))


def export_onnx(
    module: Any,
    path: str | os.PathLike[str],
    *,
    metadata: Mapping[str, Any] | None = None,
    opset: int = 17,
    fixed_obstacles: int | None = None,
    optimize: bool = True,
) -> ModelSpec:
    """Export ``module`` (the trainer's ``DecisionModule``) to ``path`` as one ONNX graph.

    The graph has a dynamic batch axis and dynamic obstacle counts (N = 0 legal), or, with
    ``fixed_obstacles=K``, exactly K obstacle rows per input (pad with mask 0; for accelerators
    that need static shapes; the batch axis stays dynamic). ``metadata`` may hold ``training``
    (scenario, config), ``provenance`` (merged over :func:`provenance`), ``checkpoint`` (path of
    the source checkpoint: its sha256 is recorded), ``radius`` and ``v_pref`` defaults, the
    trained ranges (``goal_range_m``, ``v_pref_range``, ``radius_range``) and
    ``obstacle_range_m`` (m; default None: no obstacle range, the planner gives the graph every
    obstacle; ``export_run`` measures it, :func:`exporters.training_obstacle_range`).
    ``onnx.checker`` runs on the result; the file is written atomically. Returns the spec
    written into ``metadata_props[`` :data:`~cdplan.runtime.METADATA_KEY` ``]``.
    """
    import onnx

    if opset < 17:
        raise ValueError(f"opset: expected >= 17, got {opset}")
    if fixed_obstacles is not None and (
        isinstance(fixed_obstacles, bool)
        or not isinstance(fixed_obstacles, int)
        or fixed_obstacles < 1
    ):
        raise ValueError(
            f"fixed_obstacles: expected None or an integer >= 1, got {fixed_obstacles!r}"
        )
    meta = dict(metadata or {})
    known = {
        "training",
        "provenance",
        "checkpoint",
        "radius",
        "v_pref",
        "goal_range_m",
        "obstacle_range_m",
        "v_pref_range",
        "radius_range",
    }
    unknown = sorted(set(meta) - known)
    if unknown:
        raise ValueError(
            f"metadata: unknown keys {unknown}; expected training, provenance, checkpoint, "
            f"radius, v_pref, goal_range_m, obstacle_range_m, v_pref_range, radius_range"
        )
    walls = module_wall_rows(module)
    goal_range = float(meta.get("goal_range_m", ARENA_GOAL_DISTANCE_M))
    obstacle_range = meta.get("obstacle_range_m")
    prov = provenance(meta.get("checkpoint"))
    prov.update(meta.get("provenance") or {})
    spec = ModelSpec(
        **module_spec(module),
        radius=float(meta.get("radius", getattr(module, "radius", 0.3))),
        v_pref=float(meta.get("v_pref", getattr(module, "v_pref", 1.0))),
        fixed_obstacles=fixed_obstacles,
        training=dict(meta.get("training") or {}),
        provenance=prov,
        reward=module_reward(module),
        goal_range_m=goal_range,
        obstacle_range_m=None if obstacle_range is None else float(obstacle_range),
        v_pref_range=_pair(meta.get("v_pref_range")),
        radius_range=_pair(meta.get("radius_range")),
        wall_radius=walls.radius,
        wall_points=walls.points,
        wall_spacing=walls.spacing,
    )
    from cdplan.train.tracing import trace_module

    graph = trace_module(module, opset=opset, fixed_obstacles=fixed_obstacles)
    model = onnx.load_from_string(graph)
    traced = tuple(i.name for i in model.graph.input)
    if traced != spec.input_names:
        unused = [n for n in spec.input_names if n not in traced]
        raise ValueError(
            f"module: the traced graph has inputs {list(traced)}, but state "
            f"{spec.state_name!r} needs {list(spec.input_names)}; the module ignores {unused}"
        )
    if optimize:
        model = _optimize(model)
    model.producer_name = "cdplan.exporters"
    model.producer_version = __version__
    model.doc_string = (
        f"cdplan planner graph: {spec.backbone} / state {spec.state_name}; inputs "
        f"{list(spec.input_names)}; outputs q [B,81], action [B], velocity [B,2] (world frame, m/s)"
    )
    set_spec_metadata(model, spec)
    onnx.checker.check_model(model, full_check=True)
    atomic_write(path, model.SerializeToString())
    return spec
