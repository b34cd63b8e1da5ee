"""Paper Table 8's baselines as trainer options (docs/training.md, "Table 8 baselines: OREA and
iCaRL"): OREA's obstacle drops on the online input, iCaRL's REx penalty and its schedule."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from run_files import assert_same_run  # noqa: E402

from cdplan.train import DecisionModule, TrainConfig, preset, train  # noqa: E402
from cdplan.train.causal import CausalArrays  # noqa: E402
from cdplan.train.replay import ReplayMemory, prepare_raw, stack_raw  # noqa: E402
from cdplan.train.trainer import _Run, orea_drop_rows, real_rows, rex_penalty  # noqa: E402


def _states(n: int, lags: int, m: int, seed: int) -> list[CausalArrays]:
    """``n`` random causal states with 1..m real obstacles each (the same count in every lag)."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        robot = np.zeros((lags, 8), np.float32)
        robot[:, 2:4] = (0.0, 4.0)  # goal
        robot[:, 4:8] = (0.3, 1.0, 1.0, 0.0)  # radius, v_pref, velocity
        k = int(rng.integers(1, m + 1))
        obst = np.zeros((lags, m, 5), np.float32)
        obst[:, :k, :4] = rng.uniform(-3, 3, (lags, k, 4))
        obst[:, :k, 4] = 0.3
        mask = np.zeros((lags, m), np.float32)
        mask[:, :k] = 1.0
        out.append(CausalArrays(robot, obst, mask, np.zeros((1, 2), np.float32)))
    return out


@pytest.fixture(params=["lstm-rl", "sarl"])
def filled(request):
    module = DecisionModule(backbone=request.param, state="causal")
    mem = ReplayMemory(
        capacity=64, n_state_lags=2, n_action_lags=1, max_obstacles=6, track_order=True
    )
    states = _states(41, 2, 6, seed=3)
    mem.push_episode(states, [0.0] * 40, True, module.value)
    return module, mem, states


def test_dropping_rows_equals_removing_the_obstacles(filled):
    module, mem, states = filled
    pad_first = module.value.backbone != "sarl"
    b = mem.sample(32, torch.Generator().manual_seed(0))
    drop = torch.rand(32, 6, generator=torch.Generator().manual_seed(1)) < 0.4
    x = orea_drop_rows(b["x"], b["order"], drop, pad_first=pad_first)
    # the same states with the dropped obstacles' mask zeroed, prepared from scratch
    raw = stack_raw([states[int(i)] for i in b["index"]])
    raw["mask"] = raw["mask"] * (~drop).unsqueeze(1).float()
    expected = prepare_raw(module.value, raw)["x"]
    enc = module.value.encoder
    got, want = (enc.encode(v.flatten(0, 1)) for v in (x, expected))
    torch.testing.assert_close(got, want, rtol=0, atol=1e-6)
    # p = 0: nothing changes
    none = torch.zeros(32, 6, dtype=torch.bool)
    assert torch.equal(orea_drop_rows(b["x"], b["order"], none, pad_first=pad_first), b["x"])


def test_the_drop_rate_is_the_option_and_never_hits_a_padding_row(filled):
    module, mem, _ = filled
    pad_first = module.value.backbone != "sarl"
    gen = torch.Generator().manual_seed(7)
    real_before = real_after = 0
    for _ in range(50):
        b = mem.sample(100, gen)
        drop = torch.rand(100, 6, generator=gen) < 0.2
        x = orea_drop_rows(b["x"], b["order"], drop, pad_first=pad_first)
        before, after = real_rows(b["x"], pad_first=pad_first), real_rows(x, pad_first=pad_first)
        real_before += int(before.sum())
        real_after += int(after.sum())
        # padding rows of x are all-zero features: no padding row turned real or changed
        assert int(after.sum()) <= int(before.sum())
        assert torch.all(x[..., :13][~after] == 0)
    share = 1 - real_after / real_before
    assert share == pytest.approx(0.2, abs=0.02)


def test_orea_and_icarl_leave_the_loss_as_today_when_off():
    cfg = preset("smoke")
    run = _Run(cfg, Path("unused"), False)
    assert run.table8({"x": torch.zeros(2, 1, 3, 14)}, 100) is None  # no rex, x untouched
    assert cfg.icarl_weight_at(10**6) == 0.0


def test_the_icarl_weight_schedule():
    cfg = TrainConfig(
        icarl_penalty="rex", icarl_weight=2.0, icarl_warmup_episodes=100, icarl_ramp_episodes=50
    )
    assert [cfg.icarl_weight_at(e) for e in (0, 99, 100, 125, 150, 400)] == [
        0.0,
        0.0,
        0.0,
        1.0,
        2.0,
        2.0,
    ]
    assert TrainConfig(icarl_penalty="rex", icarl_weight=0.5).icarl_weight_at(0) == 0.5


def test_the_rex_penalty_on_a_hand_made_batch():
    sq = torch.tensor([1.0, 3.0, 4.0, 10.0, 20.0, 0.0])
    counts = torch.tensor([0, 3, 4, 6, 7, 10])  # groups 0-3, 4-6, 7+: means 2, 7, 10
    means = torch.tensor([2.0, 7.0, 10.0])
    want = ((means - means.mean()) ** 2).mean()
    assert rex_penalty(sq, counts).item() == pytest.approx(want.item())
    assert rex_penalty(sq[:2], counts[:2]).item() == 0.0  # one environment: no penalty


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("orea_drop", 1.0, "orea_drop: expected a value in [0, 1), got 1.0"),
        ("icarl_penalty", "irm", "icarl_penalty: expected 'none' or 'rex', got 'irm'"),
        ("icarl_weight", -1.0, "icarl_weight: expected a finite value >= 0, got -1.0"),
        ("icarl_ramp_episodes", -1, "icarl_ramp_episodes: expected >= 0, got -1"),
    ],
)
def test_invalid_options_are_refused(field, value, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        TrainConfig(**{field: value})


def test_a_run_with_both_resumes_exactly(tmp_path):
    # the drops draw from the run's generator and the memory keeps the obstacle orders: a run
    # stopped at a checkpoint and resumed equals an unbroken one
    cfg = preset(
        "smoke",
        rl_episodes=8,
        parallel_envs=2,
        checkpoint_every=4,
        orea_drop=0.3,
        icarl_penalty="rex",
        icarl_warmup_episodes=2,
        icarl_ramp_episodes=4,
        val_cases=0,
        final_val_cases=2,
    )
    unbroken = train(cfg, tmp_path / "unbroken")
    assert train(cfg, tmp_path / "resumed", stop_after=4) == {"stopped_at": 4}
    resumed = train(cfg, tmp_path / "resumed", resume=True)
    assert_same_run((tmp_path / "unbroken", unbroken), (tmp_path / "resumed", resumed))
