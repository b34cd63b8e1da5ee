"""The runtime layer: numpy + onnxruntime only. Nothing here imports the simulator or torch."""

from ._actions import N_ACTIONS as N_ACTIONS
from ._actions import action_set as action_set
from ._command import Command as Command
from ._history import HistoryBuffer as HistoryBuffer
from ._model_spec import FORMAT_VERSION as FORMAT_VERSION
from ._model_spec import METADATA_KEY as METADATA_KEY
from ._model_spec import ModelSpec as ModelSpec
from ._model_spec import graph_input_names as graph_input_names
from ._observation import OBSERVATION_FIELDS as OBSERVATION_FIELDS
from ._observation import OBSERVATION_KEYS as OBSERVATION_KEYS
from ._observation import OBSTACLE_COLUMNS as OBSTACLE_COLUMNS
from ._observation import ROBOT_COLUMNS as ROBOT_COLUMNS
from ._observation import Observation as Observation
from ._observation import as_observation as as_observation
from ._planner import BUNDLED_MODELS as BUNDLED_MODELS
from ._planner import DEFAULT_MODEL as DEFAULT_MODEL
from ._planner import Planner as Planner
from ._planner import bundled_model_path as bundled_model_path
from ._spec import STATE_VARIANTS as STATE_VARIANTS
from ._spec import StateSpec as StateSpec
from ._spec import state_spec as state_spec
