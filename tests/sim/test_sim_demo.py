"""``cdplan demo``: planners side by side through the simulator (needs the [sim] extra)."""

from __future__ import annotations

import pytest

from cdplan.cli import main
from cdplan.runtime import BUNDLED_MODELS, bundled_model_path

pytest.importorskip("gymnasium")


def test_demo_compares_planners(model_dir, tmp_path, capsys, cli_json):
    out = tmp_path / "demo.json"
    models = [str(model_dir / "causal.onnx"), str(model_dir / "v6.onnx")]
    result = cli_json(
        [
            *("demo", "--cases", "3", "--obstacles", "1-3", "--no-progress"),
            *("--json", str(out), "--models", *models),
        ],
        out,
    )
    assert list(result["planners"]) == models
    for r in result["planners"].values():
        assert r["cases"] == 3
        assert r["success_rate"] + r["collision_rate"] + r["timeout_rate"] == pytest.approx(1.0)
    assert "success rate" in capsys.readouterr().out


def test_demo_rejects_bad_arguments(capsys):
    assert main(["demo", "--cases", "0"]) == 2
    assert "--cases: expected >= 1, got 0" in capsys.readouterr().err
    assert main(["demo", "--obstacles", "ten"]) == 2
    assert "--obstacles: expected a count like 5 or a range like 1-10" in capsys.readouterr().err


def test_demo_runs_the_bundled_planners(tmp_path, cli_json):
    if not all(bundled_model_path(n).is_file() for n in BUNDLED_MODELS):
        pytest.skip("bundled models not exported yet")
    out = tmp_path / "demo.json"
    result = cli_json(["demo", "--cases", "5", "--no-progress", "--json", str(out)], out)
    planners = result["planners"]
    assert {p["state"] for p in planners.values()} == {"causal", "noncausal"}
