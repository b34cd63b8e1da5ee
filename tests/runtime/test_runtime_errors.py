"""Bad input and bad model files give clear errors; the model spec round-trips."""

from __future__ import annotations

import re

import numpy as np
import pytest

from cdplan.runtime import ModelSpec, Observation, Planner, state_spec


@pytest.mark.parametrize(
    ("field", "bad", "match"),
    [
        (
            "robot_pos",
            [np.nan, 0.0],
            "robot_pos: expected finite values, got [nan, 0.0] (NaN or inf)",
        ),
        ("robot_vel", [0.0, 1.0, 2.0], "robot_vel: expected shape (2,), got (3,)"),
        ("goal", "north", "goal: expected 2 numbers, got 'north'"),
        ("v_pref", -1.0, "v_pref: expected a value >= 0, got -1.0"),
        ("radius", np.inf, "radius: expected a finite number, got inf"),
        (
            "obstacles",
            np.zeros((3, 4)),
            "obstacles: expected shape (n, 5) (px, py, vx, vy, radius), got (3, 4)",
        ),
        (
            "obstacles",
            [[0, 1, 0, 0, -0.3]],
            "obstacles: radius (column 4) must be >= 0, negative in rows [0]",
        ),
    ],
)
def test_bad_observation_names_the_field(model_dir, field, bad, match):
    obs = {"robot_pos": [0, 0], "robot_vel": [0, 0], "goal": [0, 4], field: bad}
    planner = Planner.load(model_dir / "causal.onnx")
    with pytest.raises(ValueError, match=re.escape(match)):
        planner.step(obs)
    with pytest.raises(ValueError, match=re.escape("observations[1]: " + match)):
        planner.step_batch([{"robot_pos": [0, 0], "robot_vel": [0, 0], "goal": [1, 1]}, obs])


def test_bad_step_arguments(model_dir):
    planner = Planner.load(model_dir / "causal.onnx")
    with pytest.raises(
        ValueError, match=re.escape("observation: expected an Observation or a mapping")
    ):
        planner.step([0, 0, 0])
    with pytest.raises(ValueError, match=re.escape("observation: missing required keys ['goal']")):
        planner.step({"robot_pos": [0, 0], "robot_vel": [0, 0]})
    with pytest.raises(
        ValueError, match=re.escape("observations: expected a sequence of observations")
    ):
        planner.step_batch(Observation.create(robot_pos=[0, 0], robot_vel=[0, 0], goal=[1, 0]))
    with pytest.raises(
        ValueError, match=re.escape("observations: expected at least one observation")
    ):
        planner.step_batch([])
    with pytest.raises(ValueError, match=re.escape("threads: expected an integer >= 1, got 0")):
        Planner.load(model_dir / "causal.onnx", threads=0)
    with pytest.raises(
        ValueError, match=re.escape("session: expected an onnxruntime.InferenceSession")
    ):
        Planner.from_session(object())


def test_missing_and_corrupt_model_files(tmp_path):
    with pytest.raises(FileNotFoundError, match=re.escape("model: no such file")):
        Planner.load(tmp_path / "absent.onnx")
    junk = tmp_path / "junk.onnx"
    junk.write_bytes(b"this is not a protobuf")
    with pytest.raises(ValueError, match=re.escape("not a loadable ONNX file")):
        Planner.load(junk)


def test_bundled_name_errors():
    with pytest.raises(FileNotFoundError, match=re.escape("bundled names")):
        Planner.load("no-such-planner")
    from cdplan.runtime import bundled_model_path

    with pytest.raises(ValueError, match=re.escape("model: expected a bundled name")):
        bundled_model_path("sarl")


def _model_spec(state_name: str, **fields) -> ModelSpec:
    """An LSTM-RL ModelSpec of the state ``state_name`` at dt 0.25 s, gamma 0.9; ``fields``
    add to or replace those."""
    base = {"backbone": "lstm-rl", "state": state_spec(state_name), "dt": 0.25, "gamma": 0.9}
    return ModelSpec(**{"state_name": state_name, **base, **fields})


def test_model_spec_round_trip():
    spec = _model_spec(
        "v6",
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
        ValueError, match=re.escape("field 'fixed_obstacles' expected null or an integer >= 1")
    ):
        _model_spec("causal", backbone="x", fixed_obstacles=0)
