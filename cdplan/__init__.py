"""cdplan: a causal-deconfounded deep-RL motion planner shipped as an embeddable ONNX runtime.

``from cdplan import Planner`` needs only numpy and onnxruntime; the simulator, trainer,
exporters, evaluation, MAVLink bridge and viewer live in subpackages behind extras.
"""

from ._version import __version__ as __version__
from .runtime import Command as Command
from .runtime import Observation as Observation
from .runtime import Planner as Planner
