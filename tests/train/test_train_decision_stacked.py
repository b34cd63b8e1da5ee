"""The decision module's stacked fast path equals the per-lag reference (lookahead + V)."""

from __future__ import annotations

import pytest
import torch
from decision_reference import lookahead

from cdplan.runtime import STATE_VARIANTS
from cdplan.train import DecisionModule
from cdplan.train.backbones import BACKBONES, LSTMEncoder

STATES = sorted(STATE_VARIANTS)


def _inputs(m: DecisionModule, batch: int, n: int, seed: int = 0):
    g = torch.Generator().manual_seed(seed)

    def robot():
        r = torch.rand(batch, 8, generator=g) * 8.0 - 4.0
        r[:, 6] = 1.0
        r[:, 7] = 0.3
        return r

    def obst(k):
        o = torch.rand(batch, k, 5, generator=g) * 8.0 - 4.0
        o[..., 4] = 0.3
        mask = torch.ones(batch, k)
        if k > 1:
            mask[0, -1] = 0.0  # a padded row in the batch
        return o, mask

    hist = []
    for _ in m.spec.history_obs_lags:
        hist += [robot(), *obst(n)]
    hist += [torch.rand(batch, 2, generator=g) - 0.5 for _ in m.spec.history_action_lags]
    return (robot(), *obst(n), *hist)


@pytest.mark.parametrize("backbone", BACKBONES)
@pytest.mark.parametrize("state", STATES)
@pytest.mark.parametrize("n", [0, 3])
def test_forward_equals_per_lag_reference(backbone, state, n):
    torch.manual_seed(3)
    m = DecisionModule(backbone=backbone, state=state).eval()
    args = _inputs(m, 3, n)
    with torch.no_grad():
        q, action, velocity = m(*args)
        states, acts, vel, reward, groups = lookahead(m, *args)
        v = m.value(states, acts, groups)
        ref = reward + torch.pow(m.gamma, m.dt * args[0][:, 6:7]) * v
    assert torch.allclose(q, ref, atol=1e-6, rtol=0)
    assert torch.equal(action, torch.argmax(ref, dim=1))
    assert torch.equal(velocity, vel[torch.arange(3), action])


def test_drop_pad_row_keeps_the_encoding():
    torch.manual_seed(0)
    enc = LSTMEncoder()
    rows = torch.randn(4, 5, 13)
    mask = torch.tensor(
        [[1, 1, 0, 1, 0], [1, 1, 1, 1, 0], [0, 0, 0, 0, 0], [0, 1, 1, 1, 1]], dtype=torch.float32
    )
    rows = rows * mask[..., None]
    full = enc.prepare(rows, mask)
    short = enc.prepare(rows, mask, drop_pad_row=True)
    assert short.shape == (4, 4, 14)
    assert torch.equal(short, full[:, 1:])
    with torch.no_grad():
        assert torch.equal(enc.encode(short), enc.encode(full))
    one = enc.prepare(rows[:, :1] * 0.0, mask[:, :1] * 0.0, drop_pad_row=True)
    assert one.shape == (4, 1, 14)  # the pad row alone is kept (N = 0 scene)
