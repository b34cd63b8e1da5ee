"""Planner.load refuses graphs whose cdplan spec is missing, unknown or lies about the graph.

The bad graphs are edited copies of a good one; editing needs ``onnx`` (the ``[train]``
extra), which is why these runtime checks live with the exporters' tests.
"""

from __future__ import annotations

import json
import re

import pytest

from cdplan.runtime import METADATA_KEY, Planner

onnx = pytest.importorskip("onnx")


def _rewrite_spec(src, dst, edit) -> None:
    model = onnx.load(str(src))
    for p in model.metadata_props:
        if p.key == METADATA_KEY:
            d = json.loads(p.value)
            result = edit(d)
            p.value = result if isinstance(result, str) else json.dumps(d)
    onnx.save(model, str(dst))


def test_model_without_metadata_is_refused(model_dir, tmp_path):
    model = onnx.load(str(model_dir / "causal.onnx"))
    del model.metadata_props[:]
    onnx.save(model, str(tmp_path / "plain.onnx"))
    with pytest.raises(
        ValueError, match=re.escape("missing metadata 'cdplan.spec'; not a cdplan planner")
    ):
        Planner.load(tmp_path / "plain.onnx")


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        (
            lambda d: d.update(format_version=99),
            "unknown format version 99; this cdplan understands [1, 2, 3, 4, 5, 6, 7, 8]",
        ),
        (lambda d: d.update(format="other"), "field 'format' expected 'cdplan.planner'"),
        (lambda d: d["actions"].update(count=25), "wrong action count: expected 81, got 25"),
        (lambda d: d["actions"]["headings_rad"].reverse(), "actions 'headings_rad' differ"),
        (lambda d: d.update(inputs=["robot", "obstacles"]), "unknown input names"),
        (lambda d: d.update(outputs=["value"]), "unknown output names"),
        (lambda d: d.pop("dt"), "missing field 'dt'"),
        (lambda d: d.update(gamma=2.0), "field 'gamma' expected a number in (0, 1]"),
        (
            lambda d: d["state"].update(state_lags=[1, 0]),
            "state_lags: expected distinct increasing",
        ),
        (lambda d: "{not json", "is not valid JSON"),
        (lambda d: d.update(colour="red"), "unknown fields ['colour'] for format version 2"),
        (lambda d: d.pop("reward"), "model spec: missing field 'reward'"),
        (
            lambda d: d["reward"].pop("discomfort_dist"),
            "model spec: reward: expected fields ['collision_penalty', 'discomfort_dist', "
            "'discomfort_factor', 'success_reward'], missing ['discomfort_dist'], unknown []",
        ),
        (
            lambda d: d["reward"].update(success_reward="big"),
            "reward: field 'success_reward' expected a finite number, got 'big'",
        ),
        (
            lambda d: d.update(format_version=1),
            "unknown fields ['ranges', 'reward'] for format version 1",
        ),
        (
            lambda d: d["ranges"].update(v_pref=[2.0, 1.0]),
            "model spec: ranges 'v_pref' expected [low, high] with 0 <= low <= high",
        ),
        (
            lambda d: d["ranges"].update(goal_distance_m=-1),
            "model spec: ranges 'goal_distance_m' expected a number > 0, got -1.0",
        ),
        (
            lambda d: d["ranges"].update(speed=1),
            "model spec: ranges: unknown fields ['speed']",
        ),
    ],
)
def test_model_with_unknown_spec_is_refused(model_dir, tmp_path, edit, match):
    dst = tmp_path / "edited.onnx"
    _rewrite_spec(model_dir / "causal.onnx", dst, edit)
    with pytest.raises(ValueError, match=re.escape(match)):
        Planner.load(dst)


def test_spec_inputs_must_match_the_graph(model_dir, tmp_path):
    """A spec claiming another state than the graph implements is refused."""
    dst = tmp_path / "lying.onnx"

    def edit(d):
        d["state"] = {"name": "v5", "state_lags": [0, 1], "action_lags": [1, 2]}
        d["inputs"] = ["robot", "obstacles", "obstacle_mask", "action_lag1"]

    _rewrite_spec(model_dir / "causal.onnx", dst, edit)
    with pytest.raises(
        ValueError, match=re.escape("unknown input names ['robot', 'obstacles', 'obstacle_mask']")
    ):
        Planner.load(dst)
