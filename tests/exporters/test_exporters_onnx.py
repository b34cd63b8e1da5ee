"""Exporting the trainer's DecisionModule: metadata, checker, shapes, parity, reference."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

torch = pytest.importorskip("torch")
onnx = pytest.importorskip("onnx")

from cdplan.runtime import METADATA_KEY, ModelSpec, Planner  # noqa: E402
from cdplan.train import DecisionModule  # noqa: E402
from exporters import (  # noqa: E402
    compare,
    export_onnx,
    onnx_runner,
    pack,
    quantize_int8,
    random_samples,
    sim_samples,
    verify_parity,
)


def _module(state: str = "causal", backbone: str = "lstm-rl") -> DecisionModule:
    torch.manual_seed(0)
    return DecisionModule(backbone=backbone, state=state)


@pytest.fixture(scope="module")
def causal(tmp_path_factory):
    module = _module()
    path = tmp_path_factory.mktemp("export") / "causal.onnx"
    spec = export_onnx(
        module,
        path,
        metadata={"training": {"scenario": "circle-crossing", "config": {"seed": 0}}},
    )
    return module, path, spec


def test_metadata_holds_the_versioned_spec(causal):
    _, path, spec = causal
    model = onnx.load(str(path))
    onnx.checker.check_model(model, full_check=True)
    meta = {p.key: p.value for p in model.metadata_props}
    d = json.loads(meta[METADATA_KEY])
    assert d["format_version"] == 8 and d["backbone"] == "lstm-rl"
    assert d["reward"] == {
        "success_reward": 1.0,
        "collision_penalty": -0.25,
        "discomfort_dist": 0.2,
        "discomfort_factor": 0.5,
    }
    assert d["state"] == {"name": "causal", "state_lags": [0, 1], "action_lags": [1]}
    assert d["actions"]["count"] == 81 and len(d["actions"]["headings_rad"]) == 16
    assert d["dt"] == 0.25 and d["gamma"] == 0.9
    assert d["defaults"] == {"radius": 0.3, "v_pref": 1.0}
    assert d["inputs"] == ["robot", "obstacles", "obstacle_mask"]
    assert d["outputs"] == ["q", "action", "velocity"]
    assert d["training"]["scenario"] == "circle-crossing"
    for key in ("cdplan_version", "torch_version", "onnx_version", "exported_at"):
        assert key in d["provenance"]
    assert ModelSpec.from_json(meta[METADATA_KEY]) == spec


def test_graph_has_dynamic_batch_and_obstacle_axes(causal):
    _, path, _ = causal
    model = onnx.load(str(path))
    dims = {
        i.name: [d.dim_param or d.dim_value for d in i.type.tensor_type.shape.dim]
        for i in model.graph.input
    }
    assert dims["robot"] == ["batch", 8]
    assert dims["obstacles"] == ["batch", "n_obstacles", 5]
    assert dims["obstacle_mask"] == ["batch", "n_obstacles"]


def test_parity_on_simulator_and_random_states(causal):
    module, path, _ = causal
    samples = sim_samples(module.spec, 100, seed=0) + random_samples(module.spec, 100, seed=1)
    report = verify_parity(module, path, samples)
    assert report.ok, report.to_dict()
    assert report.samples == 200 and set(report.by_source) == {"sim", "random"}
    assert report.max_q_diff < 1e-4 and report.mismatches == 0


@pytest.mark.slow
def test_parity_on_1000_observations(tmp_path):
    module = _module("causal")  # the shipped variant
    path = tmp_path / "m.onnx"
    export_onnx(module, path)
    samples = sim_samples(module.spec, 500, seed=2) + random_samples(module.spec, 500, seed=3)
    report = verify_parity(module, path, samples)
    assert report.ok, report.to_dict()


@pytest.mark.filterwarnings("ignore:overflow encountered in exp:RuntimeWarning")
def test_reference_evaluator_agrees_with_onnxruntime(causal):
    """The pure-numpy reference evaluator of onnx runs the same graph to the same decisions (the
    frozen -1e4 pad-gate weight overflows its sigmoid's exp harmlessly to 0)."""
    from onnx.reference import ReferenceEvaluator
    from onnx.reference.op_run import OpRun

    class GatherElements(OpRun):
        # the reference GatherElements uses np.choose, limited to 64 choices (we gather from 81)
        def _run(self, data, indices, axis=None):
            return (np.take_along_axis(data, indices, axis=axis or 0),)

    module, path, _ = causal
    ref = ReferenceEvaluator(str(path), new_ops=[GatherElements])
    ort_run = onnx_runner(path)
    for n_max, seed in ((0, 0), (4, 1)):
        samples = [s for s in random_samples(module.spec, 12, seed=seed, max_obstacles=n_max)][:3]
        feed = pack(samples, module.spec)
        q_ref, a_ref, v_ref = ref.run(None, feed)
        q, a, v = ort_run(feed)
        np.testing.assert_allclose(q_ref, q, atol=1e-5)
        np.testing.assert_array_equal(a_ref, a)
        np.testing.assert_allclose(v_ref, v, atol=1e-6)


def test_fixed_obstacles_variant(tmp_path):
    module = _module("v6")
    path = tmp_path / "fixed.onnx"
    spec = export_onnx(module, path, fixed_obstacles=6)
    assert spec.fixed_obstacles == 6
    model = onnx.load(str(path))
    for i in model.graph.input:
        dims = [d.dim_param or d.dim_value for d in i.type.tensor_type.shape.dim]
        if i.name.startswith("obstacle"):
            assert dims[1] == 6, (i.name, dims)
    samples = random_samples(module.spec, 60, seed=4, max_obstacles=6)
    assert verify_parity(module, path, samples, rows=6).ok
    assert Planner.load(path).spec.fixed_obstacles == 6


def test_int8_quantization(causal, tmp_path):
    _, path, _ = causal
    qpath = tmp_path / "q.onnx"
    spec = quantize_int8(path, qpath)
    assert spec.quantization == "int8-dynamic"
    assert Planner.load(qpath).spec.quantization == "int8-dynamic"


def test_int8_keeps_the_bundled_planners_decisions_often(tmp_path):
    """int8 of the trained causal planner on 200 simulator ticks: 0.445 of its actions are
    the float graph's (max |q diff| 0.034), measured with these seeds. The bound 0.35 is 3x
    the agreement of the two bundled float planners with each other on the same ticks (0.125)
    and 28x chance (1/81): a broken quantization (wrong scales, lost weights) falls below it.
    int8 is an option with this known cost (docs/models.md), not a lossless speed-up."""
    from cdplan.runtime import bundled_model_path

    src = bundled_model_path("cd-lstm-rl")
    if not src.is_file():
        pytest.skip("bundled model 'cd-lstm-rl' not installed")
    quantize_int8(src, tmp_path / "q.onnx")
    spec = Planner.load(src).spec.state
    report = compare(
        onnx_runner(src), onnx_runner(tmp_path / "q.onnx"), sim_samples(spec, 200, seed=7), spec
    )
    assert report.samples == 200
    assert report.identical_actions >= 0.35, report.to_dict()
    assert report.max_q_diff < 0.1, report.to_dict()


def test_export_errors(tmp_path):
    module = _module()
    with pytest.raises(ValueError, match=re.escape("opset: expected >= 17, got 13")):
        export_onnx(module, tmp_path / "x.onnx", opset=13)
    with pytest.raises(
        ValueError, match=re.escape("fixed_obstacles: expected None or an integer >= 1")
    ):
        export_onnx(module, tmp_path / "x.onnx", fixed_obstacles=0)
    with pytest.raises(ValueError, match=re.escape("metadata: unknown keys ['colour']")):
        export_onnx(module, tmp_path / "x.onnx", metadata={"colour": "red"})
    with pytest.raises(ValueError, match=re.escape("module: expected a cdplan decision module")):
        export_onnx(torch.nn.Linear(2, 2), tmp_path / "x.onnx")
    message = (
        f"src: {str(tmp_path / 'plain.onnx')!r} has no 'cdplan.spec' metadata; not a planner graph"
    )
    with pytest.raises(ValueError, match=re.escape(message)):
        plain = onnx.helper.make_model(
            onnx.helper.make_graph(
                [onnx.helper.make_node("Identity", ["a"], ["b"])],
                "g",
                [onnx.helper.make_tensor_value_info("a", onnx.TensorProto.FLOAT, [1])],
                [onnx.helper.make_tensor_value_info("b", onnx.TensorProto.FLOAT, [1])],
            )
        )
        onnx.save(plain, str(tmp_path / "plain.onnx"))
        quantize_int8(tmp_path / "plain.onnx", tmp_path / "q.onnx")
    assert not (tmp_path / "x.onnx").exists()


def test_sim_samples_follow_the_first_tick_rule():
    spec = DecisionModule(backbone="lstm-rl", state="v6").spec  # needs S_{t-1}
    samples = sim_samples(spec, 12, seed=0, per_episode=6)
    assert {s.source for s in samples} == {"sim"}
    for start in (0, 6):  # the first tick of each episode repeats its own observation
        assert samples[start].past_obs[0] is samples[start].obs
        for t in range(start + 1, start + 6):
            assert samples[t].past_obs[0] is samples[t - 1].obs


def test_the_reward_constants_travel_to_the_model_spec(tmp_path):
    from cdplan.runtime import RewardConstants
    from cdplan.train.checkpoint import load_decision_module, model_payload, save_torch_atomic

    custom = RewardConstants(collision_penalty=-1.0, discomfort_dist=0.3)
    module = DecisionModule(backbone="lstm-rl", state="causal", reward=custom)
    save_torch_atomic(tmp_path / "model.pt", model_payload(module, {}))
    loaded = load_decision_module(tmp_path / "model.pt")
    assert loaded.reward == custom
    spec = export_onnx(loaded, tmp_path / "m.onnx")
    assert spec.reward == custom and Planner.load(tmp_path / "m.onnx").spec.reward == custom


def test_the_wall_rows_travel_to_the_model_spec_and_the_planner_packs_them(tmp_path):
    from cdplan.runtime import NEAREST_POINT, Observation, WallRows, obstacle_rows
    from cdplan.train.checkpoint import load_decision_module, model_payload, save_torch_atomic

    walls = WallRows(points=3, spacing=0.3)
    module = DecisionModule(backbone="lstm-rl", state="causal", wall_rows=walls)
    assert module.config()["wall_rows"] == {"radius": 0.0, "points": 3, "spacing": 0.3}
    assert "wall_rows" not in _module().config()  # the default reads as before
    save_torch_atomic(tmp_path / "model.pt", model_payload(module, {}))
    assert load_decision_module(tmp_path / "model.pt").wall_rows == walls
    spec = export_onnx(module, tmp_path / "m.onnx")
    planner = Planner.load(tmp_path / "m.onnx")
    assert spec.wall_rows == walls and planner.spec.wall_rows == walls
    o = Observation.create(
        robot_pos=[0.5, -0.5],
        robot_vel=[0.1, 0.0],
        goal=[0.5, 3.5],
        obstacles=[[1.0, 1.5, 0.0, -0.5, 0.3]],
        walls=[[-2.0, 1.0, 2.0, 1.0], [3.0, -3.0, 3.0, 3.0]],
    )
    as_rows = Observation.create(
        robot_pos=o.robot_pos,
        robot_vel=o.robot_vel,
        goal=o.goal,
        obstacles=obstacle_rows(o, wall_rows=walls),
    )
    twin = Planner.load(tmp_path / "m.onnx")
    np.testing.assert_array_equal(
        planner.step(o, return_q=True).q, twin.step(as_rows, return_q=True).q
    )
    assert (
        obstacle_rows(o, wall_rows=walls).shape[0]
        == 1 + 2 * 3
        != obstacle_rows(o, wall_rows=NEAREST_POINT).shape[0]
    )
    with pytest.raises(
        ValueError, match=re.escape("wall_rows: expected a WallRows, a dict or None")
    ):
        DecisionModule(backbone="lstm-rl", state="causal", wall_rows=3)
