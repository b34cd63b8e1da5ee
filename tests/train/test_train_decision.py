"""The decision module: shapes, n = 0, masking, rotation invariance, ONNX export."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
import torch

from cdplan.runtime import N_HEADINGS, N_SPEEDS, STATE_VARIANTS, unit_action_set
from cdplan.train import DecisionModule
from cdplan.train.backbones import BACKBONES


def _inputs(module: DecisionModule, b: int, n: int, m: int = 3, seed: int = 0):
    g = torch.Generator().manual_seed(seed)
    robot = torch.randn(b, 8, generator=g)
    robot[:, 4:6] += 4.0
    robot[:, 6] = 1.0
    robot[:, 7] = 0.3
    obst = torch.randn(b, n, 5, generator=g) * 2.0
    obst[..., 4] = 0.3
    mask = torch.ones(b, n)
    hist = []
    for _ in module.spec.history_obs_lags:
        o = torch.randn(b, m, 5, generator=g) * 2.0
        o[..., 4] = 0.3
        hist += [robot + 0.05 * torch.randn(b, 8, generator=g), o, torch.ones(b, m)]
    for _ in module.spec.history_action_lags:
        hist.append(torch.randn(b, 2, generator=g) * 0.5)
    return robot, obst, mask, hist


@pytest.mark.parametrize("backbone", BACKBONES)
@pytest.mark.parametrize("state", sorted(STATE_VARIANTS))
def test_shapes_every_backbone_and_variant(backbone, state):
    torch.manual_seed(0)
    m = DecisionModule(backbone=backbone, state=state).eval()
    robot, obst, mask, hist = _inputs(m, 2, 3)
    assert m.input_names[:3] == ["robot", "obstacles", "obstacle_mask"]
    assert len(m.input_names) == 3 + len(hist)
    assert m.output_names == ["q", "action", "velocity"]
    with torch.no_grad():
        q, action, vel = m(robot, obst, mask, *hist)
    assert q.shape == (2, 81) and q.dtype == torch.float32
    assert action.shape == (2,) and action.dtype == torch.int64
    assert vel.shape == (2, 2) and vel.dtype == torch.float32
    assert torch.equal(action, q.argmax(dim=1))
    expected = torch.as_tensor(unit_action_set(), dtype=torch.float32)[action] * robot[:, 6:7]
    assert torch.allclose(vel, expected)


def test_history_names_follow_the_spec():
    m = DecisionModule(backbone="lstm-rl", state="v6")
    assert m.input_names[3:] == ["robot_lag1", "obstacles_lag1", "obstacle_mask_lag1"]
    m = DecisionModule(backbone="lstm-rl", state="v5")
    assert m.input_names[3:] == ["action_lag1"]
    assert DecisionModule(backbone="lstm-rl", state="causal").input_names[3:] == []


def test_wrong_history_count_is_a_clear_error():
    m = DecisionModule(backbone="lstm-rl", state="v5")
    robot, obst, mask, _ = _inputs(m, 1, 2)
    with pytest.raises(
        ValueError, match=re.escape("history: state 'v5' expects 1 history tensors")
    ):
        m(robot, obst, mask)


def test_bad_constructor_arguments():
    with pytest.raises(ValueError, match=re.escape("backbone: expected one of")):
        DecisionModule(backbone="gru", state="causal")
    with pytest.raises(ValueError, match=re.escape("state: expected one of")):
        DecisionModule(backbone="lstm-rl", state="v9")
    with pytest.raises(ValueError, match=re.escape("dt: expected a positive time step")):
        DecisionModule(backbone="lstm-rl", state="causal", dt=0.0)


@pytest.mark.parametrize("backbone", BACKBONES)
def test_zero_obstacles(backbone):
    m = DecisionModule(backbone=backbone, state="v6").eval()
    robot, obst, mask, hist = _inputs(m, 2, 0, m=0)
    with torch.no_grad():
        q, _, _ = m(robot, obst, mask, *hist)
    assert q.shape == (2, 81) and torch.isfinite(q).all()


@pytest.mark.parametrize("backbone", BACKBONES)
@pytest.mark.parametrize("state", ["causal", "v6"])
def test_padding_changes_nothing(backbone, state):
    torch.manual_seed(1)
    m = DecisionModule(backbone=backbone, state=state).eval()
    robot, obst, mask, hist = _inputs(m, 3, 4)
    junk = torch.randn(3, 3, 5) * 5.0
    obst2 = torch.cat([obst[:, :2], junk, obst[:, 2:]], dim=1)
    mask2 = torch.cat([mask[:, :2], torch.zeros(3, 3), mask[:, 2:]], dim=1)
    hist2 = list(hist)
    if m.spec.history_obs_lags:  # pad the history obstacles too
        hist2[1] = torch.cat([hist[1], torch.randn(3, 2, 5)], dim=1)
        hist2[2] = torch.cat([hist[2], torch.zeros(3, 2)], dim=1)
    with torch.no_grad():
        q, _, _ = m(robot, obst, mask, *hist)
        q2, _, _ = m(robot, obst2, mask2, *hist2)
    assert torch.allclose(q, q2, atol=1e-6)


def _rotate(x: torch.Tensor, rot: torch.Tensor, pairs) -> torch.Tensor:
    x = x.clone()
    for a in pairs:
        x[..., a : a + 2] = x[..., a : a + 2] @ rot.T
    return x


@pytest.mark.parametrize("backbone", BACKBONES)
@pytest.mark.parametrize("state", ["noncausal", "causal", "v3", "v5", "v6"])
def test_rotating_the_world_leaves_q_unchanged(backbone, state):
    torch.manual_seed(2)
    m = DecisionModule(backbone=backbone, state=state).eval()
    robot, obst, mask, hist = _inputs(m, 2, 4)
    shift = 3  # a rotation by 3 heading steps maps the action set onto itself
    th = 2 * math.pi * shift / N_HEADINGS
    rot = torch.tensor([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])
    hist_r, i = [], 0
    for _ in m.spec.history_obs_lags:
        hist_r += [_rotate(hist[i], rot, (0, 2, 4)), _rotate(hist[i + 1], rot, (0, 2)), hist[i + 2]]
        i += 3
    for _ in m.spec.history_action_lags:
        hist_r.append(hist[i] @ rot.T)
        i += 1
    with torch.no_grad():
        q, _, _ = m(robot, obst, mask, *hist)
        q_r, _, _ = m(_rotate(robot, rot, (0, 2, 4)), _rotate(obst, rot, (0, 2)), mask, *hist_r)
    # action (heading j, speed s) in the original world is (j + shift, s) in the rotated one
    perm = [0] + [
        1 + ((j + shift) % N_HEADINGS) * N_SPEEDS + s for j in range(16) for s in range(5)
    ]
    assert torch.allclose(q_r[:, perm], q, atol=2e-5)


def test_onnx_export_runs_at_n_0_1_10(tmp_path):
    ort = pytest.importorskip("onnxruntime")
    torch.manual_seed(3)
    m = DecisionModule(backbone="lstm-rl", state="v6").eval()
    robot, obst, mask, hist = _inputs(m, 2, 4)
    dyn = {name: {0: "B"} for name in m.input_names + m.output_names}
    dyn["obstacles"] = dyn["obstacle_mask"] = {0: "B", 1: "N"}
    dyn["obstacles_lag1"] = dyn["obstacle_mask_lag1"] = {0: "B", 1: "M"}
    path = tmp_path / "m.onnx"
    torch.onnx.export(
        m,
        (robot, obst, mask, *hist),
        str(path),
        input_names=m.input_names,
        output_names=m.output_names,
        dynamic_axes=dyn,
        opset_version=17,
        dynamo=False,
    )
    sess = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    for n, mm in ((0, 0), (1, 2), (10, 3)):
        args = _inputs(m, 3, n, m=mm, seed=n)
        flat = [args[0], args[1], args[2], *args[3]]
        with torch.no_grad():
            q, action, vel = m(*flat)
        out = sess.run(None, {k: v.numpy() for k, v in zip(m.input_names, flat, strict=True)})
        np.testing.assert_allclose(out[0], q.numpy(), atol=1e-5)
        np.testing.assert_array_equal(out[1], action.numpy())
        np.testing.assert_allclose(out[2], vel.numpy(), atol=1e-6)
        # masked junk rows appended to both obstacle inputs change nothing in the graph either
        feed = {k: v.numpy() for k, v in zip(m.input_names, flat, strict=True)}
        for o_key, m_key in (
            ("obstacles", "obstacle_mask"),
            ("obstacles_lag1", "obstacle_mask_lag1"),
        ):
            junk = np.random.default_rng(n).normal(size=(3, 2, 5)).astype(np.float32) * 5
            feed[o_key] = np.concatenate([feed[o_key], junk], axis=1)
            feed[m_key] = np.concatenate([feed[m_key], np.zeros((3, 2), np.float32)], axis=1)
        padded = sess.run(None, feed)
        np.testing.assert_allclose(padded[0], out[0], atol=1e-6)
