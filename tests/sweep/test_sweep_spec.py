"""Sweep spec parsing: the grid, cell ids and configs, and every error naming its key."""

from __future__ import annotations

import copy
import re
from pathlib import Path

import pytest

from cdplan._scenarios import SCENARIOS
from cdplan.sweep.runner import tasks_for
from cdplan.sweep.spec import load_spec, parse_spec
from cdplan.train.config import PRESETS, TrainConfig


def test_grid_expands_in_axis_order_with_readable_ids(spec_data, tmp_path):
    spec = parse_spec(spec_data)
    ids = [c.id for c in spec.cells]
    assert ids == [
        "lstm-rl-noncausal-circle-crossing-s0-fast",
        "lstm-rl-noncausal-circle-crossing-s1-fast",
        "lstm-rl-causal-circle-crossing-s0-fast",
        "lstm-rl-causal-circle-crossing-s1-fast",
        "sarl-noncausal-circle-crossing-s0-fast",
        "sarl-noncausal-circle-crossing-s1-fast",
        "sarl-causal-circle-crossing-s0-fast",
        "sarl-causal-circle-crossing-s1-fast",
    ]
    assert [c.run_dir for c in spec.cells] == [tmp_path / "out" / "runs" / i for i in ids]
    cell = spec.cells[3]
    # built-in base preset < [train] < [presets.NAME] < grid axes; torch threads from [sweep]
    assert cell.config == TrainConfig(
        **{**PRESETS["smoke"], "il_episodes": 4, "rl_episodes": 8},
        backbone="lstm-rl",
        state="causal",
        scenario="circle-crossing",
        seed=1,
        torch_threads=1,
    )
    assert cell.group == ("lstm-rl", "causal", "circle-crossing", "fast")
    assert spec.eval.metrics == ("success_rate", "nav_time")
    assert spec.backend == "local" and spec.jobs == 2
    assert spec.export_samples == 1000


def test_built_in_presets_and_defaults(spec_data):
    data = {"grid": {**spec_data["grid"], "preset": ["smoke", "paper"]}}
    spec = parse_spec(data, name="mine")
    assert spec.name == "mine" and spec.out == Path("sweeps/mine").absolute()
    assert spec.cells[0].config == TrainConfig(
        **PRESETS["smoke"], backbone="lstm-rl", state="noncausal", seed=0
    )
    assert spec.cells[1].id.endswith("-s0-paper") and spec.cells[1].config.rl_episodes == 2000
    assert spec.eval.to_dict() == {
        "scenario": "circle-crossing",
        "cases": 500,
        "obstacles": "1-10",
        "split": "test",
        "seed": 0,
        "attack": None,
        "bootstrap": 2000,
        "metrics": ["success_rate", "collision_rate", "timeout_rate", "nav_time", "reward"],
    }


def test_replace_rebuilds_cells(spec_data, tmp_path):
    spec = parse_spec(spec_data).replace(out=tmp_path / "other", torch_threads=2, backend="ray")
    assert spec.cells[0].run_dir == tmp_path / "other" / "runs" / spec.cells[0].id
    assert spec.cells[0].config.torch_threads == 2 and spec.backend == "ray"


def test_load_spec_reads_toml(tmp_path):
    path = tmp_path / "table7.toml"
    path.write_text(
        '[grid]\nbackbone = ["lstm-rl"]\nstate = ["v1", "v2"]\nscenario = ["square-crossing"]\n'
        'seed = [3]\npreset = ["smoke"]\n[eval]\nobstacles = 5\n'
    )
    spec = load_spec(path)
    assert spec.name == "table7"
    assert [c.id for c in spec.cells] == [
        "lstm-rl-v1-square-crossing-s3-smoke",
        "lstm-rl-v2-square-crossing-s3-smoke",
    ]
    assert spec.eval.obstacles == "5"


def _error(spec_data, path: str, value, message: str) -> None:
    data = copy.deepcopy(spec_data)
    *tables, key = path.split(".")
    d = data
    for t in tables:
        d = d.setdefault(t, {})
    if value is KeyError:
        del d[key]
    else:
        d[key] = value
    with pytest.raises(ValueError, match=f"^{re.escape(message)}$"):
        parse_spec(data)


@pytest.mark.parametrize(
    ("path", "value", "message"),
    [
        (
            "train.rl_episode",
            5,
            "train: 'rl_episode' is not a TrainConfig field (did you mean 'rl_episodes'?); "
            "see `cdplan train --help`",
        ),
        ("train.seed", 3, "train: 'seed' is a grid axis; set it in [grid] seed"),
        ("train.torch_threads", 2, "train: set torch threads per cell in [sweep] torch_threads"),
        ("train.rl_episodes", "500", "train.rl_episodes: expected an integer, got '500'"),
        ("train.gamma", True, "train.gamma: expected a number, got True"),
        (
            "train.epsilon_start",
            2,
            "cell lstm-rl-noncausal-circle-crossing-s0-fast: epsilon_start: expected a value in "
            "[0, 1], got 2.0",
        ),
        (
            "presets.fast.rl_episods",
            1,
            "presets.fast: 'rl_episods' is not a TrainConfig field (did you mean "
            "'rl_episodes'?); see `cdplan train --help`",
        ),
        (
            "presets.fast.base",
            "rapid",
            f"presets.fast.base: expected one of {sorted(PRESETS)}, got 'rapid'",
        ),
        (
            "grid.preset",
            ["slow"],
            f"grid.preset: 'slow' is neither a built-in preset {sorted(PRESETS)} nor a "
            "[presets.NAME] table of the spec",
        ),
        (
            "grid.state",
            ["causal", "causal"],
            "grid.state: each value may appear once, got ['causal'] twice",
        ),
        ("grid.state", [], "grid.state: expected a non-empty list, got []"),
        ("grid.state", KeyError, "grid: missing 'state' (a list, e.g. state = [...])"),
        (
            "grid.backbone",
            ["lstm"],
            "grid.backbone: expected values in ['lstm-rl', 'sarl', 'crit-lstm'], got 'lstm'",
        ),
        (
            "grid.scenario",
            ["circle"],
            f"grid.scenario: expected values in {list(SCENARIOS)}, got 'circle'",
        ),
        ("grid.seed", [0, -1], "grid.seed: expected seeds >= 0, got -1"),
        ("grid.seed", ["0"], "grid.seed: expected an integer, got '0'"),
        (
            "grid.seeds",
            [0],
            "grid: unknown key 'seeds' (did you mean 'seed'?); expected keys: backbone, "
            "preset, scenario, seed, state",
        ),
        ("sweep.backend", "slurm", "sweep.backend: expected one of ['local', 'ray'], got 'slurm'"),
        ("sweep.jobs", 0, "sweep.jobs: expected >= 1, got 0"),
        ("sweep.name", "a/b", "sweep.name: expected a non-empty name without '/', got 'a/b'"),
        ("export.samples", 0, "export.samples: expected >= 1, got 0"),
        (
            "eval.split",
            "val",
            "eval.split: expected 'test' (disjoint from the training and validation cases), "
            "got 'val'",
        ),
        (
            "eval.metrics",
            ["success"],
            "eval.metrics: expected a non-empty list of ['success_rate', 'collision_rate', "
            "'timeout_rate', 'nav_time', 'reward', 'failure_rate'], got ['success']",
        ),
        ("eval.cases", 0, "eval.cases: expected >= 1, got 0"),
        (
            "eval.obstacles",
            [1, 10],
            "eval.obstacles: expected a count (5) or a string like '1-10' or '1,2,3', got [1, 10]",
        ),
        (
            "eval.obstacles",
            "1-",
            "eval.obstacles: expected a count like 5, a range like 1-10 or a comma list of "
            "them (1,2,3 or 1-4,6-13), got '1-'",
        ),
        (
            "eval.scenario",
            "circle",
            f"eval.scenario: expected one of {[*SCENARIOS, 'training']}, got 'circle'",
        ),
        (
            "eval.attack",
            "0.1",
            "eval.attack: expected P,DELTA with P the attack probability in [0, 1] (or a "
            "percentage like 10%) and DELTA >= 0 the attack radius in m, e.g. 0.1,0.5; got "
            "'0.1'",
        ),
    ],
)
def test_errors_name_the_key(spec_data, path, value, message):
    _error(spec_data, path, value, message)


def test_unknown_table_and_missing_grid(spec_data):
    with pytest.raises(ValueError, match=re.escape("spec: unknown key 'evaluation'")):
        parse_spec({**spec_data, "evaluation": {}})
    data = {k: v for k, v in spec_data.items() if k != "grid"}
    with pytest.raises(
        ValueError, match=re.escape("spec: missing the [grid] table (lists backbone, state, ...)")
    ):
        parse_spec(data)


def test_load_spec_errors(tmp_path):
    with pytest.raises(ValueError, match=re.escape(f"SPEC: no such file {str(tmp_path / 'x')!r}")):
        load_spec(tmp_path / "x")
    bad = tmp_path / "bad.toml"
    bad.write_text("[grid\n")
    with pytest.raises(ValueError, match=re.escape(f"SPEC: {str(bad)!r} is not valid TOML: ")):
        load_spec(bad)


def test_eval_on_the_training_scenario(spec_data):
    grid = {**spec_data["grid"], "scenario": ["circle-crossing", "square-crossing"]}
    spec = parse_spec({**spec_data, "grid": grid, "eval": {"scenario": "training", "cases": 7}})
    tasks = tasks_for(spec)
    for t in tasks:
        (test,) = t.eval.test_sets(t.cell.scenario)
        assert test.scenario == t.cell.scenario and test.cases == 7
    assert {t.cell.scenario for t in tasks} == {"circle-crossing", "square-crossing"}
    assert spec.eval.to_dict()["scenario"] == "training"
    with pytest.raises(ValueError, match=re.escape("eval.scenario: 'training' needs the cell's")):
        spec.eval.test_sets()


EXAMPLES = Path(__file__).parents[2] / "examples" / "sweeps"


def test_the_example_spec_parses():
    spec = load_spec(EXAMPLES / "table7.toml")
    assert spec.name == "table7" and len(spec.cells) == 21
    assert spec.cells[0].id == "lstm-rl-causal-circle-crossing-s0-fast"
    # the fast preset as the table's cells were run ([train] of the spec pins it)
    as_run = {
        **PRESETS["fast"],
        "exploration_seeding": "run",
        "val_every": 500,
        "rl_episodes": 2500,
        "epsilon_decay": 0.32,
        "rl_lr_anneal_episodes": 0,
    }
    assert spec.cells[0].config == TrainConfig(**as_run, state="causal", seed=0)


def test_the_table6_and_table8_specs_parse():
    t6 = load_spec(EXAMPLES / "table6.toml")
    assert len(t6.cells) == 36 and t6.eval.scenario == "training" and t6.eval.cases == 1500
    assert {c.backbone for c in t6.cells} == {"sarl", "crit-lstm", "lstm-rl"}
    assert {c.scenario for c in t6.cells} == {"circle-crossing", "square-crossing"}
    t8 = load_spec(EXAMPLES / "table8.toml")
    assert len(t8.cells) == 12 and {c.preset for c in t8.cells} == {"orea", "icarl"}
    assert all(c.config.orea_drop == 0.2 for c in t8.cells if c.preset == "orea")
