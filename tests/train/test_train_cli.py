"""``cdplan train``: options mirror the config, the smoke preset runs, errors are clear."""

from __future__ import annotations

import dataclasses
import json

import pytest

from cdplan.cli import build_parser, main
from cdplan.cli._train import _FIELDS
from cdplan.train import TrainConfig


def test_every_config_field_is_an_option_with_its_help():
    fields = {f.name: f for f in dataclasses.fields(TrainConfig)}
    listed = {name: (typ, doc) for name, typ, doc in _FIELDS}
    assert set(listed) | {"backbone", "state", "seed"} == set(fields)
    for name, (typ, doc) in listed.items():
        assert doc == fields[name].metadata["help"], name
        assert typ is type(fields[name].default), name


def test_choices_mirror_the_library():
    from cdplan.runtime import STATE_VARIANTS
    from cdplan.train import PRESETS
    from cdplan.train.backbones import BACKBONES

    actions = {
        a.dest: a for a in build_parser()._subparsers._group_actions[0].choices["train"]._actions
    }
    assert list(actions["preset"].choices) == list(PRESETS)
    assert set(actions["backbone"].choices) == set(BACKBONES)
    assert set(actions["state"].choices) == set(STATE_VARIANTS)


def test_help_explains_the_options(capsys):
    with pytest.raises(SystemExit):
        build_parser().parse_args(["train", "--help"])
    text = capsys.readouterr().out
    opts = ("--backbone", "--state", "--preset", "--seed", "--out", "--resume", "--rl-episodes")
    for opt in opts:
        assert opt in text


def test_smoke_run_and_refusal_to_overwrite(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["train", "--preset", "smoke", "--out", str(out), "--no-progress"]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert printed["validation"]["cases"] == 8
    assert (out / "summary.json").is_file() and (out / "checkpoint.pt").is_file()
    assert main(["train", "--preset", "smoke", "--out", str(out), "--no-progress"]) == 2
    assert "already holds a run; pass resume=True (--resume)" in capsys.readouterr().err
    ext = ["train", "--extend-from", str(out), "--out", str(tmp_path / "ext"), "--no-progress"]
    assert main(ext) == 2
    assert "--extend-from: expected --rl-episodes (the new total)" in capsys.readouterr().err
    assert main([*ext, "--rl-episodes", "24"]) == 0
    assert json.loads(capsys.readouterr().out)["validation"]["cases"] == 8
    summary = json.loads((tmp_path / "ext" / "summary.json").read_text())
    assert summary["episodes"] == 24 and summary["config"]["rl_episodes"] == 24


def test_bad_override_is_a_clear_error(tmp_path, capsys):
    args = ["train", "--preset", "smoke", "--out", str(tmp_path / "r"), "--obstacles-low", "4"]
    assert main([*args, "--obstacles-high", "2"]) == 2
    assert "obstacles: expected 0 <= obstacles_low <= obstacles_high" in capsys.readouterr().err
