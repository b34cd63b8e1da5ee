"""tools/causal_sensitivity.py on a tiny run (docs/reproduction.md, "The causal question")."""

from __future__ import annotations

import importlib.util
import json
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
MODELS = ROOT / "tests" / "models"


@pytest.fixture(scope="module")
def tool():
    spec = importlib.util.spec_from_file_location(
        "causal_sensitivity", ROOT / "tools" / "causal_sensitivity.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("graph", ["v5.onnx", "v6.onnx"])
def test_shares_of_changed_actions_on_the_test_graphs(tool, graph):
    r = tool.measure(str(MODELS / graph), episodes=2, obstacles="3")
    assert r["episodes"] == 2 and r["ticks"] > 0
    for name in tool.PERTURBATIONS:
        share, (low, high) = r[name]["share"], r[name]["ci95"]
        assert 0.0 <= low <= share <= high <= 1.0


def test_the_perturbed_inputs(tool):
    from cdplan.runtime import Planner

    v5 = tool.SensitivityProbe(Planner.load(MODELS / "v5.onnx"))
    v6 = tool.SensitivityProbe(Planner.load(MODELS / "v6.onnx"))
    assert v5._action_inputs == ("action_lag1",)  # v_{t-2}; v_{t-1} is the robot row's velocity
    assert v6._action_inputs == ()


def test_a_noncausal_planner_ignores_the_previous_action(tool, tmp_path, capsys):
    # the non-causal state values S_{t+1|a}, whose robot velocity is the candidate: v_{t-1}
    # enters nowhere, so no action can change
    out = tmp_path / "r.json"
    assert tool.main(["lstm-rl", "--episodes", "2", "--obstacles", "2", "--json", str(out)]) == 0
    (r,) = json.loads(out.read_text())["results"]
    assert r["zeroed"]["share"] == 0.0 and r["reversed"]["share"] == 0.0
    assert "| lstm-rl | 2 |" in capsys.readouterr().out


def test_invalid_arguments(tool):
    with pytest.raises(ValueError, match=re.escape("episodes: expected >= 1, got 0")):
        tool.measure("lstm-rl", episodes=0)
    with pytest.raises(ValueError, match=re.escape("model: expected a planner graph, got the")):
        tool.measure("orca", episodes=1)
