"""tools/sweep_vs_paper.py on fake results: rows, missing seeds, the paper column and the
seed-paired differences (docs/reproduction.md, Tables 6-8)."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

from cdplan.eval import paper
from cdplan.sweep import parse_spec
from cdplan.sweep.cell import write_result

ROOT = Path(__file__).resolve().parents[2]
SUCCESS = {("noncausal", 0): 0.90, ("noncausal", 1): 0.80, ("causal", 0): 0.95}


def _tool():
    spec = importlib.util.spec_from_file_location("svp", ROOT / "tools" / "sweep_vs_paper.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _toml(data: dict) -> str:
    """The spec's tables as TOML text (``presets`` holds sub-tables)."""
    tables = {t: v for t, v in data.items() if t != "presets"}
    tables |= {f"presets.{name}": v for name, v in data.get("presets", {}).items()}
    lines = []
    for table, values in tables.items():
        lines.append(f"[{table}]")
        lines += [f"{k} = {json.dumps(v)}" for k, v in values.items()]
    return "\n".join(lines) + "\n"


@pytest.fixture
def spec_file(spec_data, tmp_path):
    """The runner tests' 8-cell spec with results for sarl (noncausal s0, s1; causal s0)."""
    spec_data["grid"]["scenario"] = ["square-crossing", "circle-crossing"]
    spec = parse_spec(spec_data)
    for cell in spec.cells:
        s = SUCCESS.get((cell.state, cell.seed))
        if cell.backbone != "sarl" or cell.scenario != "circle-crossing" or s is None:
            continue
        metrics = {"cases": 7, "success_rate": s, "collision_rate": 1 - s, "timeout_rate": 0.0}
        metrics |= {"nav_time": 11.0, "reward": 0.3}
        res = {"config": cell.config.to_dict(), "eval": spec.eval.to_dict(), "metrics": metrics}
        if cell.seed == 0:  # per-case outcomes: causal wins case 0, loses none
            res["outcomes"] = {"1-3": "sscsccc" if cell.state == "causal" else "cscsccc"}
        write_result(cell.run_dir, res)
    path = tmp_path / "spec.toml"
    path.write_text(_toml(spec_data))
    return path


def test_rows_paper_column_and_paired_differences(spec_file, tmp_path):
    tool = _tool()
    md, js = tmp_path / "t.md", tmp_path / "t.json"
    args = [str(spec_file), "--paper", "table6", "--markdown", str(md), "--json", str(js)]
    assert tool.main(args) == 0
    doc = json.loads(js.read_text())
    rows = {(r["scenario"], r["method"]): r for r in doc["rows"]}
    # scenario-major: the spec's first scenario first, the grid order within it
    assert [r["scenario"] for r in doc["rows"]] == ["square-crossing"] * 4 + ["circle-crossing"] * 4
    sarl = rows[("circle-crossing", "SARL")]
    assert sarl["seeds"] == [0, 1] and sarl["mean"]["success_rate"] == pytest.approx(0.85)
    assert sarl["success_ci95"][0] < 0.85 < sarl["success_ci95"][1]
    assert sarl["paper"] == paper.TABLE6[("sarl", "noncausal", "circle-crossing")]
    cd = rows[("circle-crossing", "CD-SARL")]
    assert cd["seeds"] == [0] and cd["success_ci95"] is None
    assert rows[("circle-crossing", "LSTM-RL")]["paper"] is None  # not in the paper's Table 6
    (d,) = doc["differences"]  # only sarl has both states, at seed 0 only
    assert d["method"] == "CD-SARL" and d["base"] == "SARL" and d["seeds"] == [0]
    assert d["per_seed"] == [pytest.approx(0.05)] and d["ci95"] is None
    assert d["cases"]["n"] == 7 and d["cases"]["difference"] == pytest.approx(1 / 7)
    text = md.read_text()
    assert "| circle-crossing | SARL | 0,1 | 0.850 [" in text
    assert "| circle-crossing | CD-SARL | 0 | 0.950 (one seed) | 0.950 |" in text
    assert "| square-crossing | CD-LSTM-RL | - | not run yet |" in text
    assert "| circle-crossing | CD-SARL - SARL | 0 | +0.050 | +0.050 | +0.143 [" in text
    assert text.rstrip().endswith("(n = 7) |")


@pytest.mark.parametrize(
    ("table", "key", "expected"),
    [
        ("table7", ("circle-crossing", "lstm-rl", "v4", "fast"), paper.TABLE7["v4"]),
        ("table7", ("circle-crossing", "sarl", "v4", "fast"), None),
        ("table8", ("circle-crossing", "lstm-rl", "causal", "fast"), paper.TABLE8["cd"]),
        ("table8", ("circle-crossing", "lstm-rl", "noncausal", "orea"), paper.TABLE8["orea"]),
        ("table8", ("circle-crossing", "lstm-rl", "causal", "orea"), None),
    ],
)
def test_paper_lookup(table, key, expected):
    assert _tool().PAPER[table](key) == expected


def test_method_names():
    name = _tool().method_name
    assert name("crit-lstm", "causal", "fast") == "CD-Crit-LSTM"
    assert name("lstm-rl", "v6", "fast") == "LSTM-RL v6"
    assert name("lstm-rl", "noncausal", "icarl") == "LSTM-RL (icarl)"


def test_paper_rows_are_whole():
    for table in (paper.TABLE6, paper.TABLE7, paper.TABLE8):
        for row in table.values():
            total = row["success_rate"] + row["collision_rate"] + row["timeout_rate"]
            assert total == pytest.approx(1.0, abs=0.0015)


def test_out_reads_committed_results_from_another_folder(spec_file, spec_data, tmp_path):
    import shutil

    tool = _tool()
    copy = tmp_path / "committed"
    shutil.copytree(Path(spec_data["sweep"]["out"]) / "runs", copy / "runs")
    shutil.rmtree(spec_data["sweep"]["out"])
    assert all(
        not r["seeds"]
        for r in tool.summarize(
            tool.gather([str(spec_file)]), paper_table="none", base_state="noncausal"
        )["rows"]
    )
    cells = tool.gather([str(spec_file)], [str(copy)])
    assert sorted(cells[("circle-crossing", "sarl", "noncausal", "fast")]) == [0, 1]
    with pytest.raises(ValueError, match=r"--out: expected one folder per spec \(1\), got 2"):
        tool.gather([str(spec_file)], [str(copy), str(copy)])


def test_case_pairs_need_outcomes_on_the_same_sets():
    pairs = _tool()._case_pairs
    assert pairs([{"a": "sc"}, {"a": "t"}], [{"a": "cs"}, {"a": "s"}]) == (
        [True, False, False],
        [False, True, True],
    )
    assert pairs([None], [{"a": "s"}]) is None
    assert pairs([{"a": "ss"}], [{"a": "s"}]) is None
    assert pairs([{"a": "s"}], [{"b": "s"}]) is None


def test_base_preset_pairs_presets_of_the_same_state():
    def cell(success: float, outcomes: str) -> dict:
        metrics = {"cases": 2, "success_rate": success, "collision_rate": 1 - success}
        metrics |= {"timeout_rate": 0.0, "nav_time": 11.0, "reward": 0.3}
        return {**metrics, "outcomes": {"1-3": outcomes}}

    cells = {
        ("circle-crossing", "lstm-rl", "v6", "cv"): {0: cell(0.5, "sc"), 1: cell(0.5, "cs")},
        ("circle-crossing", "lstm-rl", "v6", "learned"): {0: cell(1.0, "ss"), 1: cell(0.5, "cs")},
    }
    doc = _tool().summarize(cells, paper_table="none", base_state="noncausal", base_preset="cv")
    (d,) = doc["differences"]
    assert (d["method"], d["base"]) == ("LSTM-RL v6 (learned)", "LSTM-RL v6 (cv)")
    assert d["per_seed"] == [0.5, 0.0] and d["cases"]["n"] == 4
    assert d["cases"]["difference"] == pytest.approx(0.25)
    assert doc["base_preset"] == "cv"
