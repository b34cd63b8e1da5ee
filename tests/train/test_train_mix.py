"""Training on the scenario mix (docs/training.md, "Training on the mix"): the config and its
presets, the seeded per-case draw, mixed lockstep groups, a smoke run that resumes equal to an
unbroken one, and the export's goal range."""

from __future__ import annotations

import json
import math
import re
from collections import Counter

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from run_files import KILLABLE_RUN, assert_same_run, train_killed_after_row  # noqa: E402

from cdplan.train import DecisionModule, TrainConfig, preset, train  # noqa: E402
from cdplan.train.config import DEFAULT_MIX, SMOKE_MIX, parse_mix  # noqa: E402
from cdplan.train.mix import case_time_limit, draw_entry, mix_rows, training_cases  # noqa: E402
from cdplan.train.rollout import make_envs, run_group  # noqa: E402

# Mixed groups of 4, checkpoints every 4 episodes: the kill lands between two of them.
CFG = preset(
    "mix-smoke", **KILLABLE_RUN, il_epochs=2, checkpoint_every=4, val_cases=4, final_val_cases=4
)


# -- config ----------------------------------------------------------------------------------
def test_mix_presets_and_their_distribution():
    cfg = preset("mix")
    assert cfg.scenario == "mix" and cfg.scenario_mix == DEFAULT_MIX
    # the fast preset's settings, 8000 episodes, epsilon over the first 800, anneal over 4000,
    # exploration and validations as the mix runs were made
    assert cfg == preset(
        "fast",
        rl_episodes=8000,
        epsilon_decay=0.1,
        rl_lr_anneal_episodes=4000,
        scenario="mix",
        exploration_seeding="run",
        val_every=500,
    )
    assert math.isclose(sum(w for _n, w, _lo, _hi in DEFAULT_MIX), 1.1)
    assert ("open", 0.10, 0, 0) in DEFAULT_MIX  # empty space on its own
    assert {n for n, *_ in DEFAULT_MIX} == {
        "circle-crossing",
        "square-crossing",
        "open",
        "pillars",
        "corridor",
        "doorway",
    }
    assert max(hi for *_, hi in DEFAULT_MIX) == 20 and ("open", 0.15, 0, 10) in DEFAULT_MIX
    assert cfg.max_obstacles == 20  # circle-crossing 20; pillars 10 + 6; corridor 10 + 2 walls
    assert preset("mix-smoke").scenario_mix == SMOKE_MIX
    assert preset("mix-smoke").max_obstacles == mix_rows(SMOKE_MIX) == 9  # pillars 3 + 6
    # an empty mix with scenario mix is the default one (stored explicitly)
    assert preset("smoke", scenario="mix").scenario_mix == DEFAULT_MIX
    assert preset("paper").scenario_mix == ()
    assert "scenario_mix" not in preset("paper").to_dict()  # non-mix configs read as before


def test_mix_config_round_trips_and_parses():
    cfg = preset("mix")
    assert TrainConfig.from_dict(json.loads(json.dumps(cfg.to_dict()))) == cfg
    text = "circle-crossing:0.7:1-10,open:0.3:0"
    assert parse_mix(text) == (("circle-crossing", 0.7, 1, 10), ("open", 0.3, 0, 0))
    message = "expected entries like circle-crossing:0.3:1-10 separated by commas, got 'open:1'"
    with pytest.raises(ValueError, match=re.escape(message)):
        parse_mix("circle-crossing:0.7:1-10,open:1")


def test_cdplan_train_takes_a_mix(tmp_path, capsys, monkeypatch):
    from cdplan.cli import main

    class Handed(Exception):  # the config `cdplan train` hands to cdplan.train.train
        pass

    def fake_train(cfg, out, *, resume, progress):
        raise Handed(cfg)

    monkeypatch.setattr("cdplan.train.train", fake_train)

    def config(*extra: str) -> TrainConfig:
        argv = ["train", "--out", str(tmp_path / "r"), "--preset", "smoke", "--scenario", "mix"]
        with pytest.raises(Handed) as handed:
            main([*argv, *extra])
        return handed.value.args[0]

    got = config("--scenario-mix", "open:1:0-2,doorway:3:1-4").scenario_mix
    assert got == (("open", 1.0, 0, 2), ("doorway", 3.0, 1, 4))
    assert config().scenario_mix == DEFAULT_MIX
    with pytest.raises(SystemExit):
        config("--scenario-mix", "open")
    assert "argument --scenario-mix: expected entries like" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        (
            {"scenario_mix": (("open", 1.0, 0, 3),)},
            "scenario_mix: expected none unless scenario is 'mix', got 1 entries with scenario "
            "'circle-crossing'",
        ),
        (
            {"scenario": "mix", "scenario_mix": (("lava", 1.0, 0, 3),)},
            "scenario_mix: expected families of ['circle-crossing', 'square-crossing', "
            "'long-route', 'open', 'pillars', 'corridor', 'doorway'], got 'lava'",
        ),
        (
            {"scenario": "mix", "scenario_mix": (("open", 0.0, 0, 3),)},
            "scenario_mix: expected weights finite and > 0, got 0.0",
        ),
        (
            {"scenario": "mix", "scenario_mix": (("open", 1.0, 4, 3),)},
            "scenario_mix: expected counts 0 <= low <= high, got 4..3 (open)",
        ),
        (
            {"scenario": "mix", "scenario_mix": (("open", 1.0, 3),)},
            "scenario_mix: expected entries (family, weight, low, high), got ('open', 1.0, 3)",
        ),
    ],
)
def test_bad_mixes_are_refused(changes, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        preset("smoke", **changes)


# -- the draw ----------------------------------------------------------------------------------
def test_the_draw_is_seeded_and_follows_the_weights():
    n = 2000
    draws = [draw_entry(DEFAULT_MIX, 0, "train", i) for i in range(n)]
    assert draws == [draw_entry(DEFAULT_MIX, 0, "train", i) for i in range(n)]
    assert draws != [draw_entry(DEFAULT_MIX, 1, "train", i) for i in range(n)]
    assert draws[:50] != [draw_entry(DEFAULT_MIX, 0, "val", i) for i in range(50)]
    # each (family, count) is drawn with the summed probability of the entries that hold it
    # (weight share / counts in the entry's range; open 0 is in two entries)
    total = sum(w for _m, w, _lo, _hi in DEFAULT_MIX)
    expected: Counter[tuple[str, int]] = Counter()
    for m, w, lo, hi in DEFAULT_MIX:
        for c in range(lo, hi + 1):
            expected[(m, c)] += w / total / (hi - lo + 1)
    got = Counter(draws)
    assert set(got) <= set(expected)
    for key in {("open", 0)} | {(m, lo) for m, _w, lo, _hi in DEFAULT_MIX}:
        q = expected[key]
        assert abs(got[key] - n * q) < 5 * math.sqrt(n * q * (1 - q)), (key, got[key])
    by_family = Counter(m for m, _c in draws)
    for family in {m for m, *_ in DEFAULT_MIX}:
        q = sum(p for (m, _c), p in expected.items() if m == family)
        assert abs(by_family[family] - n * q) < 5 * math.sqrt(n * q * (1 - q)), family
    counts = {c for name, c in draws if name == "open"}
    assert counts == set(range(0, 11))  # empty open space included


def test_training_cases_are_the_draw_and_independent_of_the_slice():
    cfg = preset("mix")
    cases = training_cases(cfg, "train", 0, 12)
    assert cases[5:9] == training_cases(cfg, "train", 5, 4)
    assert [(c.scenario, c.n_obstacles) for c in cases] == [
        draw_entry(cfg.scenario_mix, cfg.seed, "train", i) for i in range(12)
    ]
    assert [c.origin for c in cases] == [
        {"seed": 0, "split": "train", "index": i} for i in range(12)
    ]
    # not a mix: the config's scenario and range, as before
    paper = preset("paper")
    from cdplan.sim import make_cases

    assert training_cases(paper, "val", 3, 2) == make_cases(
        "circle-crossing", 2, (1, 10), "val", 0, start=3
    )


def test_time_limits_follow_the_family_rule():
    cfg = preset("mix")
    cases = {c.scenario: c for c in training_cases(cfg, "train", 0, 40)}
    assert case_time_limit(cfg, cases["circle-crossing"]) == 25.0
    c = cases["corridor"]
    route = float(np.hypot(*np.subtract(c.robot_goal, c.robot_start)))
    assert case_time_limit(cfg, c) == pytest.approx(25.0 + 1.5 * route / c.robot_v_pref)
    assert case_time_limit(cfg.replace(time_limit=12.0), c) == pytest.approx(
        12.0 + 1.5 * route / c.robot_v_pref
    )


# -- rollouts ----------------------------------------------------------------------------------
def _mixed_group(cfg: TrainConfig, n: int) -> list:
    """The first ``n`` train cases of distinct families (walls, pillars and the arena)."""
    seen: dict[str, object] = {}
    for c in training_cases(cfg, "train", 0, 60):
        seen.setdefault(c.scenario, c)
    want = ("doorway", "pillars", "circle-crossing", "corridor", "open", "square-crossing")
    return [seen[name] for name in want[:n]]


def test_a_lockstep_group_mixes_families():
    cfg = CFG.replace(time_limit=4.0)  # short episodes: most time out
    cases = _mixed_group(cfg, 4)
    envs = make_envs(cfg, 4)
    torch.manual_seed(0)
    module = DecisionModule(backbone=cfg.backbone, state=cfg.state, dt=cfg.time_step)
    results = run_group(envs, cases, range(4), cfg, module=module)
    rows = cfg.max_obstacles
    for case, r in zip(cases, results, strict=True):
        assert {s.obstacles.shape[1] for s in r.states} == {rows}
        first = r.states[0].mask[0]
        # pedestrians, pillars, then one nearest-point row per wall
        assert first.sum() == case.n_obstacles + case.n_pillars + len(case.walls)
        if r.outcome == "timeout":
            limit = case_time_limit(cfg, case)
            # the env ends the first step that starts at or past limit - 1
            dt = cfg.time_step
            assert limit - 1 + dt - 1e-9 <= r.time < limit - 1 + 2 * dt
    demos = run_group(envs, cases, range(4), cfg, demonstrator="orca")
    assert [r.case_index for r in demos] == [0, 1, 2, 3]


def test_wall_points_give_each_wall_k_rows_in_the_states_and_the_decisions():
    cfg = CFG.replace(time_limit=2.0, wall_points=3, wall_spacing=0.4)
    assert cfg.max_obstacles == mix_rows(SMOKE_MIX, wall_points=3) == 9  # pillars 3 + 6 still
    assert preset("mix", wall_points=5).max_obstacles == 20  # corridor: 10 + 5 x 2
    walled = [c for c in training_cases(cfg, "train", 0, 40) if c.walls][:2]
    assert walled, "the smoke mix draws corridor or doorway cases"
    envs = make_envs(cfg, 2)
    torch.manual_seed(0)
    module = DecisionModule(backbone=cfg.backbone, state=cfg.state, wall_rows=cfg.wall_rows)
    results = run_group(envs, walled, range(len(walled)), cfg, module=module)
    for case, r in zip(walled, results, strict=True):
        first = r.states[0]
        assert first.mask[0].sum() == case.n_obstacles + case.n_pillars + 3 * len(case.walls)
        rows = first.obstacles[0, case.n_obstacles + case.n_pillars :][: 3 * len(case.walls)]
        gaps = np.hypot(*np.diff(rows[:3, :2], axis=0).T)  # along the first wall, 0.4 m apart
        assert np.all((gaps < 0.4 + 1e-5) & (gaps >= 0.0))


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"wall_points": 2}, "wall_points: expected an odd integer >= 1, got 2"),
        ({"wall_points": 1.5}, "wall_points: expected an odd integer >= 1, got 1.5"),
        ({"wall_spacing": 0.0}, "wall_spacing: expected a finite number > 0 (m), got 0.0"),
    ],
)
def test_bad_wall_rows_options_are_refused(change, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        preset("mix-smoke", **change)


# -- a run -------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def unbroken(tmp_path_factory):
    out = tmp_path_factory.mktemp("mix_unbroken")
    return out, train(CFG, out)


def test_a_mix_run_completes_on_mixed_groups(unbroken):
    out, summary = unbroken
    assert summary["episodes"] == CFG.rl_episodes and summary["validation"]["cases"] == 4
    groups = [training_cases(CFG, "train", s, 4) for s in (4, 8)]  # the two RL groups
    assert all(len({c.scenario for c in g}) > 1 for g in groups)
    written = json.loads((out / "summary.json").read_text())
    assert written["config"]["scenario_mix"] == [list(e) for e in SMOKE_MIX]


def test_a_killed_mix_run_resumes_equal_to_an_unbroken_one(unbroken, tmp_path, monkeypatch):
    run = tmp_path / "killed"
    train_killed_after_row(monkeypatch, CFG, run, "rl", 8)  # past the checkpoint at episode 4
    assert_same_run(unbroken, (run, train(CFG, run, resume=True)))


def test_the_export_records_the_mix_goal_range(unbroken, tmp_path):
    from cdplan.runtime import Planner
    from exporters import export_run, training_goal_range

    out, _ = unbroken
    export_run(out, tmp_path / "m.onnx", samples=8)
    spec = Planner.load(tmp_path / "m.onnx").spec
    per_family = [
        training_goal_range({"scenario": n, "obstacles": [lo, hi]}) for n, _w, lo, hi in SMOKE_MIX
    ]
    assert spec.goal_range_m == pytest.approx(max(per_family))
    assert 8.0 < spec.goal_range_m <= 20.0  # open's routes reach 20 m
    assert spec.training["scenario"] == "mix"
    assert spec.obstacle_range_m is None  # the default: no obstacle range


def test_the_export_measures_the_obstacle_range_on_request(unbroken, tmp_path):
    from cdplan.runtime import Planner
    from exporters import export_run, training_obstacle_range

    out, _ = unbroken
    report = export_run(out, tmp_path / "m.onnx", samples=8, obstacle_range="auto")
    spec = Planner.load(tmp_path / "m.onnx").spec
    assert spec.obstacle_range_m == report["obstacle_range_m"] > 0
    assert spec.obstacle_range_m == training_obstacle_range(spec.training)  # deterministic
    export_run(out, tmp_path / "m7.onnx", samples=8, obstacle_range=7.5)
    assert Planner.load(tmp_path / "m7.onnx").spec.obstacle_range_m == 7.5
    assert training_obstacle_range({}) is None  # no recorded scenario: no range
    with pytest.raises(ValueError, match=re.escape("obstacle_range: expected None, 'auto' or")):
        export_run(out, tmp_path / "x.onnx", obstacle_range="far")
