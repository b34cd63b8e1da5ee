"""The safety layer: a contact check over a short horizon on top of a planner graph's q values.

A planner's one-step look-ahead (``cdplan.train.decision``) only sees a collision that happens
within the next tick (0.25 s); what comes after is left to the value network, which misjudges it
where training had few such states (a pedestrian walking at the robot in a corridor, blind to
it: docs/benchmark.md). The layer adds the rule a deployed robot would use anyway: among the 81
candidate velocities, take the best-q one that keeps clear of every obstacle row for
``horizon_s`` seconds, everything moving at constant velocity; if none does, the one whose first
contact comes last (ties: the best q). q stays the network's values; only ``action`` and
``velocity`` change.

**Goal-progress tie-break** (``q_tolerance`` eps > 0, spec format 7): among the clear candidates
whose q is within eps of the best clear q, the layer takes the one with the largest velocity
component toward the goal (``v_a . (g - p) / |g - p|``; ties: the lower index). The value
network does not resolve such small differences: in open space the full-speed candidate toward
the goal lies 0.001-0.007 below the argmax, which then crawls at 0.3-0.5 m/s for the first
seconds; one tick of delay costs ``V (1 - gamma^(dt v_pref))``, about 0.013 at V = 0.5
(docs/design-decisions.md, "Goal-progress tie-break").

The tolerance ``eps`` is in units of q (``q_tolerance``, format 7), in **ticks of delay**
(``q_tolerance_ticks`` K, format 8: ``K max(q*_b, 0) (1 - gamma^(dt v_pref_b))``, with ``q*_b``
the best clear q of robot row b and ``dt``, ``gamma`` the spec's), or the larger of the two
when both are given. A fixed eps in q units merges more ticks' worth of candidates the farther
the goal is, because q shrinks with the distance (``gamma^(d / v_pref)``): at V = 0.12 (20 m)
eps = 0.01 is about three ticks, so the layer drives greedily goal-ward among clear candidates;
K ticks means the same everywhere.

**Rule** (per robot row b, candidate velocity ``v_a = unit_action_a * v_pref``, obstacle row j
with position ``p_j``, velocity ``u_j`` and radius ``r_j``, robot at ``p`` with radius ``r``):
the gap ``d(t) = |p_j + u_j t - p - v_a t| - (r + r_j)``; the pair is *in contact within the
horizon* when ``d(t) <= 0`` for some ``t`` in ``[0, horizon_s]`` while the two approach (a pair
already overlapping and moving apart is not). Padding rows (mask 0) never count. Wall rows and
pillars are obstacle rows with zero velocity (``cdplan.runtime.pack_inputs``), so the layer
sees walls exactly as the graph does: as ``static_geometry.wall_points`` points per wall.

The layer is a torch module (:class:`SafetyLayer`, the rule's one implementation) traced into a
small ONNX graph and spliced onto a planner graph (:func:`add_safety_layer`): inputs ``robot``,
``obstacles``, ``obstacle_mask`` and the planner's ``q``; outputs ``action`` and ``velocity``,
which replace the planner's. The spec records ``safety.horizon_s`` (format 6), and its
provenance the source file's sha256 (``provenance.safety_layer.source_sha256``). It works on any
planner file, so already-exported planners (the bundled ones) get it without their checkpoints
(``cdplan export MODEL.onnx --safety-horizon S``).
"""

from __future__ import annotations

import dataclasses
import hashlib
import io
import math
import os
import warnings
from typing import Any

from cdplan import __version__
from cdplan.files import atomic_write, sha256_file
from cdplan.runtime import (
    METADATA_KEY,
    OBSTACLE_POS,
    OBSTACLE_RADIUS,
    OBSTACLE_VEL,
    ROBOT_GOAL,
    ROBOT_POS,
    ROBOT_RADIUS,
    ROBOT_V_PREF,
    ModelSpec,
    unit_action_set,
)

from ._onnx import set_spec_metadata

#: Name prefix of the spliced layer's nodes, initializers and intermediate tensors.
PREFIX = "safety/"


def _torch_layer() -> Any:
    import torch
    from torch import nn

    class SafetyLayer(nn.Module):
        """``(robot [B, 8], obstacles [B, N, 5], obstacle_mask [B, N], q [B, 81])`` ->
        ``(action [B] int64, velocity [B, 2] float32)``; the rule of the module docstring."""

        unit_actions: torch.Tensor

        def __init__(self, horizon_s: float, q_tol: float, ticks: float, log_gamma_dt: float):
            super().__init__()
            self.horizon_s = float(horizon_s)
            self.q_tolerance = float(q_tol)
            self.q_tolerance_ticks = float(ticks)
            # dt ln(gamma): one tick's delay at v_pref costs 1 - exp(dt v_pref ln gamma)
            self.log_gamma_dt = log_gamma_dt
            self.register_buffer(
                "unit_actions", torch.as_tensor(unit_action_set(), dtype=torch.float32)
            )

        def forward(
            self,
            robot: torch.Tensor,
            obstacles: torch.Tensor,
            obstacle_mask: torch.Tensor,
            q: torch.Tensor,
        ) -> tuple[torch.Tensor, torch.Tensor]:
            v_pref = robot[:, ROBOT_V_PREF : ROBOT_V_PREF + 1]  # [B, 1]
            vel = self.unit_actions.unsqueeze(0) * v_pref.unsqueeze(-1)  # [B, A, 2]
            # one padding row so that N = 0 reduces over a non-empty axis
            obstacles = torch.cat([obstacles, torch.zeros_like(obstacles[:, :1])], dim=1)
            real = torch.cat([obstacle_mask, torch.zeros_like(obstacle_mask[:, :1])], dim=1) > 0
            d = (obstacles[:, :, OBSTACLE_POS] - robot[:, None, ROBOT_POS]).unsqueeze(1)
            w = obstacles[:, None, :, OBSTACLE_VEL] - vel.unsqueeze(2)  # [B, A, N, 2]
            reach = obstacles[:, :, OBSTACLE_RADIUS] + robot[:, ROBOT_RADIUS : ROBOT_RADIUS + 1]
            a = (w * w).sum(-1)  # [B, A, N]
            b = (d * w).sum(-1)  # half the linear coefficient; < 0 while approaching
            c = (d * d).sum(-1) - (reach * reach).unsqueeze(1)  # [B, 1, N]
            disc = b * b - a * c
            moving = a > 1e-9
            t_hit = (-b - torch.sqrt(torch.clamp(disc, min=0.0))) / torch.where(
                moving, a, torch.ones_like(a)
            )
            approaching = b < 0
            overlap = (c <= 0) & approaching
            ahead = (c > 0) & moving & approaching & (disc >= 0) & (t_hit <= self.horizon_s)
            contact = (overlap | ahead) & real.unsqueeze(1)
            first = torch.where(
                contact,
                torch.where(overlap, torch.zeros_like(t_hit), t_hit),
                torch.full_like(t_hit, math.inf),
            ).amin(-1)  # [B, A]: first contact time (s), inf when clear
            safe = torch.isinf(first)
            q_safe = torch.where(safe, q, torch.full_like(q, -1e9))
            if self.q_tolerance > 0 or self.q_tolerance_ticks > 0:  # Python: 0 = the old graph
                to_goal = robot[:, ROBOT_GOAL] - robot[:, ROBOT_POS]  # [B, 2]
                norm = torch.clamp(torch.linalg.vector_norm(to_goal, dim=1, keepdim=True), 1e-6)
                progress = (self.unit_actions.unsqueeze(0) * (to_goal / norm).unsqueeze(1)).sum(-1)
                best_q = q_safe.amax(dim=1, keepdim=True)  # [B, 1]
                eps: torch.Tensor | float = self.q_tolerance  # q units only: the format-7 graph
                if self.q_tolerance_ticks > 0:
                    tick = 1.0 - torch.exp(self.log_gamma_dt * v_pref)  # [B, 1]
                    ticks = self.q_tolerance_ticks * torch.clamp(best_q, min=0.0) * tick
                    eps = torch.clamp(ticks, min=self.q_tolerance)
                near = safe & (q_safe >= best_q - eps)
                best_safe = torch.argmax(
                    torch.where(near, progress, torch.full_like(progress, -1e9)), dim=1
                )
            else:
                best_safe = torch.argmax(q_safe, dim=1)
            # none clear: the latest first contact, ties broken by q (q is ~1e0, times 1e-3)
            latest = torch.argmax(torch.clamp(first, max=self.horizon_s) + 1e-3 * q, dim=1)
            action = torch.where(safe.any(dim=1), best_safe, latest)
            velocity = self.unit_actions[action] * v_pref
            return action, velocity

    return SafetyLayer


def safety_layer(
    horizon_s: float,
    q_tolerance: float = 0.0,
    *,
    q_tolerance_ticks: float = 0.0,
    dt: float | None = None,
    gamma: float | None = None,
) -> Any:
    """The torch :class:`SafetyLayer` for ``horizon_s`` (s, finite, > 0) and the tie-break's
    tolerances (finite, >= 0; 0 = none): ``q_tolerance`` in units of q, ``q_tolerance_ticks``
    in ticks of delay, which needs the planner's tick ``dt`` (s) and discount ``gamma``."""
    check_horizon(horizon_s)
    _, ticks = check_q_tolerances(q_tolerance, q_tolerance_ticks)
    log_gamma_dt = 0.0  # only read with ticks
    if ticks > 0:
        if dt is None or gamma is None:
            raise ValueError("q tolerance in ticks: needs the planner's dt and gamma")
        log_gamma_dt = float(dt) * math.log(float(gamma))
    return _torch_layer()(horizon_s, q_tolerance, q_tolerance_ticks, log_gamma_dt)


def check_horizon(horizon_s: float) -> float:
    """``horizon_s`` as a float; ``ValueError`` unless it is finite and > 0."""
    h = float(horizon_s)
    if not (math.isfinite(h) and h > 0):
        raise ValueError(
            f"safety horizon: expected a finite number of seconds > 0, got {horizon_s}"
        )
    return h


def describe_safety_layer(
    horizon_s: float, q_tolerance: float = 0.0, q_tolerance_ticks: float = 0.0
) -> str:
    """The layer in words, as reports and the graph's doc string give it."""
    parts = [f"{q_tolerance:g} of q"] if q_tolerance > 0 else []
    parts += [f"{q_tolerance_ticks:g} ticks of delay"] if q_tolerance_ticks > 0 else []
    within = parts[0] if len(parts) == 1 else f"the larger of {' and '.join(parts)}"
    tie = f", goal-progress tie-break within {within}" if parts else ""
    return f"horizon {horizon_s:g} s{tie}"


def check_q_tolerances(q_tolerance: float, q_tolerance_ticks: float) -> tuple[float, float]:
    """The tie-break's two tolerances (in q, in ticks of delay) as floats; ``ValueError``
    naming the one that is not a finite number >= 0."""
    out = []
    for name, value in (("q tolerance", q_tolerance), ("q tolerance in ticks", q_tolerance_ticks)):
        tol = float(value)
        if not (math.isfinite(tol) and tol >= 0):
            raise ValueError(f"{name}: expected a finite number >= 0, got {value}")
        out.append(tol)
    return out[0], out[1]


def _layer_graph(horizon_s: float, opset: int, q_tolerance: float = 0.0, **tie: Any) -> Any:
    """The layer alone as an ``onnx.ModelProto`` (dynamic batch and obstacle count); ``tie``:
    :func:`safety_layer`'s keyword arguments (the tolerance in ticks, the planner's dt, gamma)."""
    import onnx
    import torch

    layer = safety_layer(horizon_s, q_tolerance, **tie).eval()
    args = (torch.zeros(2, 8), torch.zeros(2, 3, 5), torch.ones(2, 3), torch.zeros(2, 81))
    names = ["robot", "obstacles", "obstacle_mask", "q"]
    buf = io.BytesIO()
    with torch.no_grad(), warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the legacy exporter's deprecation notice
        torch.onnx.export(
            layer,
            args,
            buf,  # pyright: ignore[reportArgumentType]
            input_names=names,
            output_names=["action", "velocity"],
            dynamic_axes={
                "robot": {0: "batch"},
                "obstacles": {0: "batch", 1: "n_obstacles"},
                "obstacle_mask": {0: "batch", 1: "n_obstacles"},
                "q": {0: "batch"},
                "action": {0: "batch"},
                "velocity": {0: "batch"},
            },
            opset_version=opset,
            do_constant_folding=True,
            dynamo=False,
        )
    return onnx.load_from_string(buf.getvalue())


def _opset(model: Any) -> int:
    return next(int(o.version) for o in model.opset_import if o.domain in ("", "ai.onnx"))


def add_safety_layer(
    model: Any,
    horizon_s: float,
    *,
    q_tolerance: float = 0.0,
    q_tolerance_ticks: float = 0.0,
    source_sha256: str | None = None,
) -> Any:
    """A copy of the planner ``model`` (``onnx.ModelProto`` with a cdplan spec) whose ``action``
    and ``velocity`` come from the safety layer with ``horizon_s`` (s) and the goal-progress
    tie-break's tolerances (0: none): ``q_tolerance`` in q, ``q_tolerance_ticks`` in ticks of
    delay (module docstring); spec ``safety.horizon_s`` (and the tolerances given).
    ``ValueError`` if the model has a safety layer already or is not a float planner graph
    (quantized files are refused: add the layer, then quantize)."""
    import onnx

    horizon = check_horizon(horizon_s)
    tolerance, ticks = check_q_tolerances(q_tolerance, q_tolerance_ticks)
    meta = {p.key: p.value for p in model.metadata_props}
    if METADATA_KEY not in meta:
        raise ValueError(f"model: no {METADATA_KEY!r} metadata; not a cdplan planner graph")
    spec = ModelSpec.from_json(meta[METADATA_KEY])
    if spec.safety_horizon_s is not None:
        raise ValueError(
            f"model: already has a safety layer (horizon {spec.safety_horizon_s} s); "
            "add it to the file without one"
        )
    if spec.quantization is not None:
        raise ValueError(
            f"model: quantized ({spec.quantization}); add the safety layer to the float graph, "
            "then quantize"
        )
    out = onnx.ModelProto()
    out.CopyFrom(model)
    g = out.graph
    outputs = {o.name for o in g.output}
    if not {"q", "action", "velocity"} <= outputs:
        raise ValueError(f"model: expected outputs q, action, velocity, got {sorted(outputs)}")
    layer = onnx.compose.add_prefix(
        _layer_graph(
            horizon, _opset(model), tolerance, q_tolerance_ticks=ticks, dt=spec.dt, gamma=spec.gamma
        ),
        PREFIX,
        rename_nodes=True,
        rename_edges=True,
        rename_inputs=False,
        rename_outputs=False,
        rename_initializers=True,
        rename_value_infos=True,
        rename_functions=False,
    )
    # the planner's own action / velocity become unused tensors; drop the nodes that only fed them
    for node in g.node:
        node.output[:] = [
            f"{PREFIX}unused_{n}" if n in ("action", "velocity") else n for n in node.output
        ]
    kept = [o for o in g.output if o.name == "q"]
    del g.output[:]
    g.output.extend(kept)
    _prune(g)
    g.node.extend(layer.graph.node)
    g.initializer.extend(layer.graph.initializer)
    g.output.extend(o for o in layer.graph.output)
    source_sha = source_sha256 or hashlib.sha256(model.SerializeToString()).hexdigest()
    spec = dataclasses.replace(
        spec.with_safety(horizon, tolerance, ticks),
        provenance={
            **spec.provenance,
            "safety_layer": {"cdplan_version": __version__, "source_sha256": source_sha},
        },
    )
    set_spec_metadata(out, spec)
    layer_text = describe_safety_layer(horizon, tolerance, ticks)
    out.doc_string = (model.doc_string + f"; safety layer, {layer_text}").lstrip("; ")
    onnx.checker.check_model(out, full_check=True)
    return out


def _prune(graph: Any) -> None:
    """Remove nodes none of whose outputs is used by another node or is a graph output."""
    while True:
        used = _inputs_used(graph.node) | {o.name for o in graph.output}
        keep = [n for n in graph.node if any(o in used for o in n.output if o)]
        if len(keep) == len(graph.node):
            return
        del graph.node[:]
        graph.node.extend(keep)


def _inputs_used(nodes: Any) -> set[str]:
    """Every tensor name read by ``nodes``, including from inside their subgraphs (If, Loop)."""
    import onnx

    out: set[str] = set()
    for node in nodes:
        out.update(node.input)
        for attr in node.attribute:
            single = [attr.g] if attr.type == onnx.AttributeProto.GRAPH else []
            for sub in [*attr.graphs, *single]:
                out |= _inputs_used(sub.node)
    return out


def add_safety(
    src: str | os.PathLike[str],
    dst: str | os.PathLike[str],
    *,
    horizon_s: float,
    q_tolerance: float = 0.0,
    q_tolerance_ticks: float = 0.0,
) -> ModelSpec:
    """Write ``src`` (a planner .onnx) with the safety layer to ``dst`` (atomically); returns
    the new spec. See :func:`add_safety_layer`."""
    import onnx

    model = add_safety_layer(
        onnx.load(os.fspath(src)),
        horizon_s,
        q_tolerance=q_tolerance,
        q_tolerance_ticks=q_tolerance_ticks,
        source_sha256=sha256_file(src),
    )
    atomic_write(dst, model.SerializeToString())
    return ModelSpec.from_json(next(p.value for p in model.metadata_props if p.key == METADATA_KEY))
