"""``cdplan train``: options mirror the config, the smoke preset runs, errors are clear."""

from __future__ import annotations

import dataclasses
import json
import re

import pytest

from cdplan.cli import build_parser, main
from cdplan.train import PRESETS, TrainConfig


def _train_parser():
    return build_parser()._subparsers._group_actions[0].choices["train"]


def test_every_config_field_is_a_generated_option():
    actions = {a.dest: a for a in _train_parser()._actions}
    for f in dataclasses.fields(TrainConfig):
        action = actions[f.name]
        flag = "--" + f.name.replace("_", "-")
        # booleans are --flag / --no-flag (cdplan/cli/_dataclass_args.py)
        negated = ["--no-" + flag[2:]] if f.type in (bool, "bool") else []
        assert action.option_strings == [flag, *negated]
        assert action.help.startswith(f.metadata["help"].replace("%", "%%")), f.name
        if "choices" in f.metadata:
            assert list(action.choices) == list(f.metadata["choices"]), f.name
    assert list(actions["preset"].choices) == list(PRESETS)


def test_unset_options_take_the_preset_value_and_given_ones_override(tmp_path, monkeypatch):
    # The config ``cdplan train`` hands to cdplan.train.train; the stand-in stops before training.
    class Handed(Exception):
        pass

    def fake_train(cfg, out, *, resume, progress):
        raise Handed(cfg)

    monkeypatch.setattr("cdplan.train.train", fake_train)
    argv = ["train", "--out", str(tmp_path / "r"), "--preset", "smoke", "--rl-episodes", "5"]
    with pytest.raises(Handed) as handed:
        main(argv)
    assert handed.value.args == (TrainConfig(**{**PRESETS["smoke"], "rl_episodes": 5}),)


def test_without_preset_cdplan_train_runs_the_fast_preset(tmp_path, monkeypatch, capsys):
    class Handed(Exception):
        pass

    def fake_train(cfg, out, *, resume, progress):
        raise Handed(cfg)

    monkeypatch.setattr("cdplan.train.train", fake_train)
    with pytest.raises(Handed) as handed:
        main(["train", "--out", str(tmp_path / "r"), "--seed", "2"])
    assert handed.value.args == (TrainConfig(**{**PRESETS["fast"], "seed": 2}),)
    # the help shows the fast preset's values and the paper's beside each one it changes
    with pytest.raises(SystemExit):
        build_parser().parse_args(["train", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "(default: fast)" in text
    assert "(default: adam; paper: sgd)" in text
    assert "(default: store; paper: drop)" in text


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
    assert capsys.readouterr().err == (
        "cdplan train: error: obstacles: expected 0 <= obstacles_low <= obstacles_high, got 4..2\n"
    )


def test_resume_on_a_truncated_checkpoint_is_a_clear_error(tmp_path, capsys):
    out = tmp_path / "run"
    out.mkdir()
    (out / "checkpoint.pt").write_bytes(b"PK\x03\x04 truncated zip")
    argv = ["train", "--preset", "smoke", "--out", str(out), "--resume", "--no-progress"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err == (
        f"cdplan train: error: resume: {str(out / 'checkpoint.pt')!r} is not a cdplan checkpoint "
        "or model file (truncated, or another format; torch.load failed with RuntimeError)\n"
    )


def test_load_payload_names_the_file_and_field(tmp_path):
    from cdplan.train.checkpoint import load_payload

    path = tmp_path / "notes.pt"
    path.write_text("not a checkpoint\n" * 10)
    with pytest.raises(ValueError, match=re.escape(f"source: {str(path)!r} is not a cdplan")):
        load_payload(path, what="source")
