"""Model spec format versions: 2 records the reward constants, 1 (the bundled files) still loads.

A version-1 spec gets the default reward constants and its graph is used unchanged; a version-2
file and the same file relabelled as version 1 give identical commands.
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from cdplan.runtime import (
    DEFAULT_REWARD,
    FORMAT_VERSION,
    METADATA_KEY,
    ModelSpec,
    Planner,
    RewardConstants,
    bundled_model_path,
)


def _bundled_json(name: str) -> dict:
    if not bundled_model_path(name).is_file():
        pytest.skip(f"bundled model {name!r} not installed")
    planner = Planner.load(name)
    return json.loads(planner.session.get_modelmeta().custom_metadata_map[METADATA_KEY])


@pytest.mark.parametrize("name", ["cd-lstm-rl", "lstm-rl"])
def test_bundled_format_1_files_get_the_default_reward(name):
    d = _bundled_json(name)
    assert d["format_version"] == 1 and "reward" not in d
    assert Planner.load(name).spec.reward == DEFAULT_REWARD == RewardConstants()
    assert DEFAULT_REWARD.to_dict() == {
        "success_reward": 1.0,
        "collision_penalty": -0.25,
        "discomfort_dist": 0.2,
        "discomfort_factor": 0.5,
    }


def test_format_2_round_trip_records_the_reward():
    d = _bundled_json("cd-lstm-rl")
    spec = ModelSpec.from_dict(d)
    assert FORMAT_VERSION == 3
    out = json.loads(spec.to_json())
    assert out["format_version"] == 3 and out["reward"] == DEFAULT_REWARD.to_dict()
    assert ModelSpec.from_json(spec.to_json()) == spec
    custom = RewardConstants(collision_penalty=-1.0, discomfort_dist=0.3)
    out["reward"] = custom.to_dict()
    assert ModelSpec.from_dict(out).reward == custom


def test_format_1_and_2_labels_of_one_graph_give_identical_commands(model_dir, make_obs, tmp_path):
    onnx = pytest.importorskip("onnx")
    model = onnx.load(str(model_dir / "v5.onnx"))
    (entry,) = [p for p in model.metadata_props if p.key == METADATA_KEY]
    d = json.loads(entry.value)
    assert d["format_version"] == 2
    d.pop("reward")
    d.pop("ranges")  # version 1: v_pref and radius exactly the defaults
    d["format_version"] = 1
    entry.value = json.dumps(d)
    onnx.save(model, str(tmp_path / "v1.onnx"))
    new, old = Planner.load(model_dir / "v5.onnx"), Planner.load(tmp_path / "v1.onnx")
    assert old.spec.reward == new.spec.reward == DEFAULT_REWARD
    rng = np.random.default_rng(0)
    for n in (0, 1, 4, 9):  # v5 has an action-lag history: several ticks
        o = dataclasses.replace(make_obs(rng, n), v_pref=1.0, radius=0.3)
        a, b = new.step(o, return_q=True), old.step(o, return_q=True)
        assert a.action == b.action
        np.testing.assert_array_equal(a.q, b.q)
        np.testing.assert_array_equal(a.velocity, b.velocity)
