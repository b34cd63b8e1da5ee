"""The trainer layer (torch): decision module, backbones, imitation + RL training.

Public API: :class:`DecisionModule` (what the exporter traces), :class:`TrainConfig` and
:func:`preset`, :func:`train` (run or resume a training run), :func:`extend` (continue a
finished run for more episodes), :func:`load_decision_module`.

The torch-backed names are imported on first access (PEP 562), so ``cdplan.train.config``
(what ``cdplan train`` parses its options into) loads without torch.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from .config import PRESETS as PRESETS
from .config import TrainConfig as TrainConfig
from .config import preset as preset

if TYPE_CHECKING:
    from .checkpoint import load_decision_module as load_decision_module
    from .decision import DecisionModule as DecisionModule
    from .trainer import extend as extend
    from .trainer import train as train

_LAZY = {
    "load_decision_module": ".checkpoint",
    "DecisionModule": ".decision",
    "extend": ".trainer",
    "train": ".trainer",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name], __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
