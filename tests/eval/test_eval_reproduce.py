"""``run_protocol`` end to end on tiny sets, and the figure files."""

from __future__ import annotations

import gzip
import json

from cdplan.eval.figures import plot_fig5
from cdplan.eval.reproduce import run_protocol

PNG = b"\x89PNG\r\n\x1a\n"


def _run(name, **kwargs):
    """``run_protocol`` in one process, quiet, without an episode cache unless one is given."""
    quiet = {"jobs": 1, "cache_dir": "", "progress": False, "log": lambda message: None}
    return run_protocol(name, **{**quiet, **kwargs})


def _models(planner_files):
    return [f"nc={planner_files['noncausal']}", f"c={planner_files['causal']}"]


def test_table2_writes_json_markdown_episodes(tmp_path, planner_files):
    out = tmp_path / "t2"
    res = _run(
        "table2",
        models=_models(planner_files),
        sizes=[2, 3],
        out=out,
        n_resamples=100,
    )
    assert json.loads((out / "table2.json").read_text())["protocol"] == "table2"
    assert [g for g in res["results"]] == ["nc", "c"]
    assert res["rows"] == ["2", "3"]
    assert set(res["paired"]["3"]["None"]) == {"success", "collision", "timeout"}
    assert set(res["stats"]) >= {"success_rate", "failure_rate", "nav_time", "reward"}
    md = (out / "table2.md").read_text()
    assert "Levene p paper" in md and "0.892/0.953" in md
    lines = gzip.decompress((out / "episodes.csv.gz").read_bytes()).decode().splitlines()
    assert len(lines) == 1 + 2 * 3  # the 2-case set is a prefix of the 3-case set: run once
    assert res["settings"]["seed_streams"]["test"].startswith("split 'test', seed 0")


def test_table5_unseen_row_is_the_mean_of_two_sets(tmp_path):
    res = _run(
        "table5",
        models=["orca"],
        baselines=["straight"],
        cases=3,
        out=tmp_path,
        n_resamples=50,
    )
    r = res["results"]["orca"]
    assert list(res["results"]) == ["orca", "straight"]
    assert res["rows"] == ["5", "1-4", "6-13", "unseen"]
    assert r["unseen"]["mean_of"] == ["1-4", "6-13"]
    want = (r["1-4"]["mean"]["success_rate"] + r["6-13"]["mean"]["success_rate"]) / 2
    assert r["unseen"]["mean"]["success_rate"] == want
    assert "5 (seen)" in (tmp_path / "table5.md").read_text()


def test_fig4_writes_a_png(tmp_path):
    res = _run(
        "fig4",
        models=["orca", "straight"],
        out=tmp_path,
    )
    assert (tmp_path / "fig4.png").read_bytes()[:8] == PNG
    t = res["trajectories"]["orca"]["10"]
    assert len(t["obstacles"][0]) == 10 and len(t["robot"]) == len(t["obstacles"])
    assert t["robot"][0] == [0.0, -4.0]


def test_fig5_plot(tmp_path):
    rows = ["0%/0", "10%/0.5"]

    def cell(v):
        keys = ("success_rate", "failure_rate", "nav_time", "reward")
        return {"mean": dict.fromkeys(keys, v), "ci95": {k: [v - 0.1, v + 0.1] for k in keys}}

    result = {
        "rows": rows,
        "results": {
            "a": {r: cell(0.5) for r in rows},
            "b": {
                rows[0]: cell(0.6),
                rows[1]: {
                    "mean": {
                        "success_rate": 0.4,
                        "failure_rate": 0.6,
                        "nav_time": None,
                        "reward": 0.1,
                    },
                    "ci95": {
                        "success_rate": None,
                        "failure_rate": None,
                        "nav_time": None,
                        "reward": None,
                    },
                },
            },
        },
    }
    path = plot_fig5(result, tmp_path / "f.png")
    assert path.read_bytes()[:8] == PNG


def test_several_training_seeds_give_the_t_interval(tmp_path, runs_dir):
    res = _run(
        "table1",
        seeds=[0, 1],
        runs_dir=runs_dir,
        sizes=[2],
        out=tmp_path,
        cache_dir=tmp_path / "cache",
        n_resamples=50,
    )
    assert list(res["results"]) == ["noncausal", "causal"]
    cell = res["results"]["causal"]["2"]
    assert cell["seeds"] == [0, 1]
    assert cell["ci_kind"] == "t-interval over training seeds"
    assert [p["seed"] for p in cell["per_seed"]] == [0, 1]
    assert set(res["paired"]["2"]) == {"0", "1"}
    assert res["settings"]["source"]["training_seeds"] == [0, 1]
    assert "seeds (t)" in (tmp_path / "table1.md").read_text()
