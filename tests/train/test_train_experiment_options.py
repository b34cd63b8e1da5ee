"""The experiment options of TrainConfig (docs/training.md, "Experiments towards the fast
preset"): defaults leave every preset and the smoke run bit-for-bit as before; each option has
the effect it documents; each completes a smoke run through ``cdplan train``."""

from __future__ import annotations

import csv
import dataclasses
import hashlib
import json
import re
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from cdplan.cli import main  # noqa: E402
from cdplan.runtime import DEFAULT_REWARD, ModelSpec, RewardConstants, discount  # noqa: E402
from cdplan.train import DecisionModule, TrainConfig, extend, preset, train  # noqa: E402
from cdplan.train.replay import ReplayMemory  # noqa: E402
from cdplan.train.rollout import EpisodeResult, make_envs, next_obstacle_velocities  # noqa: E402
from cdplan.train.trainer import _Run  # noqa: E402

#: The new fields and their defaults (Algorithm 1 / the paper).
NEW_DEFAULTS = {
    "n_step": 1,
    "optimizer": "sgd",
    "rl_lr_final": 1.0,
    "progress_kappa": 0.0,
    "autocast_bf16": False,
    "oracle_lookahead": False,
    "lookahead_predictor": "",
    "orea_drop": 0.0,
    "icarl_penalty": "none",
    "icarl_weight": 1.0,
    "icarl_warmup_episodes": 0,
    "icarl_ramp_episodes": 0,
    "rl_lr_anneal_episodes": 0,
    "wall_points": 1,
    "wall_spacing": 0.25,
    "lstm_packing": False,
    "onnx_rollouts": False,
    "episode_workers": 1,
    "exploration_seeding": "run",
    "weight_average_episodes": 0,
}
#: The presets as they were before the experiment options existed (dumped from ``preset(name)
#: .to_dict()`` then).
OLD_PRESETS = json.loads(
    (Path(__file__).parent / "data" / "presets_before_experiment_options.json").read_text()
)
#: sha256 of the smoke run's final weights and of its log (wall times left out), per torch CPU
#: capability and CPU vendor (their float kernels differ, so do the bits): AVX512 on Intel
#: recorded on the reference machine before the options were added, AVX2 on AMD recorded in
#: session 9 from the same code (whose Intel AVX512 hashes still matched), AVX512 on AMD (an
#: EPYC with AVX-512 but no AMX) recorded in session 21, where the code of session 19 and of
#: session 21 gave the same hashes. torch 2.13.0+cpu.
SMOKE_TORCH = "2.13.0+cpu"
SMOKE_HASHES = {
    ("AVX512", "GenuineIntel"): (
        "c8fd2b3c4db87424b2c38e8b366a2018fc3b5900036165688a150a3f86b509b9",
        "84579200c9804c8c48c4906c0b9e55c4173d6df732f551c3456b3ae6aac66a10",
    ),
    ("AVX2", "AuthenticAMD"): (
        "32a8e63063fdbc85c18f2ccc4a70646c196d2761b9628ddb23758a66bade762c",
        "2cb8cf17709b4ede070e28eb012547a82b29a4e315f32cc2cf588f475f7ae210",
    ),
    ("AVX512", "AuthenticAMD"): (
        "c8097c601cc8dfe2fefb9604930d7e1fb77b97dff26eefecd6920b51bdfcba8b",
        "c48c4a5938c3f267f32a1c72cfcdb6b48c1e7769ee222b854fcf09915b874dde",
    ),
}


def _cpu_key() -> tuple[str, str]:
    vendor = "unknown"
    cpuinfo = Path("/proc/cpuinfo")
    if cpuinfo.exists():
        for line in cpuinfo.read_text().splitlines():
            if line.startswith("vendor_id"):
                vendor = line.split(":", 1)[1].strip()
                break
    return torch.backends.cpu.get_cpu_capability(), vendor


@pytest.mark.parametrize("name", sorted(OLD_PRESETS))
def test_presets_are_unchanged(name):
    assert preset(name).to_dict() == {**OLD_PRESETS[name], **NEW_DEFAULTS}


def test_fast_preset_is_paper_plus_its_documented_changes():
    from cdplan.train import PRESETS

    paper, fast = preset("paper").to_dict(), preset("fast").to_dict()
    assert {k: v for k, v in fast.items() if v != paper[k]} == PRESETS["fast"]
    assert fast["epsilon_decay"] * fast["rl_episodes"] == pytest.approx(800)  # paper's 800


def _weights_hash(run) -> str:
    state = torch.load(run / "model.pt", weights_only=True)["value_state"]
    h = hashlib.sha256()
    for k in sorted(state):
        h.update(k.encode())
        h.update(state[k].numpy().tobytes())
    return h.hexdigest()


def _log_hash(run) -> str:
    with open(run / "log.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    for r in rows:
        r.pop("wall_time")
    return hashlib.sha256(repr(rows).encode()).hexdigest()


def test_the_smoke_run_is_bit_for_bit_as_before(tmp_path):
    if torch.__version__ != SMOKE_TORCH:
        pytest.skip(f"the hashes were recorded with torch {SMOKE_TORCH}")
    key = _cpu_key()
    if key not in SMOKE_HASHES:
        pytest.skip(f"no hashes recorded for CPU capability and vendor {key}")
    train(preset("smoke"), tmp_path)
    assert (_weights_hash(tmp_path), _log_hash(tmp_path)) == SMOKE_HASHES[key]
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["module"]["reward"] == DEFAULT_REWARD.to_dict()  # no progress_kappa key


# -- n-step targets -------------------------------------------------------------------------------
def _memory(capacity: int) -> tuple[ReplayMemory, list]:
    module = DecisionModule(backbone="lstm-rl", state="noncausal")
    mem = ReplayMemory(capacity=capacity, n_state_lags=1, n_action_lags=0, max_obstacles=1)
    return mem, module


def _episode(n: int):
    from cdplan.train.causal import CausalArrays

    out = []
    for k in range(n + 1):
        robot = np.zeros((1, 8), np.float32)
        robot[0, :2] = k
        robot[0, 6:] = (1.0, 0.3)
        out.append(
            CausalArrays(
                robot,
                np.zeros((1, 1, 5), np.float32),
                np.zeros((1, 1), np.float32),
                np.zeros((0, 2), np.float32),
            )
        )
    return out


@pytest.mark.parametrize("terminal", [True, False])
def test_n_step_target_on_a_hand_made_episode(terminal):
    mem, module = _memory(16)
    idx = mem.push_episode(_episode(4), [1.0, 2.0, 3.0, 4.0], terminal, module.value)
    mem.target_value[idx] = torch.tensor([10.0, 20.0, 30.0, 40.0])  # V_target(C_1..C_4)
    g = torch.full((4,), 0.5)
    boot = 0.0 if terminal else 1.0  # a stored timeout is bootstrapped from V_target(C_4)
    y2 = mem.n_step_targets(idx, 2, g)
    expected2 = [1 + 0.5 * 2 + 0.25 * 20, 2 + 0.5 * 3 + 0.25 * 30, 3 + 0.5 * 4 + boot * 0.25 * 40]
    expected2.append(4 + boot * 0.5 * 40)
    torch.testing.assert_close(y2, torch.tensor(expected2), rtol=0, atol=1e-6)
    # n = 1 is Algorithm 1's target; n larger than the episode is its (discounted) return
    one = mem.reward[idx] + (1 - mem.done[idx]) * g * mem.target_value[idx]
    torch.testing.assert_close(mem.n_step_targets(idx, 1, g), one, rtol=0, atol=0)
    ret0 = 1 + 0.5 * 2 + 0.25 * 3 + 0.125 * 4 + boot * 0.0625 * 40
    assert mem.n_step_targets(idx[:1], 10, g[:1]).item() == pytest.approx(ret0, abs=1e-6)


def test_n_step_targets_follow_an_episode_across_the_ring_end():
    mem, module = _memory(5)
    mem.push_episode(_episode(3), [0.0, 0.0, 0.0], True, module.value)  # slots 0..2
    idx = mem.push_episode(_episode(3), [1.0, 2.0, 3.0], True, module.value)  # slots 3, 4, 0
    assert idx.tolist() == [3, 4, 0]
    assert mem.steps_left[idx].tolist() == [3, 2, 1]
    y = mem.n_step_targets(idx, 3, torch.full((3,), 0.5))
    torch.testing.assert_close(y, torch.tensor([1 + 1 + 0.75, 2 + 1.5, 3.0]), rtol=0, atol=1e-6)
    with pytest.raises(ValueError, match=re.escape("n_step: expected >= 1, got 0")):
        mem.n_step_targets(idx, 0, torch.ones(3))


def test_replay_round_trip_keeps_steps_left_and_old_checkpoints_load():
    mem, module = _memory(8)
    mem.push_episode(_episode(3), [1.0, 2.0, 3.0], True, module.value)
    state = mem.state_dict()
    again, _ = _memory(8)
    again.load_state_dict(state)
    assert again.steps_left[:3].tolist() == [3, 2, 1]
    del state["steps_left"]  # a checkpoint from before n-step targets: one-step only
    again.load_state_dict(state)
    assert again.steps_left[:3].tolist() == [1, 1, 1]


# -- progress term --------------------------------------------------------------------------------
def test_reward_constants_progress_term_and_spec_compatibility():
    assert "progress_kappa" not in DEFAULT_REWARD.to_dict()
    assert RewardConstants.from_dict(DEFAULT_REWARD.to_dict()) == DEFAULT_REWARD
    shaped = RewardConstants(progress_kappa=0.5)
    assert shaped.to_dict()["progress_kappa"] == 0.5
    assert RewardConstants.from_dict(shaped.to_dict()) == shaped
    # F = g Phi(s') - Phi(s), Phi = -kappa d: moving 1 m closer from 5 m with g = 0.9
    assert shaped.progress(5.0, 4.0, 0.9) == pytest.approx(0.5 * (5.0 - 0.9 * 4.0))
    with pytest.raises(
        ValueError,
        match=re.escape("reward: field 'progress_kappa' expected a value >= 0, got -1.0"),
    ):
        RewardConstants(progress_kappa=-1.0)


def test_format_2_spec_without_kappa_loads_with_kappa_0(model_dir):
    onnx = pytest.importorskip("onnx")
    from cdplan.runtime import METADATA_KEY

    model = onnx.load(str(model_dir / "causal.onnx"))
    (entry,) = [p for p in model.metadata_props if p.key == METADATA_KEY]
    d = json.loads(entry.value)
    assert d["format_version"] == 2 and "progress_kappa" not in d["reward"]
    assert ModelSpec.from_dict(d).reward.progress_kappa == 0.0
    d["reward"]["progress_kappa"] = 0.25
    assert ModelSpec.from_dict(d).reward.progress_kappa == 0.25


def _scene(b: int = 3, n: int = 4, seed: int = 0):
    g = torch.Generator().manual_seed(seed)
    robot = torch.rand(b, 8, generator=g) * 6 - 3
    robot[:, 6], robot[:, 7] = 1.0, 0.3
    obstacles = torch.rand(b, n, 5, generator=g) * 6 - 3
    obstacles[..., 4] = 0.3
    return robot, obstacles, torch.ones(b, n)


def test_look_ahead_adds_the_progress_term():
    torch.manual_seed(0)
    plain = DecisionModule(backbone="lstm-rl", state="noncausal").eval()
    shaped = DecisionModule(
        backbone="lstm-rl", state="noncausal", reward=RewardConstants(progress_kappa=0.5)
    ).eval()
    shaped.load_state_dict(plain.state_dict())
    robot, obstacles, mask = _scene()
    with torch.no_grad():
        q0, q1 = plain(robot, obstacles, mask)[0], shaped(robot, obstacles, mask)[0]
    pos = robot[:, None, :2] + plain.action_velocities(robot) * plain.dt
    d_next = torch.linalg.norm(pos - robot[:, None, 4:6], dim=-1)
    d_now = torch.linalg.norm(robot[:, :2] - robot[:, 4:6], dim=-1, keepdim=True)
    g = discount(plain.gamma, plain.dt, robot[:, 6:7])
    torch.testing.assert_close(q1 - q0, 0.5 * (d_now - g * d_next), rtol=0, atol=1e-5)


def test_td_rewards_add_the_same_progress_term(tmp_path):
    run = _Run(preset("smoke", progress_kappa=0.5), tmp_path, progress=False)
    ep = EpisodeResult(0, [], [0.0, 1.0], "success", 0.5, 0, 1.2, goal_distances=[2.0, 1.5, 0.1])
    g = discount(0.9, 0.25, 1.2)
    assert run.td_rewards(ep) == pytest.approx([0.5 * (2.0 - g * 1.5), 1 + 0.5 * (1.5 - g * 0.1)])
    assert run.module.reward.progress_kappa == 0.5
    plain = _Run(preset("smoke"), tmp_path / "p", progress=False)
    assert plain.td_rewards(ep) is ep.rewards and plain.module.reward == DEFAULT_REWARD


# -- optimizer, autocast ------------------------------------------------------------------------
def test_optimizer_choice(tmp_path):
    sgd = _Run(preset("smoke"), tmp_path / "s", progress=False).optimizer
    assert type(sgd) is torch.optim.SGD and sgd.defaults["momentum"] == 0.9
    adam = _Run(preset("smoke", optimizer="adam"), tmp_path / "a", progress=False).optimizer
    assert type(adam) is torch.optim.Adam and adam.defaults["lr"] == 0.001


def test_rl_learning_rate_anneals_linearly_to_its_final_fraction(tmp_path):
    cfg = preset("smoke", optimizer="adam", rl_lr_final=0.1)
    assert [cfg.rl_lr_at(e) for e in (0, 15)] == [0.001, pytest.approx(0.0001)]
    assert cfg.rl_lr_at(5) == pytest.approx(0.001 * (1 - 0.9 * 5 / 15))
    assert preset("smoke").rl_lr_at(15) == 0.001  # constant: the paper
    train(cfg, tmp_path)
    state = torch.load(tmp_path / "checkpoint.pt", weights_only=False)
    # the last group (episodes 12..15 of 16, 4 parallel envs) ran at the rate of episode 12
    assert state["optimizer"]["param_groups"][0]["lr"] == pytest.approx(cfg.rl_lr_at(12))


def test_an_extended_annealed_run_keeps_its_anneal_then_holds_the_final_rate(tmp_path):
    cfg = preset("smoke", optimizer="adam", rl_lr_final=0.1)
    longer = cfg.extended(32)
    assert longer.rl_lr_anneal_episodes == 16
    assert [longer.rl_lr_at(e) for e in range(16)] == [cfg.rl_lr_at(e) for e in range(16)]
    assert longer.rl_lr_at(16) == longer.rl_lr_at(31) == pytest.approx(0.0001)
    assert longer.extended(64).rl_lr_anneal_episodes == 16  # the span survives a second extension
    assert preset("smoke").extended(32).rl_lr_anneal_episodes == 0  # constant rate: nothing to keep
    train(cfg, tmp_path / "short")
    extend(tmp_path / "short", tmp_path / "ext", 32)
    train(longer, tmp_path / "ext", resume=True)
    train(longer, tmp_path / "unbroken")
    assert _weights_hash(tmp_path / "ext") == _weights_hash(tmp_path / "unbroken")


def _needs_bf16_lstm():
    from cdplan.train.trainer import bf16_lstm_supported

    if not bf16_lstm_supported():
        pytest.skip("this CPU runs no LSTM in bf16 (no AVX512-BF16 / AMX)")


def test_bf16_autocast_on_a_cpu_without_bf16_is_a_clear_error(tmp_path, monkeypatch):
    import cdplan.train.trainer as trainer

    monkeypatch.setattr(trainer, "bf16_lstm_supported", lambda: False)
    with pytest.raises(ValueError, match=r"autocast_bf16: this CPU cannot run the lstm-rl LSTM"):
        train(preset("smoke", autocast_bf16=True), tmp_path / "run")
    assert not (tmp_path / "run" / "log.csv").exists()
    train(preset("smoke", autocast_bf16=True, backbone="sarl", rl_episodes=2), tmp_path / "sarl")


def test_bf16_autocast_runs_the_forward_in_bf16_close_to_fp32(tmp_path):
    from cdplan.train.replay import prepare_raw, prepared_value_input
    from cdplan.train.trainer import sgd_autocast

    _needs_bf16_lstm()

    run = _Run(preset("smoke"), tmp_path, progress=False)
    g = torch.Generator().manual_seed(0)
    raw = {
        "robot": torch.rand(64, 2, 8, generator=g) * 4,
        "obstacles": torch.rand(64, 2, 3, 5, generator=g) * 4,
        "mask": torch.ones(64, 2, 3),
        "actions": torch.rand(64, 1, 2, generator=g),
    }
    raw["robot"][..., 6], raw["robot"][..., 7] = 1.0, 0.3
    prep = prepare_raw(run.value, raw)
    with torch.no_grad():
        fp32 = run.value.evaluate(*prepared_value_input(prep))
        with sgd_autocast(True):
            bf16 = run.value.evaluate(*prepared_value_input(prep))
    assert fp32.dtype == torch.float32 and bf16.dtype == torch.bfloat16
    err = (bf16.float() - fp32).abs().max().item()
    assert 0 < err < 0.02 * max(fp32.abs().max().item(), 1.0)


# -- oracle look-ahead ---------------------------------------------------------------------------
def test_next_obstacle_velocities_are_the_simulators_next_ones():
    from cdplan.runtime import as_observation
    from cdplan.sim import make_cases

    cfg = preset("smoke", obstacles_low=3, obstacles_high=3)
    (env,) = make_envs(cfg, 1)
    (case,) = make_cases(cfg.scenario, 1, (3, 3), "train", 0)
    env.reset(options={"case": case})
    for _ in range(3):
        peek = next_obstacle_velocities([env], cfg.max_obstacles)
        o, *_ = env.step(np.array([0.3, 0.0]))
        got = as_observation(o).obstacles[:, 2:4]
        np.testing.assert_allclose(peek[0].numpy(), got, rtol=0, atol=1e-6)


def test_oracle_velocities_change_only_the_propagation():
    torch.manual_seed(0)
    module = DecisionModule(backbone="lstm-rl", state="causal").eval()
    robot, obstacles, mask = _scene()
    with torch.no_grad():
        base = module(robot, obstacles, mask)[0]
        same = module.decide(robot, obstacles, mask, next_obstacle_velocity=obstacles[..., 2:4])
        other = module.decide(
            robot, obstacles, mask, next_obstacle_velocity=obstacles[..., 2:4] * -1.0
        )
    torch.testing.assert_close(same[0], base, rtol=0, atol=0)
    assert not torch.allclose(other[0], base)
    with pytest.raises(ValueError, match=re.escape("expected shape [3, 4, 2], got [3, 2]")):
        module.decide(robot, obstacles, mask, next_obstacle_velocity=torch.zeros(3, 2))


# -- config validation and smoke runs through the CLI --------------------------------------------
@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"optimizer": "rmsprop"}, "optimizer: expected 'sgd' or 'adam', got 'rmsprop'"),
        ({"progress_kappa": -0.1}, "progress_kappa: expected a finite value >= 0, got -0.1"),
        ({"n_step": 0}, "n_step: expected > 0, got 0"),
        ({"rl_lr_final": 1.5}, "rl_lr_final: expected a value in [0, 1], got 1.5"),
        ({"rl_lr_anneal_episodes": -1}, "rl_lr_anneal_episodes: expected >= 0, got -1"),
    ],
)
def test_bad_option_values(change, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        TrainConfig(**change)


@pytest.mark.parametrize(
    "options",
    [
        ["--n-step", "4"],
        ["--n-step", "5", "--timeout-episodes", "store"],
        ["--target-update", "4"],
        ["--optimizer", "adam"],
        ["--optimizer", "adam", "--rl-lr-final", "0.1"],
        ["--progress-kappa", "0.1"],
        ["--batches-per-episode", "1", "--batch-size", "128"],
        ["--autocast-bf16"],
        ["--il-episodes", "16", "--il-epochs", "3"],
        ["--oracle-lookahead"],
    ],
)
def test_smoke_run_with_each_option(tmp_path, capsys, options):
    if "--autocast-bf16" in options:
        _needs_bf16_lstm()
    out = tmp_path / "run"
    assert main(["train", "--preset", "smoke", *options, "--out", str(out), "--no-progress"]) == 0
    assert json.loads(capsys.readouterr().out)["validation"]["cases"] == 8
    summary = json.loads((out / "summary.json").read_text())
    assert summary["episodes"] == 16
    config = summary["config"]
    for flag, value in zip(options, [*options[1:], None], strict=True):
        if flag.startswith("--") and value is not None and not value.startswith("--"):
            assert str(config[flag[2:].replace("-", "_")]) == value
    if "--progress-kappa" in options:
        assert summary["module"]["reward"]["progress_kappa"] == 0.1


def _experiments_tool():
    import importlib.util

    root = Path(__file__).resolve().parents[2]
    spec_file = importlib.util.spec_from_file_location(
        "train_experiments", root / "tools" / "train_experiments.py"
    )
    tool = importlib.util.module_from_spec(spec_file)
    spec_file.loader.exec_module(tool)
    return tool


def test_the_experiment_grid_spec_parses_and_sets_each_option():
    from cdplan.sweep.spec import parse_spec

    tool = _experiments_tool()
    kw = {"seeds": None, "states": None, "out": None, "jobs": None, "eval_cases": None}
    full = parse_spec(tool.spec_data(tool.DEFAULT_SPEC, base=None, **kw))
    assert len(full.cells) == 66
    configs = {(c.preset, c.state, c.seed): c.config for c in full.cells}
    paper = preset("paper", val_every=250)
    assert configs[("baseline", "causal", 0)] == paper
    assert configs[("bf16", "noncausal", 1)] == paper.replace(
        state="noncausal", seed=1, autocast_bf16=True
    )
    assert configs[("nstep4", "causal", 2)] == paper.replace(seed=2, n_step=4)
    small = parse_spec(tool.spec_data(tool.DEFAULT_SPEC, base="smoke", **{**kw, "seeds": [0]}))
    assert len(small.cells) == 22
    assert {(c.preset, c.state): c.config for c in small.cells}[("oracle", "causal")] == preset(
        "smoke", oracle_lookahead=True
    )


#: The fast-base experiment grid: preset -> the one field it changes in `fast` (none: baseline).
FAST_EXPERIMENTS = {
    "baseline": {},
    "sgd": {"optimizer": "sgd"},
    "drop": {"timeout_episodes": "drop"},
    "nstep4": {"n_step": 4},
    "progress": {"progress_kappa": 0.1},
    "oracle": {"oracle_lookahead": True},
    "imitation3000": {"il_episodes": 3000},
    "target25": {"target_update": 25},
    "batches100": {"batches_per_episode": 100},
}


def test_the_fast_experiment_grid_changes_one_field_of_fast_per_row():
    from cdplan.sweep.spec import parse_spec

    tool = _experiments_tool()
    path = tool.ROOT / "examples" / "sweeps" / "fast_experiments.toml"
    kw = {"seeds": None, "states": None, "out": None, "jobs": None, "eval_cases": None}
    spec = parse_spec(tool.spec_data(path, **kw))
    assert len(spec.cells) == 9 * 2 * 3
    # the grid keeps the padded LSTM kernel of its first cells (speed only: see the spec) and
    # fast's exploration and validations as they were run ([train] of the spec)
    fast = preset(
        "fast",
        lstm_packing=False,
        exploration_seeding="run",
        val_every=500,
        rl_episodes=2500,
        epsilon_decay=0.32,
        rl_lr_anneal_episodes=0,
    )
    for cell in spec.cells:
        expected = fast.replace(state=cell.state, seed=cell.seed, **FAST_EXPERIMENTS[cell.preset])
        assert cell.config == expected, cell.id
        changed = {
            k for k, v in dataclasses.asdict(cell.config).items() if v != getattr(fast, k)
        } - {"state", "seed"}
        assert changed == set(FAST_EXPERIMENTS[cell.preset]), cell.id


def test_experiment_summary_intervals_and_paired_difference_from_baseline():
    tool = _experiments_tool()
    inf = float("inf")
    F = tool.Final
    finals = {
        ("sgd", "causal"): [F(1, 0.90, 600.0, 0.91, 12.0), F(0, 0.80, 660.0)],
        ("baseline", "causal"): [
            F(0, 0.95, 540.0, 0.96, 11.0, 0.2, [1.0, 1.25, 1.5]),
            F(1, 0.97, 600.0, 0.98, 12.0, 0.3, [inf, inf, 2.0]),
            F(2, 0.99, 480.0, 0.97, 13.0, 0.4, [1.0, 1.0, inf]),
        ],
        ("baseline", "noncausal"): [F(0, 0.93, 420.0)],
    }
    rows = tool.summarize(finals, ["baseline", "sgd"])
    assert [(r["preset"], r["state"]) for r in rows] == [
        ("baseline", "causal"),
        ("sgd", "causal"),
        ("baseline", "noncausal"),
    ]
    base, sgd, single = rows
    assert base["seeds"] == "0 1 2"
    assert base["val_success_mean"] == pytest.approx(0.97)
    # t-interval of (0.95, 0.97, 0.99): 0.97 +- t_{0.975,2} * 0.02 / sqrt(3)
    assert base["val_success_ci95"] == "[0.920, 1.020]"
    assert base["val_minus_baseline"] is None
    assert base["wall_time_min_mean"] == pytest.approx(9.0)
    assert base["test_success_per_seed"] == "0.960 0.980 0.970"
    assert base["test_nav_time_s_mean"] == pytest.approx(12.0)
    assert base["test_reward_mean"] == pytest.approx(0.3)
    assert base["open8_arrived"] == "3/3 1/3 2/3"
    assert base["open8_median_ratio"] == "1.25 inf 1.00"
    # paired by seed: (0.80 - 0.95 + 0.90 - 0.97) / 2
    assert sgd["val_minus_baseline"] == pytest.approx(-0.11)
    assert sgd["val_success_per_seed"] == "0.800 0.900"
    assert sgd["test_success_mean"] == pytest.approx(0.91)
    assert sgd["open8_arrived"] == ""
    assert single["val_success_ci95"] == ""  # one seed: no spread over seeds


def test_open_space_ratios_of_a_model_are_cached_beside_it(tmp_path):
    import shutil

    from cdplan.runtime import bundled_model_path

    tool = _experiments_tool()
    model = tmp_path / "model.onnx"
    shutil.copy(bundled_model_path("lstm-rl"), model)
    ratios = tool.open_space_ratios(model)
    assert len(ratios) == 9
    assert all(1.0 <= r < 1.5 for r in ratios)  # the bundled planner drives nearly straight
    assert (tmp_path / "open_space_8m.json").is_file()
    assert tool.open_space_ratios(model) == ratios
    model.unlink()  # a cell restored without its graph still has the cached numbers
    assert tool._cached_open_space(tmp_path / tool.OPEN_SPACE_CACHE) == ratios


def test_mean_curve_averages_the_episodes_every_seed_validated_at():
    tool = _experiments_tool()
    runs = [
        [(0, 1.0, 0.4), (500, 3.0, 0.8), (1000, 5.0, 0.9)],
        [(500, 4.0, 0.6), (0, 2.0, 0.2)],  # unfinished, unordered
    ]
    xs, ys = tool.mean_curve(runs)
    assert xs == pytest.approx([1.5, 3.5])
    assert ys == pytest.approx([0.3, 0.7])


# -- LSTM packing (speed only) --------------------------------------------------------------------
def test_a_packed_smoke_run_trains_and_exports(tmp_path):
    from cdplan.train import PRESETS

    assert PRESETS["fast"]["lstm_packing"] is True and preset("paper").lstm_packing is False
    cfg = preset("smoke", lstm_packing=True, rl_episodes=8)
    train(cfg, tmp_path)
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["config"]["lstm_packing"] is True
    assert 0.0 <= summary["validation"]["success_rate"] <= 1.0
