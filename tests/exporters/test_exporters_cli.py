"""``cdplan export`` end to end on a saved (untrained) model, and its errors."""

from __future__ import annotations

import json

import pytest

torch = pytest.importorskip("torch")

from cdplan.cli import main  # noqa: E402
from cdplan.runtime import Planner  # noqa: E402
from cdplan.train import DecisionModule  # noqa: E402
from cdplan.train.checkpoint import model_payload, save_torch_atomic  # noqa: E402


@pytest.fixture
def run_dir(tmp_path):
    torch.manual_seed(0)
    module = DecisionModule(backbone="lstm-rl", state="causal")
    run = tmp_path / "run"
    run.mkdir()
    save_torch_atomic(
        run / "model.pt", model_payload(module, {"scenario": "circle-crossing", "seed": 0})
    )
    (run / "summary.json").write_text(
        json.dumps({"wall_time": 12.5, "validation": {"success_rate": 0.5}})
    )
    return run


def test_cdplan_export_writes_a_verified_graph(run_dir, tmp_path, capsys, cli_json):
    out = tmp_path / "m.onnx"
    report_path = tmp_path / "report.json"
    report = cli_json(
        [
            *("export", str(run_dir), "-o", str(out), "--samples", "120", "--quantize", "int8"),
            *("--json", str(report_path)),
        ],
        report_path,
    )
    assert report["ok"] and report["parity"]["samples"] == 120
    assert report["parity"]["mismatches"] == 0
    assert report["source_checkpoint"].endswith("model.pt")
    # An untrained module's q are nearly flat (spread ~1e-3), so int8's q error (2e-3 here)
    # flips about a quarter of its actions: 0.725 measured on these deterministic 120 samples.
    # A broken int8 graph (wrong scales, dropped weights) falls towards chance (1/81).
    int8 = report["int8"]["against_float"]
    assert int8["identical_actions"] >= 0.6 and int8["max_q_diff"] < 0.01
    planner = Planner.load(out)
    assert planner.spec.training["scenario"] == "circle-crossing"
    assert planner.spec.training["summary"]["wall_time"] == 12.5
    assert len(planner.spec.provenance["source_checkpoint_sha256"]) == 64
    assert Planner.load(tmp_path / "m.int8.onnx").spec.quantization == "int8-dynamic"
    assert "identical actions" in capsys.readouterr().out


def test_cdplan_export_errors(tmp_path, capsys):
    assert main(["export", str(tmp_path), "-o", str(tmp_path / "m.onnx")]) == 2
    assert "no model.pt or checkpoint.pt in run directory" in capsys.readouterr().err
    bad = ["export", str(tmp_path), "-o", str(tmp_path / "m.onnx"), "--obstacle-range", "far"]
    assert main(bad) == 2
    assert capsys.readouterr().err == (
        "cdplan export: error: --obstacle-range: expected auto, none or a distance > 0 m, "
        "got 'far'\n"
    )
    assert main(["export", str(tmp_path / "nope.pt"), "-o", str(tmp_path / "m.onnx")]) == 2
    assert capsys.readouterr().err == (
        "cdplan export: error: RUN_OR_CHECKPOINT: no such file or directory "
        f"{str(tmp_path / 'nope.pt')!r}\n"
    )


def test_cdplan_export_with_a_learned_obstacle_model(tmp_path, cli_json):
    import numpy as np

    from cdplan.runtime import HistoryBuffer, as_observation, pack_inputs
    from cdplan.sim import CrowdNavEnv, make_cases
    from cdplan.train.predictor import ObstaclePredictor, save_predictor

    torch.manual_seed(0)
    run = tmp_path / "v6"
    run.mkdir()
    save_torch_atomic(
        run / "model.pt",
        model_payload(
            DecisionModule(backbone="lstm-rl", state="v6"),
            {"scenario": "circle-crossing", "seed": 0},
        ),
    )
    model = ObstaclePredictor(neighbours=2, hidden=8)
    torch.nn.init.normal_(model.net[-1].weight, std=0.5)  # not constant velocity
    save_predictor(model, tmp_path / "p.npz")
    plain, learned = tmp_path / "cv.onnx", tmp_path / "learned.onnx"
    assert main(["export", str(run), "-o", str(plain), "--samples", "40"]) == 0
    report = cli_json(
        [
            *("export", str(run), "-o", str(learned), "--samples", "120"),
            *("--predictor", str(tmp_path / "p.npz"), "--json", str(tmp_path / "r.json")),
        ],
        tmp_path / "r.json",
    )
    assert report["ok"] and report["parity"]["mismatches"] == 0
    assert report["lookahead"]["kind"] == "learned"
    assert report["lookahead"]["config"] == model.config()
    spec = Planner.load(learned).spec
    assert (
        spec.provenance["lookahead"]["predictor_sha256"] == report["lookahead"]["predictor_sha256"]
    )
    assert "lookahead" not in Planner.load(plain).spec.provenance
    # the graph moves the obstacles with the model: q differs from the constant-velocity graph
    (case,) = make_cases("circle-crossing", 1, (5, 5), "test", 0)
    env = CrowdNavEnv(obstacles=5)
    o0 = as_observation(env.reset(options={"case": case})[0])
    o1 = as_observation(env.step(np.array([0.0, 0.5]))[0])
    h = HistoryBuffer.for_decisions(spec.state)
    h.begin(o0)
    h.push(o0, np.array([0.0, 0.5]))
    h.begin(o1)
    feed = pack_inputs(spec.state, (o1,), histories=(h,))
    q_cv = Planner.load(plain).session.run(["q"], feed)[0]
    q_learned = Planner.load(learned).session.run(["q"], feed)[0]
    assert not np.allclose(q_cv, q_learned)
    # any obstacle count, 0 included, in the runtime
    import dataclasses

    planner = Planner.load(learned)
    many = np.concatenate([o1.obstacles, o1.obstacles + np.array([2.0, 2.0, 0.0, 0.0, 0.0])])
    for rows in (o1.obstacles[:0], o1.obstacles[:1], many):
        planner.reset()
        for _ in range(2):
            cmd = planner.step(dataclasses.replace(o1, obstacles=rows))
        assert np.all(np.isfinite(cmd.velocity))


def test_cdplan_export_predictor_needs_a_lag1_state(run_dir, tmp_path, capsys):
    from cdplan.train.predictor import ObstaclePredictor, save_predictor

    save_predictor(ObstaclePredictor(), tmp_path / "p.npz")
    args = ["export", str(run_dir), "-o", str(tmp_path / "m.onnx"), "--predictor"]
    assert main([*args, str(tmp_path / "p.npz")]) == 2
    assert "predictor: state 'causal' has no observation lag 1" in capsys.readouterr().err
    assert main([*args, str(tmp_path / "none.npz")]) == 2
    assert "predictor: no such file" in capsys.readouterr().err


def test_cdplan_export_keeps_the_look_ahead_a_run_was_trained_with(tmp_path, cli_json):
    from cdplan.train.predictor import ObstaclePredictor

    torch.manual_seed(0)
    model = ObstaclePredictor(neighbours=2, hidden=8)
    torch.nn.init.normal_(model.net[-1].weight, std=0.5)
    module = DecisionModule(backbone="lstm-rl", state="v6")
    module.set_predictor(model)
    run = tmp_path / "v6"
    run.mkdir()
    payload = model_payload(module, {"scenario": "circle-crossing"}, predictor_sha256="ab" * 32)
    save_torch_atomic(run / "model.pt", payload)
    trained = cli_json(
        [
            "export",
            str(run),
            "-o",
            str(tmp_path / "t.onnx"),
            "--samples",
            "60",
            "--json",
            str(tmp_path / "t.json"),
        ],
        tmp_path / "t.json",
    )
    assert trained["ok"] and trained["parity"]["mismatches"] == 0
    assert trained["lookahead"] == {
        "kind": "learned",
        "predictor": "as trained (model.pt)",
        "predictor_sha256": "ab" * 32,
        "config": model.config(),
    }
    assert Planner.load(tmp_path / "t.onnx").spec.provenance["lookahead"] == trained["lookahead"]
    cv = cli_json(
        [
            *("export", str(run), "-o", str(tmp_path / "cv.onnx"), "--samples", "60"),
            *("--predictor", "constant-velocity", "--json", str(tmp_path / "cv.json")),
        ],
        tmp_path / "cv.json",
    )
    assert cv["ok"] and cv["lookahead"] == {"kind": "constant-velocity"}
    assert trained["sha256"] != cv["sha256"]


def test_cdplan_export_adds_the_safety_layer_to_a_run_and_to_a_graph(
    run_dir, tmp_path, capsys, cli_json
):
    out, report_path = tmp_path / "m.onnx", tmp_path / "report.json"
    argv = ["export", str(run_dir), "-o", str(out), "--samples", "60", "--safety-horizon", "1.5"]
    report = cli_json([*argv, "--json", str(report_path)], report_path)
    assert report["ok"] and report["parity"]["mismatches"] == 0  # the network's graph vs torch
    assert report["safety"]["horizon_s"] == 1.5 and report["safety"]["max_q_diff"] == 0.0
    assert Planner.load(out).spec.safety_horizon_s == 1.5
    assert "safety layer" in capsys.readouterr().out
    # an already exported file, no checkpoint: the bundled planners got theirs this way
    plain, layered = tmp_path / "plain.onnx", tmp_path / "layered.onnx"
    assert main(["export", str(run_dir), "-o", str(plain), "--samples", "20"]) == 0
    argv = ["export", str(plain), "-o", str(layered), "--safety-horizon", "1", "--samples", "40"]
    report = cli_json([*argv, "--q-tolerance", "0.005", "--json", str(report_path)], report_path)
    assert report["ok"] and report["safety"]["samples"] == 40
    assert report["safety"]["q_tolerance"] == 0.005
    assert 0.0 <= report["safety"]["changed_actions"] <= 1.0
    spec = Planner.load(layered).spec
    assert spec.safety_horizon_s == 1.0 and spec.safety_q_tolerance == 0.005
    assert "tie-break" in capsys.readouterr().out
    ticks = tmp_path / "ticks.onnx"
    argv = ["export", str(plain), "-o", str(ticks), "--safety-horizon", "1", "--samples", "20"]
    report = cli_json(
        [*argv, "--q-tolerance-ticks", "1", "--json", str(report_path)],
        report_path,
    )
    assert report["ok"] and report["safety"]["q_tolerance_ticks"] == 1.0
    assert Planner.load(ticks).spec.safety_q_tolerance_ticks == 1.0
    assert "ticks of delay" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        ([], "a .onnx source is already exported; the only change export makes to it is the "),
        (["--safety-horizon", "1", "--quantize", "int8"], "--quantize: not with a .onnx source"),
        (["--safety-horizon", "0"], "--safety-horizon: expected a number of seconds > 0, got 0.0"),
        (["--safety-horizon", "nan"], "--safety-horizon: expected a number of seconds > 0"),
        (["--q-tolerance", "0.01"], "--q-tolerance: the tie-break is part of the safety layer"),
        (["--safety-horizon", "1", "--q-tolerance", "-1"], "--q-tolerance: expected a number >= 0"),
        (
            ["--q-tolerance-ticks", "1"],
            "--q-tolerance-ticks: the tie-break is part of the safety layer",
        ),
    ],
)
def test_cdplan_export_safety_errors(tmp_path, capsys, extra, message):
    from cdplan.runtime import bundled_model_path

    argv = ["export", str(bundled_model_path("lstm-rl")), "-o", str(tmp_path / "x.onnx"), *extra]
    assert main(argv) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "x.onnx").exists()
