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


def _packed_case(seed: int = 0):
    g = torch.Generator().manual_seed(seed)
    enc = LSTMEncoder()
    rows = torch.randn(40, 7, 13, generator=g)
    counts = torch.arange(40) % 8  # 0..7 real rows: every length, all-padding sequences too
    mask = (torch.arange(7)[None] < counts[:, None]).to(torch.float32)
    mask = mask[:, torch.randperm(7, generator=g)]  # real rows anywhere before sorting
    return enc, enc.prepare(rows * mask[..., None], mask)


def test_packed_encoding_equals_the_padded_one_with_its_gradients():
    enc, x = _packed_case()
    grads = {}
    for packed in (False, True):
        enc.packed = packed
        enc.zero_grad()
        out = enc.encode(x)
        out.pow(2).sum().backward()
        grads[packed] = (out.detach(), [p.grad.clone() for p in enc.lstm.parameters()])
    (a, ga), (b, gb) = grads[False], grads[True]
    torch.testing.assert_close(b, a, rtol=0, atol=1e-6)
    assert torch.equal(b[(x[:, :, -1] == 1).all(dim=1)], torch.zeros(5, 50))  # all padding: 0
    for u, v in zip(ga, gb, strict=True):
        torch.testing.assert_close(v, u, rtol=1e-5, atol=1e-5)


def test_packed_encoding_falls_back_when_padding_does_not_lead():
    enc, x = _packed_case(1)
    x = x.flip(1)  # padding last: not what prepare writes
    with torch.no_grad():
        enc.packed = False
        a = enc.encode(x)
        enc.packed = True
        assert torch.equal(enc.encode(x), a)


def test_packed_encoder_traces_the_padded_form():
    enc, x = _packed_case(2)
    enc.packed = True

    class Encode(torch.nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.enc = enc

        def forward(self, x: torch.Tensor) -> torch.Tensor:
            return self.enc.encode(x)

    traced = torch.jit.trace(Encode(), (x,))
    assert "pack" not in str(traced.graph).lower()
    torch.testing.assert_close(traced(x), enc.encode(x), rtol=0, atol=1e-6)
