"""tools/causal_oracle.py, tools/obstacle_predictor.py and tools/paired_eval.py on tiny inputs
(docs/reproduction.md, "The causal question", parts (b) and (c))."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

torch = pytest.importorskip("torch")

ROOT = Path(__file__).resolve().parents[2]


def _tool(name: str):
    spec = importlib.util.spec_from_file_location(name, ROOT / "tools" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture
def v6_run(tmp_path):
    from cdplan.train import DecisionModule, preset
    from cdplan.train.checkpoint import model_payload, save_torch_atomic

    torch.manual_seed(0)
    cfg = preset("smoke", state="v6", seed=3)
    run = tmp_path / "run"
    run.mkdir()
    module = DecisionModule(backbone="lstm-rl", state="v6")
    save_torch_atomic(run / "model.pt", model_payload(module, cfg.to_dict()))
    return run


def test_causal_oracle_plays_both_modes_on_the_same_cases(v6_run, tmp_path):
    tool = _tool("causal_oracle")
    out = tmp_path / "o.json"
    md = tmp_path / "o.md"
    args = [str(v6_run), "--cases", "4", "--obstacles", "3", "--batch", "2"]
    assert tool.main([*args, "--json", str(out), "--markdown", str(md)]) == 0
    doc = json.loads(out.read_text())
    (r,) = doc["results"]
    assert r["state"] == "v6" and r["seed"] == 3
    assert len(r["outcomes"]["cv"]) == len(r["outcomes"]["oracle"]) == 4
    for mode in tool.MODES:
        rates = [r[mode][f"{o}_rate"] for o in tool.OUTCOMES]
        assert sum(rates) == pytest.approx(1.0)
    s = r["change"]["success_rate"]
    assert s["n"] == 4
    assert s["difference"] == pytest.approx(r["oracle"]["success_rate"] - r["cv"]["success_rate"])
    assert doc["by_state"][0]["runs"] == 1
    assert md.read_text().startswith("| run | success cv | success oracle | change |")
    # cv mode is the plain greedy planner: the same outcomes every time
    test = tool.TestSet(label="3", obstacles=3, cases=4)
    module, cfg = tool.load_run(v6_run, test)
    assert tool.outcomes(module, cfg, test, oracle=False, batch=4) == r["outcomes"]["cv"]


def test_obstacle_predictor_fits_and_writes(tmp_path):
    from cdplan.train.predictor import load_predictor

    tool = _tool("obstacle_predictor")
    out, js = tmp_path / "p.npz", tmp_path / "p.json"
    args = ["--cases", "3", "--val-cases", "2", "--steps", "6", "--epochs", "1"]
    assert tool.main([*args, "--obstacles", "2-4", "--out", str(out), "--json", str(js)]) == 0
    assert load_predictor(out).config()["neighbours"] == 4
    doc = json.loads(js.read_text())
    assert doc["samples"] == {"train": 18, "val": 12}
    assert set(doc["mse"]) == {"all", "ticks 0-0", "ticks 1-4", "ticks 5-5"}
    assert set(doc["mse"]["all"]) == {"learned", "constant_velocity", "linear"}


def _eval_file(path: Path, outcomes: dict[str, list[str]]) -> None:
    models = {
        label: {"episodes": [{"case_index": i, "outcome": o} for i, o in enumerate(rows)]}
        for label, rows in outcomes.items()
    }
    settings = {"sets": [{"label": "1-10", "attack": {"p_d": 0.2, "delta": 0.5}}]}
    path.write_text(json.dumps({"settings": settings, "models": models}))


def test_paired_eval_pairs_seeds_and_cases(tmp_path):
    tool = _tool("paired_eval")
    f = tmp_path / "e.json"
    _eval_file(
        f,
        {
            "cv-s0": ["success", "collision", "success", "timeout"],
            "new-s0": ["success", "success", "success", "success"],
            "cv-s1": ["collision", "success", "success", "success"],
            "new-s1": ["collision", "success", "collision", "success"],
        },
    )
    (r,) = [tool.compare(str(f), "cv", "new")]
    assert r["set"] == "1-10 obstacles, attack 20%/0.5 m"
    assert r["seeds"][0]["success"]["change"]["difference"] == pytest.approx(0.5)
    assert r["seeds"][1]["collision"]["change"]["difference"] == pytest.approx(0.25)
    assert r["pooled"]["success"]["cv"] == pytest.approx(5 / 8)
    assert r["pooled"]["success"]["change"]["difference"] == pytest.approx(1 / 8)
    md = tool.table([r], "cv", "new")
    assert "| **1-10 obstacles, attack 20%/0.5 m** | **all** | 0.625 | 0.750 | +0.125" in md
    with pytest.raises(ValueError, match="no models labelled other-sK"):
        tool.compare(str(f), "other", "new")
