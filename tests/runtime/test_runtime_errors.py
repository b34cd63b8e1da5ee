"""Bad input and bad model files give clear errors; the model spec round-trips."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

from cdplan.runtime import METADATA_KEY, ModelSpec, Observation, Planner, state_spec


def _rewrite_spec(src, dst, edit) -> None:
    onnx = pytest.importorskip("onnx")
    model = onnx.load(str(src))
    for p in model.metadata_props:
        if p.key == METADATA_KEY:
            d = json.loads(p.value)
            result = edit(d)
            p.value = result if isinstance(result, str) else json.dumps(d)
    onnx.save(model, str(dst))


@pytest.mark.parametrize(
    ("field", "bad", "match"),
    [
        ("robot_pos", [np.nan, 0.0], r"robot_pos: expected finite values"),
        ("robot_vel", [0.0, 1.0, 2.0], r"robot_vel: expected shape \(2,\)"),
        ("goal", "north", r"goal: expected 2 numbers"),
        ("v_pref", -1.0, r"v_pref: expected a value >= 0"),
        ("radius", np.inf, r"radius: expected a finite number"),
        ("obstacles", np.zeros((3, 4)), r"obstacles: expected shape \(n, 5\)"),
        ("obstacles", [[0, 1, 0, 0, -0.3]], r"obstacles: radius \(column 4\) must be >= 0"),
    ],
)
def test_bad_observation_names_the_field(model_dir, field, bad, match):
    obs = {"robot_pos": [0, 0], "robot_vel": [0, 0], "goal": [0, 4], field: bad}
    planner = Planner.load(model_dir / "causal.onnx")
    with pytest.raises(ValueError, match=match):
        planner.step(obs)
    with pytest.raises(ValueError, match=r"observations\[1\]: " + match):
        planner.step_batch([{"robot_pos": [0, 0], "robot_vel": [0, 0], "goal": [1, 1]}, obs])


def test_bad_step_arguments(model_dir):
    planner = Planner.load(model_dir / "causal.onnx")
    with pytest.raises(ValueError, match="observation: expected an Observation or a mapping"):
        planner.step([0, 0, 0])
    with pytest.raises(ValueError, match=r"observation: missing required keys \['goal'\]"):
        planner.step({"robot_pos": [0, 0], "robot_vel": [0, 0]})
    with pytest.raises(ValueError, match="observations: expected a sequence of observations"):
        planner.step_batch(Observation.create(robot_pos=[0, 0], robot_vel=[0, 0], goal=[1, 0]))
    with pytest.raises(ValueError, match="observations: expected at least one observation"):
        planner.step_batch([])
    with pytest.raises(ValueError, match="threads: expected an integer >= 1, got 0"):
        Planner.load(model_dir / "causal.onnx", threads=0)
    with pytest.raises(ValueError, match=r"session: expected an onnxruntime\.InferenceSession"):
        Planner.from_session(object())


def test_missing_and_corrupt_model_files(tmp_path):
    with pytest.raises(FileNotFoundError, match="model: no such file"):
        Planner.load(tmp_path / "absent.onnx")
    junk = tmp_path / "junk.onnx"
    junk.write_bytes(b"this is not a protobuf")
    with pytest.raises(ValueError, match="not a loadable ONNX file"):
        Planner.load(junk)


def test_model_without_metadata_is_refused(model_dir, tmp_path):
    onnx = pytest.importorskip("onnx")
    model = onnx.load(str(model_dir / "causal.onnx"))
    del model.metadata_props[:]
    onnx.save(model, str(tmp_path / "plain.onnx"))
    with pytest.raises(ValueError, match=r"missing metadata 'cdplan.spec'; not a cdplan planner"):
        Planner.load(tmp_path / "plain.onnx")


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        (
            lambda d: d.update(format_version=99),
            r"unknown format version 99; this cdplan understands \[1, 2\]",
        ),
        (lambda d: d.update(format="other"), r"field 'format' expected 'cdplan.planner'"),
        (lambda d: d["actions"].update(count=25), "wrong action count: expected 81, got 25"),
        (lambda d: d["actions"]["headings_rad"].reverse(), "actions 'headings_rad' differ"),
        (lambda d: d.update(inputs=["robot", "obstacles"]), "unknown input names"),
        (lambda d: d.update(outputs=["value"]), "unknown output names"),
        (lambda d: d.pop("dt"), "missing field 'dt'"),
        (lambda d: d.update(gamma=2.0), r"field 'gamma' expected a number in \(0, 1\]"),
        (
            lambda d: d["state"].update(state_lags=[1, 0]),
            "state_lags: expected distinct increasing",
        ),
        (lambda d: "{not json", "is not valid JSON"),
        (lambda d: d.update(colour="red"), r"unknown fields \['colour'\] for format version 2"),
        (lambda d: d.pop("reward"), "model spec: missing field 'reward'"),
        (
            lambda d: d["reward"].pop("discomfort_dist"),
            re.escape(
                "model spec: reward: expected fields ['collision_penalty', 'discomfort_dist', "
                "'discomfort_factor', 'success_reward'], missing ['discomfort_dist'], unknown []"
            ),
        ),
        (
            lambda d: d["reward"].update(success_reward="big"),
            "reward: field 'success_reward' expected a finite number, got 'big'",
        ),
        (
            lambda d: d.update(format_version=1),
            r"unknown fields \['reward'\] for format version 1",
        ),
    ],
)
def test_model_with_unknown_spec_is_refused(model_dir, tmp_path, edit, match):
    dst = tmp_path / "edited.onnx"
    _rewrite_spec(model_dir / "causal.onnx", dst, edit)
    with pytest.raises(ValueError, match=match):
        Planner.load(dst)


def test_spec_inputs_must_match_the_graph(model_dir, tmp_path):
    """A spec claiming another state than the graph implements is refused."""
    dst = tmp_path / "lying.onnx"

    def edit(d):
        d["state"] = {"name": "v5", "state_lags": [0, 1], "action_lags": [1, 2]}
        d["inputs"] = ["robot", "obstacles", "obstacle_mask", "action_lag1"]

    _rewrite_spec(model_dir / "causal.onnx", dst, edit)
    with pytest.raises(
        ValueError, match=r"unknown input names \['robot', 'obstacles', 'obstacle_mask'\]"
    ):
        Planner.load(dst)


def test_bundled_name_errors():
    with pytest.raises(FileNotFoundError, match="bundled names"):
        Planner.load("no-such-planner")
    from cdplan.runtime import bundled_model_path

    with pytest.raises(ValueError, match="model: expected a bundled name"):
        bundled_model_path("sarl")


def test_model_spec_round_trip():
    spec = ModelSpec(
        backbone="lstm-rl",
        state_name="v6",
        state=state_spec("v6"),
        dt=0.25,
        gamma=0.9,
        fixed_obstacles=4,
        training={"scenario": "circle-crossing"},
        provenance={"cdplan_version": "0"},
    )
    back = ModelSpec.from_json(spec.to_json())
    assert back == spec
    assert back.input_names == (
        "robot",
        "obstacles",
        "obstacle_mask",
        "robot_lag1",
        "obstacles_lag1",
        "obstacle_mask_lag1",
    )
    with pytest.raises(
        ValueError, match="field 'fixed_obstacles' expected null or an integer >= 1"
    ):
        ModelSpec(
            backbone="x",
            state_name="causal",
            state=state_spec("causal"),
            dt=0.25,
            gamma=0.9,
            fixed_obstacles=0,
        )
