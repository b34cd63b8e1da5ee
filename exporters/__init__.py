"""torch -> ONNX exporters for cdplan's decision module (needs the ``[train]`` extra).

``export_onnx`` traces the trainer's ``DecisionModule`` into one planner graph with the versioned
spec in its metadata; ``verify_parity`` checks it against torch on simulator and random states;
``quantize_int8`` makes the int8 variant; ``add_safety`` puts the safety layer (a contact check
over a short horizon) on any planner file. ``cdplan export`` runs all of it.
"""

from cdplan.files import sha256_file as sha256_file

from ._onnx import export_onnx as export_onnx
from ._parity import ParityReport as ParityReport
from ._parity import compare as compare
from ._parity import onnx_runner as onnx_runner
from ._parity import torch_runner as torch_runner
from ._parity import verify_parity as verify_parity
from ._pipeline import export_run as export_run
from ._pipeline import export_safety as export_safety
from ._pipeline import resolve_checkpoint as resolve_checkpoint
from ._pipeline import training_goal_range as training_goal_range
from ._pipeline import training_metadata as training_metadata
from ._pipeline import training_obstacle_range as training_obstacle_range
from ._quantize import quantize_int8 as quantize_int8
from ._safety import add_safety as add_safety
from ._safety import add_safety_layer as add_safety_layer
from ._safety import describe_safety_layer as describe_safety_layer
from ._safety import safety_layer as safety_layer
from ._samples import Sample as Sample
from ._samples import pack as pack
from ._samples import random_samples as random_samples
from ._samples import sim_samples as sim_samples
from ._speed import latency_scene as latency_scene
from ._speed import step_latency_ms as step_latency_ms
