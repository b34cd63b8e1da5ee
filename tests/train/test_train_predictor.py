"""The learned one-step obstacle model: equivariance, lag-1 matching, rest, data, files, and its
place in the decision module's look-ahead."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
import torch

from cdplan.sim import make_cases
from cdplan.train import DecisionModule
from cdplan.train.predictor import (
    ObstaclePredictor,
    crowd_transitions,
    fit_predictor,
    load_predictor,
    prediction_errors,
    save_predictor,
)


def _model(seed: int = 0) -> ObstaclePredictor:
    """A small model whose output is not constant velocity (a new one's is)."""
    torch.manual_seed(seed)
    model = ObstaclePredictor(neighbours=3, hidden=16).eval()
    torch.nn.init.normal_(model.net[-1].weight, std=0.3)
    return model


def _scene(b: int = 2, n: int = 5, seed: int = 0):
    g = torch.Generator().manual_seed(seed)
    obst = torch.randn(b, n, 5, generator=g) * 2.0
    obst[..., 4] = 0.3
    prev = obst.clone()
    dv = torch.randn(b, n, 2, generator=g) * 0.2
    prev[..., 2:4] = obst[..., 2:4] - dv
    prev[..., 0:2] = obst[..., 0:2] - obst[..., 2:4] * 0.25  # where each was one step ago
    return obst, torch.ones(b, n), prev, torch.ones(b, n)


def _rotated(x: torch.Tensor, angle: float) -> torch.Tensor:
    c, s = math.cos(angle), math.sin(angle)
    out = x.clone()
    for cols in ((0, 1), (2, 3)):
        a, b = x[..., cols[0]], x[..., cols[1]]
        out[..., cols[0]], out[..., cols[1]] = c * a - s * b, s * a + c * b
    return out


def test_prediction_turns_with_the_scene():
    model = _model()
    obst, mask, prev, pmask = _scene()
    with torch.no_grad():
        base = model(obst, mask, prev, pmask)
        turned = model(_rotated(obst, 0.7), mask, _rotated(prev, 0.7), pmask)
    expected = _rotated(torch.cat([torch.zeros_like(base), base, obst[..., 4:]], -1), 0.7)
    torch.testing.assert_close(turned, expected[..., 2:4], rtol=1e-4, atol=1e-5)


def test_lag1_rows_are_matched_by_position_not_order():
    model = _model()
    obst, mask, prev, pmask = _scene()
    perm = torch.tensor([3, 0, 4, 1, 2])
    extra = torch.tensor([[[50.0, 50.0, 1.0, 0.0, 0.3]]]).expand(2, 1, 5)
    shuffled = torch.cat([prev[:, perm], extra], dim=1)
    with torch.no_grad():
        base = model(obst, mask, prev, pmask)
        got = model(obst, mask, shuffled, torch.ones(2, 6))
        # no lag-1 row near: v_{t-1} = v_t, as with no lag-1 rows at all
        far = prev.clone()
        far[..., 0:2] += 10.0
        first = model(obst, mask, prev[:, :0], pmask[:, :0])
        unmatched = model(obst, mask, far, pmask)
    torch.testing.assert_close(got, base, rtol=0, atol=1e-6)
    torch.testing.assert_close(unmatched, first, rtol=0, atol=1e-6)
    assert not torch.allclose(first, base)


def test_obstacles_at_rest_stay_at_rest_and_any_count_works():
    model = _model()
    obst, mask, prev, pmask = _scene()
    obst[:, 1, 2:4] = 0.0
    prev[:, 1, 0:2] = obst[:, 1, 0:2]
    prev[:, 1, 2:4] = 0.0
    with torch.no_grad():
        out = model(obst, mask, prev, pmask)
        assert torch.equal(out[:, 1], torch.zeros(2, 2))
        assert model(obst[:, :0], mask[:, :0], prev[:, :0], pmask[:, :0]).shape == (2, 0, 2)
        assert model(obst[:, :1], mask[:, :1], prev[:, :0], pmask[:, :0]).shape == (2, 1, 2)
        # padding rows neither move nor change the real rows
        padded = model(
            torch.cat([obst, torch.zeros(2, 2, 5)], 1),
            torch.cat([mask, torch.zeros(2, 2)], 1),
            prev,
            pmask,
        )
    torch.testing.assert_close(padded[:, :5], out, rtol=0, atol=1e-6)
    assert torch.equal(padded[:, 5:], torch.zeros(2, 2, 2))


def test_the_look_ahead_uses_the_predictor():
    torch.manual_seed(0)
    module = DecisionModule(backbone="lstm-rl", state="v6").eval()
    robot = torch.tensor([[0.0, -4.0, 0.0, 0.5, 0.0, 4.0, 1.0, 0.3]] * 2)
    obst, mask, prev, pmask = _scene()
    hist = (robot.clone(), prev, pmask)
    model = _model()
    with torch.no_grad():
        cv = module(robot, obst, mask, *hist)[0]
        module.set_predictor(model)
        learned = module(robot, obst, mask, *hist)[0]
        same = module.decide(
            robot, obst, mask, *hist, next_obstacle_velocity=model(obst, mask, prev, pmask)
        )[0]
        torch.nn.init.zeros_(model.net[-1].weight)
        torch.nn.init.zeros_(model.net[-1].bias)
        zero = module(robot, obst, mask, *hist)[0]
    assert not torch.allclose(learned, cv)
    torch.testing.assert_close(learned, same, rtol=0, atol=0)
    torch.testing.assert_close(zero, cv, rtol=0, atol=0)  # delta 0 is constant velocity
    module.set_predictor(None)
    assert module.predictor is None


def test_a_state_without_s_t_minus_1_cannot_take_a_predictor():
    module = DecisionModule(backbone="lstm-rl", state="causal")
    with pytest.raises(ValueError, match=re.escape("predictor: state 'causal' has no observation")):
        module.set_predictor(_model())


def test_crowd_transitions_pair_each_tick_with_the_next_velocity():
    cases = make_cases("circle-crossing", 2, (3, 3), "train", 0)
    data = crowd_transitions(cases, steps=5, rows=4)
    assert data["obstacles"].shape == (10, 4, 5) and data["target"].shape == (10, 4, 2)
    assert data["mask"][:, :3].all() and not data["mask"][:, 3].any()
    np.testing.assert_array_equal(data["obstacles_prev"][0], data["obstacles"][0])  # first tick
    np.testing.assert_array_equal(data["obstacles_prev"][1:5], data["obstacles"][0:4])
    np.testing.assert_allclose(data["target"][0:4], data["obstacles"][1:5, :, 2:4], atol=1e-6)
    assert np.all(data["obstacles"][0, :3, 2:4] == 0.0)  # crowds start at rest


def test_fitting_beats_constant_velocity_on_its_data_and_files_round_trip(tmp_path):
    cases = make_cases("circle-crossing", 12, (4, 6), "train", 0)
    data = crowd_transitions(cases, steps=30, rows=6)
    start = ObstaclePredictor(neighbours=3, hidden=16)
    assert (
        prediction_errors(start, data)["learned"]
        == prediction_errors(start, data)["constant_velocity"]
    )  # a new model is constant velocity
    model = fit_predictor(data, epochs=6, batch=64, seed=0, model=start)
    err = prediction_errors(model, data)
    assert err["learned"] < err["constant_velocity"]
    path = tmp_path / "p.npz"
    save_predictor(model, path)
    again = load_predictor(path)
    assert again.config() == model.config()
    obst, mask, prev, pmask = _scene()
    with torch.no_grad():
        torch.testing.assert_close(again(obst, mask, prev, pmask), model(obst, mask, prev, pmask))
    with pytest.raises(ValueError, match=re.escape("predictor: no such file")):
        load_predictor(tmp_path / "none.npz")
    np.savez(tmp_path / "other.npz", x=np.zeros(2))
    with pytest.raises(ValueError, match="is not a saved ObstaclePredictor"):
        load_predictor(tmp_path / "other.npz")


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"neighbours": 0}, "neighbours, hidden: expected >= 1, got 0, 64"),
        ({"dt": 0.0}, "dt, match_radius_m: expected > 0, got 0.0, 0.5"),
    ],
)
def test_bad_settings(kwargs, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        ObstaclePredictor(**kwargs)


# -- training with the learned look-ahead (TrainConfig.lookahead_predictor) ----------------------
def _nonzero_predictor(path, seed: int) -> ObstaclePredictor:
    torch.manual_seed(seed)
    model = ObstaclePredictor(neighbours=2, hidden=8)
    torch.nn.init.normal_(model.net[-1].weight, std=0.3)  # not constant velocity
    save_predictor(model, path)
    return model


def test_training_with_the_predictor_keeps_it_in_model_pt_and_checks_it_on_resume(tmp_path):
    from cdplan.files import sha256_file
    from cdplan.train import load_decision_module, preset, train
    from cdplan.train.checkpoint import load_payload

    model = _nonzero_predictor(tmp_path / "p.npz", seed=0)
    cfg = preset("smoke").replace(state="v6", lookahead_predictor=str(tmp_path / "p.npz"))
    assert train(cfg, tmp_path / "run", stop_after=8) == {"stopped_at": 8}
    _nonzero_predictor(tmp_path / "p.npz", seed=1)  # the file changes under the run
    with pytest.raises(ValueError, match=re.escape("resume: lookahead_predictor")):
        train(cfg, tmp_path / "run", resume=True)
    save_predictor(model, tmp_path / "p.npz")  # the same weights again: same bytes, same sha
    train(cfg, tmp_path / "run", resume=True)
    saved = load_payload(tmp_path / "run" / "model.pt")["predictor"]
    assert saved["sha256"] == sha256_file(tmp_path / "p.npz")
    assert saved["config"] == model.config()
    loaded = load_decision_module(tmp_path / "run")
    assert loaded.predictor is not None
    obst, mask, prev, pmask = _scene()
    with torch.no_grad():
        torch.testing.assert_close(
            loaded.predictor(obst, mask, prev, pmask), model(obst, mask, prev, pmask)
        )


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"state": "causal"}, "lookahead_predictor: state 'causal' has no S_t-1 to predict from"),
        (
            {"state": "v6", "oracle_lookahead": True},
            "lookahead_predictor: expected none with oracle_lookahead",
        ),
    ],
)
def test_lookahead_predictor_settings_are_checked(changes, message):
    from cdplan.train import preset

    with pytest.raises(ValueError, match=re.escape(message)):
        preset("smoke").replace(lookahead_predictor="p.npz", **changes)
