"""Tracing the decision module to ONNX: one function for the exporter and the trainer.

:func:`trace_module` runs torch's TorchScript-based exporter on
:meth:`cdplan.train.decision.DecisionModule.forward` with a dynamic batch axis and dynamic
obstacle counts. The exporter (:func:`exporters.export_onnx`) adds the metadata, the graph
clean-up and the checks of a planner file; the trainer's rollout session
(:mod:`cdplan.train.session`) traces with the parameters as graph inputs instead.
"""

from __future__ import annotations

import io
import warnings
from typing import TYPE_CHECKING

import torch

from cdplan.runtime import OUTPUT_NAMES, StateSpec, graph_input_names, lag_suffix

if TYPE_CHECKING:
    from .decision import DecisionModule

#: Shapes of the example inputs used for tracing; not 0/1 so nothing gets specialised on them.
TRACE_BATCH = 2
TRACE_ROWS = 3


def example_inputs(spec: StateSpec, *, batch: int, rows: int, seed: int = 0) -> tuple:
    """Plausible random inputs (torch tensors) in graph-input order, for tracing and smoke runs."""
    g = torch.Generator().manual_seed(seed)

    def robot() -> torch.Tensor:
        r = torch.rand(batch, 8, generator=g) * 8.0 - 4.0
        r[:, 6] = 1.0  # v_pref
        r[:, 7] = 0.3  # radius
        return r

    def obstacles() -> tuple[torch.Tensor, torch.Tensor]:
        o = torch.rand(batch, rows, 5, generator=g) * 8.0 - 4.0
        o[..., 4] = 0.3
        return o, torch.ones(batch, rows)

    args: list[torch.Tensor] = [robot(), *obstacles()]
    for _ in spec.history_obs_lags:
        args += [robot(), *obstacles()]
    for _ in spec.history_action_lags:
        args.append(torch.rand(batch, 2, generator=g) - 0.5)
    return tuple(args)


def dynamic_axes(spec: StateSpec, fixed_obstacles: int | None) -> dict[str, dict[int, str]]:
    """The exporter's ``dynamic_axes``: batch everywhere, obstacle rows unless fixed."""
    axes: dict[str, dict[int, str]] = {name: {0: "batch"} for name in graph_input_names(spec)}
    if fixed_obstacles is None:
        for suffix in ("", *map(lag_suffix, spec.history_obs_lags)):
            for name in ("obstacles", "obstacle_mask"):
                axes[name + suffix][1] = "n_obstacles" + suffix
    for name in OUTPUT_NAMES:
        axes[name] = {0: "batch"}
    return axes


def trace_module(
    module: DecisionModule,
    *,
    opset: int = 17,
    fixed_obstacles: int | None = None,
    export_params: bool = True,
) -> bytes:
    """``module.forward`` as serialized ONNX (no metadata), traced in eval mode without grad.

    ``export_params=False`` leaves every parameter a graph input named as in
    ``module.named_parameters()`` (and skips constant folding, which would fold them); the
    module's mode is restored afterwards.
    """
    rows = fixed_obstacles if fixed_obstacles is not None else TRACE_ROWS
    args = example_inputs(module.spec, batch=TRACE_BATCH, rows=rows)
    was_training = module.training
    module.eval()
    buf = io.BytesIO()
    try:
        with torch.no_grad(), warnings.catch_warnings():
            # The legacy exporter warns about its own deprecation and about LSTM batch sizes
            # (our LSTM states are created inside the graph from the batch size, so it is safe).
            warnings.simplefilter("ignore")
            torch.onnx.export(
                module,
                args,
                # The TorchScript exporter (dynamo=False) writes to a file-like object; torch's
                # annotation of ``f`` lists only paths (the dynamo exporter's contract).
                buf,  # pyright: ignore[reportArgumentType]
                input_names=list(graph_input_names(module.spec)),
                output_names=list(OUTPUT_NAMES),
                dynamic_axes=dynamic_axes(module.spec, fixed_obstacles),
                opset_version=opset,
                export_params=export_params,
                do_constant_folding=export_params,
                dynamo=False,
            )
    finally:
        module.train(was_training)
    return buf.getvalue()
