"""``cdplan eval`` and ``cdplan reproduce``: outputs and input errors."""

from __future__ import annotations

import csv
import re

import pytest

from cdplan.cli import build_parser, main


def _run(argv):
    args = build_parser().parse_args(argv)
    from importlib import import_module

    return import_module(f"cdplan.cli._{args.command}").run(args)


def test_eval_json_keys_and_breakdown(tmp_path, planner_files, summary_keys, cli_json):
    out, table = tmp_path / "e.json", tmp_path / "e.csv"
    res = cli_json(
        [
            *("eval", "orca", f"c={planner_files['causal']}"),
            *("--cases", "3", "--obstacles", "1,4", "--jobs", "1"),
            *("--json", str(out), "--csv", str(table), "--no-progress", "--bootstrap", "200"),
        ],
        out,
    )
    assert set(res["models"]) == {"orca", "c"}
    for m in res["models"].values():
        assert summary_keys <= set(m)
        assert {"spec", "settings", "by_obstacles", "sets", "ci95"} <= set(m)
        assert m["cases"] == 6 and len(m["episodes"]) == 6
        assert set(m["by_obstacles"]) == {"1", "4"}
        assert m["by_obstacles"]["4"]["cases"] == 3
        assert [e["case_index"] for e in m["episodes"]] == [0, 1, 2, 3, 4, 5]
        seeds = m["settings"]["seeds"]["test"]
        assert [(s["split"], s["case_indices"]) for s in seeds] == [
            ("test", [0, 3]),
            ("test", [3, 6]),
        ]
    assert res["models"]["orca"]["spec"] is None
    assert res["models"]["c"]["spec"]["state"]["name"] == "causal"
    rows = list(csv.DictReader(table.open()))
    assert {(r["model"], r["set"], r["obstacles"]) for r in rows} >= {
        ("orca", "1", "all"),
        ("orca", "4", "4"),
        ("c", "1", "1"),
    }


@pytest.mark.parametrize(
    ("argv", "match"),
    [
        (["--attack", "0.5"], "--attack: expected P,DELTA"),
        (["--attack", "150%,1"], "--attack: expected P,DELTA"),
        (["--obstacles", "a-b"], "--obstacles: expected a count like 5"),
        (["--obstacles", "4-2"], "--obstacles: expected a count like 5"),
        (["--cases", "0"], "--cases: expected >= 1, got 0"),
        (["--jobs", "0"], "--jobs: expected >= 1, got 0"),
    ],
)
def test_eval_cli_errors(argv, match):
    with pytest.raises(ValueError, match=re.escape(match)):
        _run(["eval", "orca", *argv])


def test_eval_cli_error_exit_code(capsys):
    assert main(["eval", "orca", "--attack", "x"]) == 2
    assert "--attack: expected P,DELTA" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("argv", "match"),
    [
        (["table1", "--seeds", "0,x"], "--seeds: expected a comma list of integers"),
        (["table1", "--seeds", "1,1"], "--seeds: expected distinct integers >= 0"),
        (["table1", "--sizes", "0,100"], "--sizes: expected sizes >= 1"),
        (["table3", "--cases", "0"], "--cases: expected >= 1, got 0"),
    ],
)
def test_reproduce_cli_errors(argv, match):
    with pytest.raises(ValueError, match=re.escape(match)):
        _run(["reproduce", *argv])


def test_reproduce_missing_runs_lists_commands(tmp_path):
    with pytest.raises(ValueError, match=re.escape("training runs not available")) as err:
        _run(["reproduce", "table3", "--runs", str(tmp_path), "--seeds", "0"])
    assert "paper-lstm-rl-causal-s0" in str(err.value)
    assert "cdplan train --backbone lstm-rl --state causal" in str(err.value)
