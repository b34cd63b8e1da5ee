"""The trainer layer (torch): decision module, backbones, imitation + RL training.

Public API: :class:`DecisionModule` (what the exporter traces), :class:`TrainConfig` and
:func:`preset`, :func:`train` (run or resume a training run), :func:`extend` (continue a
finished run for more episodes), :func:`load_decision_module`.
"""

from .checkpoint import load_decision_module as load_decision_module
from .config import PRESETS as PRESETS
from .config import TrainConfig as TrainConfig
from .config import preset as preset
from .decision import DecisionModule as DecisionModule
from .trainer import extend as extend
from .trainer import train as train
