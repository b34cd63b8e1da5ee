"""int8 dynamic quantization of a planner graph (``onnxruntime.quantization.quantize_dynamic``).

The value head's MatMul weights become int8 (per output channel), activations are quantized on
the fly; the LSTM stays float: quantizing it too kept only ~46% of the float graph's actions on
a trained LSTM-RL checkpoint (MatMul only: ~65%), and neither was faster on this CPU
(docs/models.md has the measured numbers). The result uses onnxruntime's ``com.microsoft``
quantized ops, so it runs in onnxruntime (C++ too) but not in other ONNX runtimes; its spec
says ``"quantization": "int8-dynamic"``.
"""

from __future__ import annotations

import dataclasses
import logging
import os
import tempfile
from pathlib import Path

from cdplan.files import atomic_write
from cdplan.runtime import METADATA_KEY, ModelSpec

from ._onnx import set_spec_metadata

QUANTIZATION_INT8 = "int8-dynamic"


def quantize_int8(src: str | os.PathLike[str], dst: str | os.PathLike[str]) -> ModelSpec:
    """Write the int8 dynamically quantized version of graph ``src`` to ``dst`` (atomically)."""
    import onnx
    from onnxruntime.quantization import QuantType, quantize_dynamic

    model = onnx.load(str(src))
    meta = {p.key: p.value for p in model.metadata_props}
    if METADATA_KEY not in meta:
        raise ValueError(f"src: {str(src)!r} has no {METADATA_KEY!r} metadata; not a planner graph")
    spec = dataclasses.replace(
        ModelSpec.from_json(meta[METADATA_KEY]), quantization=QUANTIZATION_INT8
    )
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "q.onnx"
        # quantize_dynamic logs an advice through the root logger, which would configure
        # logging for the caller's process; silence it for the duration of the call.
        logging.disable(logging.WARNING)
        try:
            quantize_dynamic(
                str(src),
                str(out),
                weight_type=QuantType.QInt8,
                per_channel=True,
                op_types_to_quantize=["MatMul"],
            )
        finally:
            logging.disable(logging.NOTSET)
        qmodel = onnx.load(str(out))
    set_spec_metadata(qmodel, spec)
    qmodel.producer_name = model.producer_name
    qmodel.producer_version = model.producer_version
    qmodel.doc_string = model.doc_string + " (int8 dynamic quantization)"
    onnx.checker.check_model(qmodel)
    atomic_write(dst, qmodel.SerializeToString())
    return spec
