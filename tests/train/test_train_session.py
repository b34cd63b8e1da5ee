"""The trainer's onnxruntime decision (``onnx_rollouts``) decides as the torch module does."""

from __future__ import annotations

import re

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("gymnasium")

from cdplan.runtime import as_observation, pack_inputs  # noqa: E402
from cdplan.train import DecisionModule  # noqa: E402
from cdplan.train.causal import history_buffer  # noqa: E402
from cdplan.train.config import PRESETS, SPEED_ONLY_FIELDS, preset  # noqa: E402
from cdplan.train.rollout import _decide, make_envs, run_group  # noqa: E402
from cdplan.train.session import SessionDecision  # noqa: E402
from cdplan.train.tracing import example_inputs  # noqa: E402
from cdplan.train.trainer import training_cases  # noqa: E402


def _feed(module: DecisionModule, batch: int, rows: int, seed: int) -> dict[str, np.ndarray]:
    args = example_inputs(module.spec, batch=batch, rows=rows, seed=seed)
    return {n: a.numpy() for n, a in zip(module.input_names, args, strict=True)}


def _torch_velocity(module: DecisionModule, feed: dict[str, np.ndarray]) -> np.ndarray:
    with torch.no_grad():
        return module(*(torch.from_numpy(x) for x in feed.values()))[2].numpy()


@pytest.mark.parametrize(
    ("backbone", "state"),
    [("lstm-rl", "causal"), ("lstm-rl", "noncausal"), ("sarl", "v5"), ("crit-lstm", "v6")],
)
def test_the_session_decides_as_the_module_for_any_batch_and_row_count(backbone, state):
    torch.manual_seed(0)
    module = DecisionModule(backbone=backbone, state=state).eval()
    session = SessionDecision(module, threads=1)
    for batch, rows, seed in [(1, 1, 0), (5, 4, 1), (8, 10, 2)]:
        feed = _feed(module, batch, rows, seed)
        got = session.velocities(feed)
        assert got.shape == (batch, 2) and got.dtype == np.float32
        np.testing.assert_allclose(got, _torch_velocity(module, feed), atol=1e-6)


def test_the_session_follows_the_weights_an_optimizer_changes_in_place():
    torch.manual_seed(0)
    module = DecisionModule(backbone="lstm-rl", state="causal").eval()
    session = SessionDecision(module, threads=1)
    feed = _feed(module, 16, 6, 3)
    before = session.velocities(feed)
    opt = torch.optim.SGD(module.value.parameters(), lr=0.5)
    for _ in range(3):  # large steps so the greedy choices change
        opt.zero_grad()
        module.value.head[-1].bias.sum().backward()
        for p in module.value.parameters():
            p.grad = torch.randn_like(p)
        opt.step()
        module.reapply_constraints()
    after = session.velocities(feed)
    np.testing.assert_allclose(after, _torch_velocity(module, feed), atol=1e-6)
    assert not np.array_equal(before, after)


def test_threads_must_be_a_positive_integer():
    module = DecisionModule(backbone="lstm-rl", state="noncausal")
    for bad in (0, 1.5, True):
        with pytest.raises(
            ValueError, match=re.escape(f"threads: expected an integer >= 1, got {bad!r}")
        ):
            SessionDecision(module, threads=bad)


def _started_episodes(seed: int, split: str, n: int):
    """A causal module, its session and ``n`` smoke episodes reset on ``split`` cases."""
    torch.manual_seed(seed)
    module = DecisionModule(backbone="lstm-rl", state="causal").eval()
    cfg = preset("smoke", state="causal")
    envs = make_envs(cfg, n)
    cases = training_cases(cfg, split, 0, n)
    pairs = zip(envs, cases, strict=True)
    obs = [as_observation(env.reset(options={"case": c})[0]) for env, c in pairs]
    bufs = [history_buffer(module.spec) for _ in range(n)]
    return module, SessionDecision(module, threads=1), cfg, envs, cases, obs, bufs


def test_the_oracle_look_ahead_is_never_given_to_the_session():
    module, session, cfg, envs, cases, obs, bufs = _started_episodes(0, "train", 2)
    for o, b in zip(obs, bufs, strict=True):
        b.begin(o)
    nxt = torch.zeros(2, cfg.max_obstacles, 2)
    with pytest.raises(ValueError, match="session: the graph has no oracle look-ahead"):
        _decide(module, obs, bufs, cfg.max_obstacles, nxt, session=session)
    # run_group decides oracle episodes in torch even when it has a session
    results = run_group(
        envs, cases, [0, 1], cfg, module=module, record=False, oracle=True, session=session
    )
    assert len(results) == 2


def test_lockstep_episodes_through_the_session_match_torch_tick_by_tick():
    module, session, cfg, envs, _, obs, bufs = _started_episodes(1, "val", 3)
    for _tick in range(10):
        for o, b in zip(obs, bufs, strict=True):
            b.begin(o)
        feed = pack_inputs(module.spec, obs, histories=bufs, rows=cfg.max_obstacles)
        vel = _decide(module, obs, bufs, cfg.max_obstacles, session=session)
        np.testing.assert_allclose(vel, _torch_velocity(module, feed), atol=1e-6)
        if any(env.outcome is not None for env in envs):
            break
        for i, env in enumerate(envs):
            o, *_ = env.step(vel[i])
            bufs[i].push(obs[i], env.robot_vel)
            obs[i] = as_observation(o)


def test_onnx_rollouts_is_a_speed_only_option_of_fast_not_of_paper():
    assert "onnx_rollouts" in SPEED_ONLY_FIELDS
    assert PRESETS["fast"]["onnx_rollouts"] is True and PRESETS["mix"]["onnx_rollouts"] is True
    assert preset("paper").onnx_rollouts is False and preset("long").onnx_rollouts is False
