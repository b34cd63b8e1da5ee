"""``cdplan eval --suite``: the suite definition, its metrics and the command end to end."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

from cdplan._scenarios import SCENARIOS
from cdplan.cli import main
from cdplan.eval import suites
from cdplan.eval.suites import BLOCK_CASES, ENTRY_KEYS, SuiteEntry, suite_sets
from cdplan.eval.summary import suite_metrics

TINY = (
    SuiteEntry(label="circle 2", scenario="circle-crossing", obstacles=2, block=0, cases=3),
    SuiteEntry(label="nowhere", scenario="no-such-family", obstacles=1, block=1),
    SuiteEntry(label="square 1-3", scenario="square-crossing", obstacles=(1, 3), block=7, cases=3),
)
SKIP_NOTE = (
    "suite tiny: skipping 'nowhere': scenario 'no-such-family' is not registered "
    f"(registered: {', '.join(SCENARIOS)})"
)


def test_world_suite_definition():
    entries = suites.suite_entries("world")
    assert len({e.label for e in entries}) == len(entries)
    assert len({e.block for e in entries}) == len(entries)
    sets, notes = suite_sets("world", cases=7, seed=3, scenarios=("circle-crossing",))
    assert [s.label for s in sets] == ["circle 1-10", "circle 5", "crowd 11-20"]
    assert [s.start for s in sets] == [0, BLOCK_CASES, 3 * BLOCK_CASES]
    assert {(s.cases, s.seed) for s in sets} == {(7, 3)}
    assert len(notes) == len(entries) - 3
    assert notes[0] == (
        "suite world: skipping 'square 1-10': scenario 'square-crossing' is not registered "
        "(registered: circle-crossing)"
    )


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda: suites.suite_entries("wrld"), "--suite: expected one of ['world'], got 'wrld'"),
        (
            lambda: suite_sets("world", cases=BLOCK_CASES + 1),
            f"--cases: expected 1 to {BLOCK_CASES} with --suite, got {BLOCK_CASES + 1}",
        ),
        (
            lambda: SuiteEntry(label="x", scenario="open", obstacles=0, block=-1),
            "block: expected >= 0, got -1",
        ),
    ],
)
def test_suite_errors(call, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        call()


def test_duplicate_blocks_are_refused(monkeypatch):
    twice = (TINY[0], SuiteEntry(label="other", scenario="circle-crossing", obstacles=1, block=0))
    monkeypatch.setitem(suites.SUITES, "twice", twice)
    with pytest.raises(
        ValueError, match=re.escape("suite 'twice': each entry needs its own block, got [0] twice")
    ):
        suite_sets("twice")


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--suite", "wrld"], "--suite: expected one of ['world'], got 'wrld'"),
        (["--suite", "world", "--obstacles", "5"], "--obstacles: not with --suite (each suite "),
        (["--suite", "world", "--csv", "x.csv"], "--csv: not with --suite (each suite entry "),
        (["--suite", "world", "--attack-seed", "0"], "--attack-seed: not with --suite (each "),
        (["--suite", "world", "--scenario", "circle-crossing"], "--scenario: not with --suite "),
        (["--markdown", "x.md"], "--markdown: only with --suite"),
    ],
)
def test_cli_suite_input_errors(argv, message, capsys):
    assert main(["eval", "straight", "--no-progress", *argv]) == 2
    assert capsys.readouterr().err.startswith(f"cdplan eval: error: {message}")


def test_suite_metrics_by_hand():
    recs = [
        {"outcome": "success", "time": 10.0, "straight_distance": 8.0, "v_pref": 1.0},
        {"outcome": "success", "time": 16.0, "straight_distance": 8.0, "v_pref": 2.0},
        {"outcome": "timeout", "time": 25.0, "straight_distance": 8.0, "v_pref": 1.0},
        {"outcome": "success", "time": 9.0},  # a record from before the straight-line fields
    ]
    for r, d in zip(recs, (0.5, -0.1, 1.5, None), strict=True):
        r["min_distance"] = d
    out = suite_metrics(recs, n_resamples=200)
    assert out["path_efficiency"] == pytest.approx((0.8 + 0.25) / 2)
    assert out["min_separation"] == pytest.approx(np.mean([0.5, -0.1, 1.5]))
    assert out["min_separation_p5"] == pytest.approx(np.quantile([0.5, -0.1, 1.5], 0.05))
    assert set(out["ci95"]) == {"path_efficiency", "min_separation", "min_separation_p5"}
    lo, hi = out["ci95"]["path_efficiency"]
    assert 0.25 <= lo <= out["path_efficiency"] <= hi <= 0.8
    none = suite_metrics([{"outcome": "timeout", "time": 25.0, "min_distance": None}])
    assert none["path_efficiency"] is None and none["min_separation"] is None
    assert none["ci95"] == dict.fromkeys(none["ci95"])


def _direct(model_text: str, entry: SuiteEntry) -> list[dict]:
    """The entry's cases run straight through cdplan.sim, without cdplan.eval."""
    from cdplan.sim import make_cases, resolve_model, run_episodes

    start = entry.block * BLOCK_CASES
    cases = make_cases(entry.scenario, 3, entry.obstacles, "test", 0, start=start)
    kwargs = {"scenario": entry.scenario, "obstacles": entry.obstacles}
    records = run_episodes(
        resolve_model(model_text).load(), cases, env_kwargs=kwargs, progress=False
    )
    return [{**r.to_dict(), "case_index": start + i} for i, r in enumerate(records)]


def test_cli_suite_end_to_end_equals_direct_runs(tmp_path, monkeypatch, model_dir, capsys):
    monkeypatch.setitem(suites.SUITES, "tiny", TINY)
    out, md = tmp_path / "suite.json", tmp_path / "suite.md"
    graph = str(model_dir / "causal.onnx")
    models = ["orca", "straight", f"graph={graph}"]
    argv = ["eval", *models, "--suite", "tiny", "--jobs", "1", "--bootstrap", "200"]
    assert main([*argv, "--json", str(out), "--markdown", str(md), "--no-progress"]) == 0
    text = capsys.readouterr().out
    assert SKIP_NOTE in text and "suite tiny: success rate [95% CI]" in text
    res = json.loads(out.read_text())
    assert res["suite"] == "tiny" and res["skipped"] == [SKIP_NOTE]
    assert list(res["entries"]) == ["circle 2", "square 1-3"]
    assert list(res["models"]) == ["orca", "straight", "graph"]
    sources = dict(zip(res["models"], ["orca", "straight", graph], strict=True))
    for entry in (TINY[0], TINY[2]):
        e = res["entries"][entry.label]
        start = entry.block * BLOCK_CASES
        assert e["settings"]["case_indices"] == [start, start + 3]
        for label, cell in e["models"].items():
            assert set(cell) == {*ENTRY_KEYS, "ci95", "episodes"}
            assert set(cell["ci95"]) == set(ENTRY_KEYS) - {"cases"}
            direct = _direct(sources[label], entry)
            assert [{k: r[k] for k in direct[0]} for r in cell["episodes"]] == direct
            outcomes = [r["outcome"] for r in direct]
            assert cell["cases"] == 3
            assert cell["success_rate"] == outcomes.count("success") / 3
            assert cell["collision_rate"] == outcomes.count("collision") / 3
            assert cell["timeout_rate"] == outcomes.count("timeout") / 3
            wins = [r for r in direct if r["outcome"] == "success"]
            if wins:
                assert cell["nav_time"] == pytest.approx(np.mean([r["time"] for r in wins]))
                eff = [r["straight_distance"] / r["v_pref"] / r["time"] for r in wins]
                assert cell["path_efficiency"] == pytest.approx(np.mean(eff))
            else:
                assert cell["nav_time"] is None and cell["path_efficiency"] is None
            sep = [r["min_distance"] for r in direct]
            assert cell["min_separation"] == pytest.approx(np.mean(sep))
            assert cell["min_separation_p5"] == pytest.approx(np.quantile(sep, 0.05))
    page = md.read_text()
    assert page.startswith("# Suite `tiny`\n")
    assert "| entry | orca | straight | graph |" in page and f"- {SKIP_NOTE}" in page
    assert "## square 1-3" in page and "| path efficiency |" in page
