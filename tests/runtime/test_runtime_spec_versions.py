"""Model spec format versions: 2 records the reward constants, 1 (the previously bundled arena
files, ``data/arena/*.onnx``) still loads.

A version-1 spec gets the default reward constants and its graph is used unchanged (a version-2
file relabelled as version 1 gives identical commands: tests/exporters, which edit graphs with
``onnx``).
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from cdplan.runtime import (
    DEFAULT_REWARD,
    FORMAT_VERSION,
    METADATA_KEY,
    ModelSpec,
    Planner,
    RewardConstants,
)

ARENA = Path(__file__).parent / "data" / "arena"


def _spec_json(model: str | Path) -> dict:
    planner = Planner.load(model)
    return json.loads(planner.session.get_modelmeta().custom_metadata_map[METADATA_KEY])


@pytest.mark.parametrize("name", ["cd-lstm-rl", "lstm-rl"])
def test_format_1_files_get_the_default_reward(name):
    d = _spec_json(ARENA / f"{name}.onnx")
    assert d["format_version"] == 1 and "reward" not in d
    assert Planner.load(ARENA / f"{name}.onnx").spec.reward == DEFAULT_REWARD == RewardConstants()
    assert DEFAULT_REWARD.to_dict() == {
        "success_reward": 1.0,
        "collision_penalty": -0.25,
        "discomfort_dist": 0.2,
        "discomfort_factor": 0.5,
    }


def test_format_2_round_trip_records_the_reward():
    d = _spec_json(ARENA / "cd-lstm-rl.onnx")
    spec = ModelSpec.from_dict(d)
    assert FORMAT_VERSION == 8
    out = json.loads(spec.to_json())
    assert out["format_version"] == 8 and out["reward"] == DEFAULT_REWARD.to_dict()
    assert ModelSpec.from_json(spec.to_json()) == spec
    custom = RewardConstants(collision_penalty=-1.0, discomfort_dist=0.3)
    out["reward"] = custom.to_dict()
    assert ModelSpec.from_dict(out).reward == custom
