"""tools/safety_horizon.py on a tiny input: one family, two horizons, validation cases only."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

pytest.importorskip("torch")
pytest.importorskip("pyrvo")

ROOT = Path(__file__).resolve().parents[2]


def _tool():
    spec = importlib.util.spec_from_file_location(
        "safety_horizon", ROOT / "tools/safety_horizon.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_safety_horizon_rows_per_horizon_on_validation_cases(tmp_path, capsys):
    tool = _tool()
    out = tmp_path / "h.json"
    argv = ["--model", str(ROOT / "tests/runtime/data/mix3/lstm-rl.onnx"), "--horizons", "0,1"]
    assert tool.main([*argv, "--cases", "2", "--entries", "circle 1-10", "--json", str(out)]) == 0
    d = json.loads(out.read_text())
    assert d["split"] == "val" and [r["horizon_s"] for r in d["rows"]] == [0.0, 1.0]
    (fam,) = d["rows"][1]["families"]
    assert fam["entry"] == "circle 1-10" and fam["success"] + fam["collision"] + fam["timeout"] == 1
    assert "mean success" in capsys.readouterr().out
    argv += ["--q-tolerances", "0,0.01"]  # H = 0 runs once, without a tie-break
    assert tool.main([*argv, "--cases", "1", "--entries", "open 0", "--json", str(out)]) == 0
    rows = json.loads(out.read_text())["rows"]
    assert [(r["horizon_s"], r["q_tolerance"]) for r in rows] == [(0, 0), (1, 0), (1, 0.01)]
    assert rows[2]["families"][0]["success"] == 1.0  # an empty open space: straight there
    ticks = ["--q-tolerances", "0", "--q-tolerances-ticks", "1", "--horizons", "1"]
    assert (
        tool.main([*argv, *ticks, "--cases", "1", "--entries", "open 0", "--json", str(out)]) == 0
    )
    (row,) = json.loads(out.read_text())["rows"]
    assert (row["q_tolerance"], row["q_tolerance_ticks"]) == (0, 1)
    assert tool.main(["--entries", "nowhere", "--cases", "1"]) == 2
