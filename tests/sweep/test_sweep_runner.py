"""The runner with a fake cell function: skip finished cells, report failed ones, restart
rules, and the table's determinism (fast: no training)."""

from __future__ import annotations

import json
import os
import re
from pathlib import Path

import pytest

from cdplan.sweep import build_table, parse_spec, run_sweep
from cdplan.sweep.cell import CellTask, cell_status, write_result
from cdplan.sweep.runner import statuses
from cdplan.sweep.table import write_table

FAIL_MARK = "fail-causal-s1"
CRASH_MARK = "crash"


def fake_cell(task: CellTask) -> dict:
    """Counts its calls in the run folder; fails for causal seed 1 while FAIL_MARK exists."""
    cell = task.cell
    cell.run_dir.mkdir(parents=True, exist_ok=True)
    with open(cell.run_dir / "calls.txt", "a") as f:
        f.write("x")
    out = cell.run_dir.parents[1]
    if cell.state == "causal" and cell.seed == 1 and (out / FAIL_MARK).exists():
        raise ValueError("boom")
    if (out / CRASH_MARK).exists():
        os._exit(3)  # the worker process dies: no exception, no outcome
    success = 0.5 + 0.1 * cell.seed + (0.05 if cell.state == "causal" else 0.0)
    result = {
        "cell": cell.id,
        "axes": cell.axes(),
        "config": cell.config.to_dict(),
        "eval": task.eval.to_dict(),
        "metrics": {"cases": 5, "success_rate": success, "nav_time": 10.0 + cell.seed},
        "ci95": {"success_rate": [success - 0.1, success + 0.1], "nav_time": None},
    }
    write_result(cell.run_dir, result)
    return result


def _calls(spec) -> dict[str, int]:
    return {
        c.id: len((c.run_dir / "calls.txt").read_text())
        if (c.run_dir / "calls.txt").exists()
        else 0
        for c in spec.cells
    }


def test_failed_cell_is_reported_and_the_others_finish(spec_data, tmp_path):
    spec = parse_spec(spec_data)
    spec.out.mkdir(parents=True)
    (spec.out / FAIL_MARK).touch()
    lines: list[str] = []
    report = run_sweep(spec, cell_fn=fake_cell, log=lines.append)
    failed = ["lstm-rl-causal-circle-crossing-s1-fast", "sarl-causal-circle-crossing-s1-fast"]
    assert report.failed == failed and not report.ok
    assert len(report.ids("done")) == 6
    for cid in failed:
        text = (spec.runs_dir / cid / "error.txt").read_text()
        assert text.startswith("Traceback (most recent call last):")
        assert text.rstrip().endswith("ValueError: boom")
        assert report.outcomes[cid]["error"] == "ValueError: boom"
    assert lines[0] == (
        f"sweep t: 8 cells, 0 done, 0 failed (not retried; --retry-failed reruns them), 8 to "
        f"run (local, 2 jobs) in {spec.out}"
    )
    progress = lines[1:9]
    assert sorted(re.sub(r"^\[\d/8\] ", "", x).split()[1] for x in progress) == sorted(
        c.id for c in spec.cells
    )
    fail_line = next(x for x in progress if failed[0] in x)
    assert fail_line.endswith(
        f"ValueError: boom (traceback: {spec.runs_dir / failed[0] / 'error.txt'})"
    )
    assert re.search(
        r"done   lstm-rl-noncausal-circle-crossing-s0-fast +\d+\.\d s  "
        r"success_rate 0\.500$",
        "\n".join(progress),
        re.M,
    )
    assert lines[9].startswith("sweep t: 6 of 8 cells done (6 run now, ")
    assert lines[9].endswith(f"2 failed; table: {spec.out / 'table.md'}")
    assert lines[10:] == [f"  failed: {cid}: ValueError: boom" for cid in failed]
    # the failed seed is missing from its group's row, the other group rows are complete
    rows = {(r["backbone"], r["state"]): r for r in report.table["rows"]}
    assert rows[("lstm-rl", "causal")]["seeds"] == [0]
    assert rows[("lstm-rl", "causal")]["missing"] == [1]
    assert rows[("sarl", "noncausal")]["seeds"] == [0, 1]
    assert rows[("sarl", "noncausal")]["mean"]["success_rate"] == pytest.approx(0.55)

    # restart: done cells skipped, the failed ones reported again but not rerun
    lines.clear()
    again = run_sweep(spec, cell_fn=fake_cell, log=lines.append)
    assert again.failed == failed
    assert set(_calls(spec).values()) == {1}
    assert lines[0].startswith("sweep t: 8 cells, 6 done, 2 failed (not retried;")
    assert lines[0].endswith(", 0 to run (local, 2 jobs) in " + str(spec.out))
    assert again.table == report.table

    # --retry-failed reruns exactly the failed cells (which succeed now)
    (spec.out / FAIL_MARK).unlink()
    final = run_sweep(spec, cell_fn=fake_cell, retry_failed=True, log=lines.append)
    assert final.ok
    assert _calls(spec) == {c.id: 2 if c.id in failed else 1 for c in spec.cells}
    assert not any((spec.runs_dir / cid / "error.txt").exists() for cid in failed)
    assert set(statuses(spec).values()) == {"done"}


def test_statuses(spec_data):
    spec = parse_spec(spec_data)
    a, b, c, d = (cell.run_dir for cell in spec.cells[:4])
    a.mkdir(parents=True)
    (a / "result.json").write_text("{}")
    b.mkdir()
    (b / "error.txt").write_text("x")
    c.mkdir()
    (c / "checkpoint.pt").write_text("x")
    d.mkdir()  # an empty folder is todo
    assert [cell_status(p) for p in (a, b, c, d)] == ["done", "failed", "partial", "todo"]


def test_a_done_cell_made_with_other_settings_stops_the_sweep(spec_data):
    spec = parse_spec(spec_data)
    run_sweep(spec, cell_fn=fake_cell, log=lambda _: None)
    eval_ = {**spec_data["eval"], "cases": 7, "metrics": ["reward"]}
    changed = parse_spec({**spec_data, "train": {"il_episodes": 6}, "eval": eval_})
    cell = changed.cells[0]
    with pytest.raises(
        ValueError,
        match=re.escape(
            f"cell {cell.id}: {cell.run_dir / 'result.json'} was made with other settings "
            "(il_episodes, eval.cases); use another [sweep] out folder or remove that run"
        ),
    ):
        run_sweep(changed, cell_fn=fake_cell, log=lambda _: None)


def test_a_training_option_added_later_reads_as_its_default_in_done_cells(spec_data):
    import json

    spec = parse_spec(spec_data)
    first = run_sweep(spec, cell_fn=fake_cell, log=lambda _: None)
    for cell in spec.cells:  # as if made before the option existed
        path = cell.run_dir / "result.json"
        res = json.loads(path.read_text())
        del res["config"]["lookahead_predictor"]
        path.write_text(json.dumps(res))
    again = run_sweep(spec, cell_fn=fake_cell, log=lambda _: None)
    assert set(_calls(spec).values()) == {1}  # nothing rerun
    assert again.table == first.table


def test_a_done_cell_without_a_speed_only_option_is_a_result_of_the_config_with_it(spec_data):
    from cdplan.train.config import SPEED_ONLY_FIELDS

    assert SPEED_ONLY_FIELDS == ("lstm_packing", "onnx_rollouts", "episode_workers")
    spec = parse_spec(spec_data)
    first = run_sweep(spec, cell_fn=fake_cell, log=lambda _: None)
    faster = {"lstm_packing": True, "onnx_rollouts": True}
    packed = parse_spec({**spec_data, "train": {**spec_data.get("train", {}), **faster}})
    again = run_sweep(packed, cell_fn=fake_cell, log=lambda _: None)
    assert set(_calls(spec).values()) == {1}  # made with the padded kernel: nothing rerun
    assert again.table == first.table


def test_ray_address_needs_the_ray_backend(spec_data):
    with pytest.raises(ValueError, match=re.escape("--ray-address: only with --backend ray")):
        run_sweep(parse_spec(spec_data), ray_address="auto", cell_fn=fake_cell)


def _results(spec) -> dict[str, dict]:
    out = {}
    for k, cell in enumerate(spec.cells):
        task = CellTask(cell, spec.eval)
        out[cell.id] = {**fake_cell(task), "timing": {"train_s": 1.0 + k}}
    return out


def test_table_is_deterministic_and_has_t_intervals(spec_data, tmp_path):
    from cdplan.eval.stats import seed_interval

    spec = parse_spec(spec_data)
    results = _results(spec)
    a = write_table(build_table(spec, results), tmp_path / "a")
    shuffled = dict(reversed(list(results.items())))
    for r in shuffled.values():
        r["timing"] = {"train_s": 99.0}  # wall times never reach the table
    b = write_table(build_table(spec, shuffled), tmp_path / "b")
    for kind in ("markdown", "csv", "json"):
        assert a[kind].read_bytes() == b[kind].read_bytes(), kind
    table = json.loads(a["json"].read_text())
    assert [(r["backbone"], r["state"]) for r in table["rows"]] == [
        ("lstm-rl", "noncausal"),
        ("lstm-rl", "causal"),
        ("sarl", "noncausal"),
        ("sarl", "causal"),
    ]
    row = table["rows"][1]
    assert row["mean"]["success_rate"] == pytest.approx(0.6)
    assert row["ci95"]["success_rate"] == pytest.approx(list(seed_interval([0.55, 0.65])))
    assert [r["seed"] for r in table["seed_rows"]][:4] == [0, 1, 0, 1]
    md = a["markdown"].read_text()
    assert "| lstm-rl | causal | circle-crossing | fast | 0,1 | 0.600 [" in md
    assert "| sarl | causal | circle-crossing | fast | 1 | 0.650 [0.550, 0.750] | 11.00 |" in md
    csv_lines = a["csv"].read_text().splitlines()
    assert csv_lines[0] == (
        "kind,backbone,state,scenario,preset,seeds,cases,success_rate,success_rate_ci_low,"
        "success_rate_ci_high,nav_time,nav_time_ci_low,nav_time_ci_high"
    )
    assert csv_lines[1].startswith("mean,lstm-rl,noncausal,circle-crossing,fast,0;1,5,0.55,")
    assert csv_lines[5] == "seed,lstm-rl,noncausal,circle-crossing,fast,0,5,0.5,0.4,0.6,10.0,,"
    assert str(tmp_path) not in a["json"].read_text()  # no paths: same table in any folder


def test_importing_the_sweep_package_loads_neither_torch_nor_ray():
    import subprocess
    import sys

    code = (
        "import sys, cdplan.sweep, cdplan.cli._sweep; "
        "print('torch' in sys.modules, 'ray' in sys.modules)"
    )
    out = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        check=True,
        cwd=Path(__file__).parents[2],
    )
    assert out.stdout.split() == ["False", "False"]


def test_a_dead_worker_is_reported_and_its_cells_rerun_on_restart(spec_data):
    spec = parse_spec({**spec_data, "grid": {**spec_data["grid"], "backbone": ["sarl"]}})
    spec = spec.replace(jobs=1)
    spec.out.mkdir(parents=True)
    (spec.out / CRASH_MARK).touch()
    lines: list[str] = []
    report = run_sweep(spec, cell_fn=fake_cell, log=lines.append)
    assert report.failed == [c.id for c in spec.cells]  # the whole broken pool
    error = report.outcomes[spec.cells[0].id]["error"]
    assert error.startswith("worker lost (BrokenProcessPool: ")
    assert error.endswith("; not finished, the next run of the sweep runs it again")
    line = next(x for x in lines[1:5] if f"failed {spec.cells[0].id}  " in x)
    assert line.endswith(error)  # no "(traceback: ...)": nothing was written
    assert "failed" not in statuses(spec).values()  # no error.txt: not a cell's own failure
    (spec.out / CRASH_MARK).unlink()
    assert run_sweep(spec, cell_fn=fake_cell, log=lines.append).ok


def test_ray_backend_without_ray_is_one_error(spec_data, monkeypatch):
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(
        importlib.util, "find_spec", lambda name, *a: None if name == "ray" else real(name, *a)
    )
    with pytest.raises(
        ValueError,
        match=re.escape("--backend ray: Ray is not installed (pip install 'cdplan[sweep]')"),
    ):
        run_sweep(parse_spec(spec_data).replace(backend="ray"), cell_fn=fake_cell)


def test_outcome_strings_are_in_case_order_per_set():
    from cdplan.sweep.cell import outcome_strings

    episodes = [
        {"set": "1-10", "case_index": 1, "outcome": "collision"},
        {"set": "1-10", "case_index": 0, "outcome": "success"},
        {"set": "5", "case_index": 0, "outcome": "timeout"},
    ]
    assert outcome_strings(episodes) == {"1-10": "sc", "5": "t"}
