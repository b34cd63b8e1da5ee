"""The decision module as an onnxruntime session for the trainer's episodes (``onnx_rollouts``).

Every tick of the RL episodes and validations scores 81 candidate actions for each of the
lockstep robots: a batch of 8 observations is about 650 LSTM sequences and MLP rows. Torch eager
spends a large part of such a call dispatching its ~200 small ops; onnxruntime runs the same
graph about 1.5x as fast (``python tools/bench_train.py --rollouts``).

The module is traced ONCE with its parameters as graph inputs (``torch.onnx.export(...,
export_params=False)``), so one session follows the weights as SGD changes them: every call
feeds the current parameter tensors as zero-copy numpy views. Nothing is re-exported after an
optimizer step. The graph is the exporter's (both trace with
:func:`cdplan.train.tracing.trace_module`) without its metadata and constant folding; its LSTM
runs the padded form, the same function as the packed eager pass (:mod:`cdplan.train.backbones`).
Decisions equal the eager module's up to float summation order.

Contract: :meth:`SessionDecision.velocities` takes the inputs of
:func:`cdplan.runtime.pack_inputs` (float32 arrays named as the graph inputs) and returns the
greedy velocities [B, 2] (float32, world frame, m/s), the ``velocity`` output of
:meth:`cdplan.train.decision.DecisionModule.forward`. The training-time oracle look-ahead is
not in the graph: :func:`cdplan.train.rollout.run_group` decides those episodes in torch.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING

import numpy as np

from .tracing import trace_module

if TYPE_CHECKING:
    import torch

    from .config import TrainConfig
    from .decision import DecisionModule


def episode_setup(
    module: DecisionModule, cfg: TrainConfig, *, threads: int
) -> SessionDecision | None:
    """Set ``module`` up for episodes as ``cfg``'s speed-only options ask (the trainer's module
    and a worker's copy alike): the LSTM skips its padding steps in eager passes
    (``lstm_packing``: the same function with the work of the real rows only, docs/training.md
    "Speed"); returns the onnxruntime session of ``onnx_rollouts`` (``threads`` intra-op
    threads), or None."""
    from .backbones import LSTMEncoder

    if cfg.lstm_packing and isinstance(module.value.encoder, LSTMEncoder):
        module.value.encoder.packed = True
    return SessionDecision(module, threads=threads) if cfg.onnx_rollouts else None


class SessionDecision:
    """``module``'s decision as one onnxruntime session on the CPU, reading its live weights.

    ``threads``: onnxruntime's intra-op threads (the trainer passes ``torch.get_num_threads()``,
    so the two libraries use the same cores in turn). Its worker threads do not spin between
    calls, which would take the cores from the torch SGD step that follows a group of episodes.
    """

    def __init__(self, module: DecisionModule, *, threads: int) -> None:
        import onnxruntime as ort

        if isinstance(threads, bool) or not isinstance(threads, int) or threads < 1:
            raise ValueError(f"threads: expected an integer >= 1, got {threads!r}")
        graph = trace_module(module, export_params=False)
        options = ort.SessionOptions()
        options.intra_op_num_threads = threads
        options.inter_op_num_threads = 1
        options.add_session_config_entry("session.intra_op.allow_spinning", "0")
        self.session = ort.InferenceSession(graph, options, providers=["CPUExecutionProvider"])
        tensors: dict[str, torch.Tensor] = dict(module.named_parameters())
        tensors.update(module.named_buffers())
        self.input_names = tuple(module.input_names)
        graph_inputs = [i.name for i in self.session.get_inputs()]
        #: graph input name -> the module tensor it reads (parameters, persistent buffers)
        self.weights: dict[str, torch.Tensor] = {}
        for name in graph_inputs:
            if name in self.input_names:
                continue
            if name not in tensors:
                raise ValueError(
                    f"module: the traced graph reads {name!r}, which is neither a graph input "
                    f"{list(self.input_names)} nor a parameter or buffer of the module"
                )
            self.weights[name] = tensors[name]
        missing = [n for n in self.input_names if n not in graph_inputs]
        if missing:
            raise ValueError(f"module: the traced graph ignores the inputs {missing}")

    def velocities(self, feed: Mapping[str, np.ndarray]) -> np.ndarray:
        """Greedy velocities [B, 2] (float32, world frame) for the packed inputs ``feed``."""
        inputs = {n: feed[n] for n in self.input_names}
        # .detach().numpy() shares memory: the optimizer's in-place updates are seen next call
        inputs.update({n: t.detach().numpy() for n, t in self.weights.items()})
        (velocity,) = self.session.run(["velocity"], inputs)
        return np.asarray(velocity)
