"""cdplan.sim.resolve_model: the one name -> policy resolver (eval, viewer, bridge, CLIs)."""

from __future__ import annotations

import pickle
import re
import shutil

import numpy as np
import pytest

from cdplan.files import sha256_file
from cdplan.runtime import BUNDLED_MODELS, DEFAULT_MODEL, Planner, bundled_model_path
from cdplan.sim import (
    BASELINES,
    ModelRef,
    ORCAPolicy,
    PlannerPolicy,
    StraightPolicy,
    as_policy,
    available_models,
    resolve_model,
)

CHOICES = (
    f"a bundled planner {sorted(BUNDLED_MODELS)} ('bundled' = {DEFAULT_MODEL!r}), "
    "a baseline ['orca', 'straight'], an .onnx file or a run directory holding model.onnx"
)
OBS = {
    "robot_pos": [0.0, -4.0],
    "robot_vel": [0.0, 0.0],
    "goal": [0.0, 4.0],
    "obstacles": [[0.5, 0.0, 0.0, -0.5, 0.3]],
}
HAVE_BUNDLED = bundled_model_path(DEFAULT_MODEL).is_file()


def test_baselines():
    assert BASELINES == ("orca", "straight")
    orca = resolve_model("orca")
    assert orca == ModelRef(label="orca", kind="baseline", source="orca")
    assert orca.cache_key == "baseline-orca" and orca.sha256 is None
    policy = orca.load(time_step=0.1)
    assert isinstance(policy, ORCAPolicy) and policy.time_step == 0.1
    assert isinstance(resolve_model(" base=straight ").load(), StraightPolicy)
    assert resolve_model("base=straight").label == "base"


@pytest.mark.skipif(not HAVE_BUNDLED, reason="bundled models not installed")
def test_bundled_names_paths_and_run_directories_give_the_same_planner(tmp_path):
    path = bundled_model_path(DEFAULT_MODEL)
    run = tmp_path / "run"
    run.mkdir()
    shutil.copy(path, run / "model.onnx")
    refs = [
        resolve_model(DEFAULT_MODEL),
        resolve_model("bundled"),
        resolve_model(str(path)),
        resolve_model(f"c={run}"),
    ]
    assert [r.label for r in refs] == [DEFAULT_MODEL, "bundled", str(path), "c"]
    assert {r.sha256 for r in refs} == {sha256_file(path)}
    assert refs[3].source == str(run / "model.onnx")
    want = Planner.load(DEFAULT_MODEL).step(OBS).velocity
    for ref in refs:
        policy = ref.load()
        assert isinstance(policy, PlannerPolicy) and policy.name == ref.label
        np.testing.assert_array_equal(policy(OBS), want)
    assert pickle.loads(pickle.dumps(refs[0])) == refs[0]  # worker processes get a copy
    assert refs[0].info()["spec"]["state"]["name"] == "causal"


def test_available_models_lists_installed_planners_then_baselines():
    names = available_models()
    assert names[-2:] == list(BASELINES)
    assert all(resolve_model(n).label == n for n in names)


def test_a_missing_onnx_says_no_such_file():
    with pytest.raises(ValueError, match=re.escape("model: no such file 'no-such.onnx'")):
        resolve_model("no-such.onnx")


@pytest.mark.parametrize(
    ("name", "why"),
    [("sarl", ""), ("runs/x", " (no such file")],
)
def test_unknown_names_list_the_choices(name, why):
    msg = f"model: expected {CHOICES}, got {name!r}{why}"
    with pytest.raises(ValueError, match=re.escape(msg)):
        resolve_model(name)
    with pytest.raises(ValueError, match=re.escape(f"planner: expected {CHOICES}, got")):
        resolve_model(name, option="planner")


def test_other_errors(tmp_path):
    msg = f"model: run directory {str(tmp_path)!r} has no model.onnx (export it with"
    with pytest.raises(ValueError, match=re.escape(msg)):
        resolve_model(str(tmp_path))
    with pytest.raises(
        ValueError, match=re.escape("model: expected MODEL or LABEL=MODEL, got 'x='")
    ):
        resolve_model("x=")
    with pytest.raises(ValueError, match=re.escape(f"model: expected {CHOICES}, got 3")):
        resolve_model(3)  # type: ignore[arg-type]
    with pytest.raises(
        ValueError, match=re.escape("kind: expected one of ['planner', 'baseline'], got 'robot'")
    ):
        ModelRef(label="x", kind="robot", source="x")


@pytest.mark.skipif(not HAVE_BUNDLED, reason="bundled models not installed")
def test_as_policy_adapts_planners_only():
    straight = StraightPolicy()
    assert as_policy(straight) is straight
    adapted = as_policy(Planner.load())
    assert isinstance(adapted, PlannerPolicy)
    np.testing.assert_array_equal(adapted(OBS), Planner.load().step(OBS).velocity)


def test_cli_baseline_choices_mirror_baselines():
    """``cdplan sim --policy`` / ``cdplan reproduce --baselines`` list the choices literally (the
    parser must not import the simulator); they must stay BASELINES."""
    from cdplan.cli import build_parser

    sub = build_parser()._subparsers._group_actions[0].choices
    for command, dest in (("sim", "policy"), ("reproduce", "baselines")):
        (action,) = [a for a in sub[command]._actions if a.dest == dest]
        assert tuple(action.choices) == BASELINES, command
