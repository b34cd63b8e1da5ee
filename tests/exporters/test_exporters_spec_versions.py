"""A planner graph relabelled from a newer spec format to version 1 gives identical commands.

Editing the graph's metadata needs ``onnx`` (the ``[train]`` extra), so this runtime check lives
with the exporters' tests (tests/runtime runs on the base install).
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from cdplan.runtime import DEFAULT_REWARD, METADATA_KEY, Planner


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
