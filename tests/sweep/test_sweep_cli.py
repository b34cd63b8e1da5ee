"""`cdplan sweep`'s argument and spec errors: one line, exit 2, before torch loads; --dry-run."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).parents[2]

# One fresh interpreter for every call: the exit status, stderr, and whether torch got loaded.
_PROBE = """
import contextlib, io, json, sys
from cdplan.cli import main
out = []
for argv in json.loads(sys.argv[1]):
    err, std = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(std):
        rc = main(argv)
    out.append([rc, std.getvalue(), err.getvalue(), "torch" in sys.modules])
print(json.dumps(out))
"""


def _cli(*argvs: list[str]) -> list[list]:
    done = subprocess.run(
        [sys.executable, "-c", _PROBE, json.dumps(list(argvs))],
        capture_output=True,
        text=True,
        check=True,
        cwd=ROOT,
    )
    return json.loads(done.stdout)


def test_errors_are_one_line_before_torch_and_dry_run_lists_cells(tmp_path, write_tiny):
    spec = write_tiny(tmp_path / "tiny.toml", tmp_path / "out")
    bad = tmp_path / "bad.toml"
    bad.write_text(spec.read_text().replace("rl_episodes = 16", "rl_episodes = -1"))
    cell = "lstm-rl-noncausal-circle-crossing-s0-smoke"
    results = _cli(
        ["sweep", str(tmp_path / "missing.toml")],
        ["sweep", str(spec), "--jobs", "0"],
        ["sweep", str(spec), "--ray-address", "auto"],
        ["sweep", str(bad)],
        ["sweep", str(spec), "--dry-run"],
        ["sweep", str(spec), "--dry-run", "--out", str(tmp_path / "elsewhere")],
    )
    errors = [r[2] for r in results[:4]]
    assert errors == [
        f"cdplan sweep: error: SPEC: no such file {str(tmp_path / 'missing.toml')!r}\n",
        "cdplan sweep: error: --jobs: expected >= 1, got 0\n",
        "cdplan sweep: error: --ray-address: only with --backend ray\n",
        f"cdplan sweep: error: cell {cell}: rl_episodes: expected >= 0, got -1\n",
    ]
    assert [r[0] for r in results] == [2, 2, 2, 2, 0, 0]
    assert not any(r[3] for r in results), "torch was imported"
    assert results[4][1].splitlines() == [
        f"todo     {cell}  {tmp_path / 'out' / 'runs' / cell}",
        f"todo     lstm-rl-causal-circle-crossing-s0-smoke     "
        f"{tmp_path / 'out' / 'runs' / 'lstm-rl-causal-circle-crossing-s0-smoke'}",
        f"sweep tiny: 2 cells: 0 done, 0 partial, 2 todo, 0 failed ({tmp_path / 'out'})",
    ]
    assert str(tmp_path / "elsewhere" / "runs" / cell) in results[5][1]
    assert not (tmp_path / "out").exists()  # a dry run writes nothing
