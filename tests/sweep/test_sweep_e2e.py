"""`cdplan sweep` end to end on a tiny spec (2 smoke cells, 6 test cases): the local and Ray
backends give the same table, and a sweep killed mid-cell and restarted finishes with the same
table (and the same trained weights) as an unbroken one."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("torch")
pytestmark = pytest.mark.slow

ROOT = Path(__file__).parents[2]
CELLS = ("lstm-rl-noncausal-circle-crossing-s0-smoke", "lstm-rl-causal-circle-crossing-s0-smoke")
TABLES = ("table.md", "table.csv", "table.json")


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), *filter(None, [env.get("PYTHONPATH")])])
    return env


def _sweep(*args: str, **kw) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "cdplan", "sweep", *args],
        capture_output=True,
        text=True,
        env=_env(),
        cwd=ROOT,
        timeout=600,
        **kw,
    )


@pytest.fixture(scope="module")
def reference(tmp_path_factory, write_tiny) -> Path:
    """An unbroken local sweep (2 jobs): its out folder."""
    root = tmp_path_factory.mktemp("sweep-ref")
    spec = write_tiny(root / "tiny.toml", root / "out", jobs=2)
    done = _sweep(str(spec), "--backend", "local")
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert lines[0].startswith("sweep tiny: 2 cells, 0 done, 0 failed")
    assert sorted(x.split()[2] for x in lines[1:3]) == sorted(CELLS)
    assert lines[3].startswith("sweep tiny: 2 of 2 cells done (2 run now, ")
    assert "| lstm-rl | causal | circle-crossing | smoke | 0 |" in done.stdout
    return root / "out"


def test_local_sweep_end_to_end(reference):
    for cell in CELLS:
        run = reference / "runs" / cell
        for name in ("result.json", "model.onnx", "model.pt", "summary.json", "log.csv"):
            assert (run / name).is_file(), (cell, name)
        res = json.loads((run / "result.json").read_text())
        (letters,) = res["outcomes"].values()  # one test set: 6 cases, one letter each
        assert len(letters) == 6 and set(letters) <= set("sct")
        assert letters.count("s") / 6 == pytest.approx(res["metrics"]["success_rate"])
    before = {t: (reference / t).read_bytes() for t in TABLES}
    spec = reference.parent / "tiny.toml"
    dry = _sweep(str(spec), "--dry-run")
    assert dry.returncode == 0
    assert dry.stdout.splitlines() == [
        f"done     {CELLS[0]}  {reference / 'runs' / CELLS[0]}",
        f"done     {CELLS[1]}     {reference / 'runs' / CELLS[1]}",
        f"sweep tiny: 2 cells: 2 done, 0 partial, 0 todo, 0 failed ({reference})",
    ]
    again = _sweep(str(spec))  # everything done: nothing runs, same table
    assert again.returncode == 0
    assert ", 0 to run (local, 2 jobs)" in again.stdout.splitlines()[0]
    assert {t: (reference / t).read_bytes() for t in TABLES} == before


def test_ray_sweep_end_to_end(reference, tmp_path, write_tiny):
    pytest.importorskip("ray")
    spec = write_tiny(tmp_path / "tiny.toml", tmp_path / "out", jobs=2)
    done = _sweep(str(spec), "--backend", "ray")
    assert done.returncode == 0, done.stderr
    assert "2 to run (ray, 2 jobs)" in done.stdout.splitlines()[0]
    for t in TABLES:
        assert (tmp_path / "out" / t).read_bytes() == (reference / t).read_bytes(), t


def test_killed_sweep_restarts_to_the_same_table(reference, tmp_path, write_tiny):
    import torch

    spec = write_tiny(tmp_path / "tiny.toml", tmp_path / "out", jobs=1)
    runs = tmp_path / "out" / "runs"
    proc = subprocess.Popen(
        [sys.executable, "-m", "cdplan", "sweep", str(spec)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        env=_env(),
        cwd=ROOT,
        start_new_session=True,  # its own process group: the kill reaches the pool's workers
    )
    try:
        deadline = time.monotonic() + 400
        # one job: the second cell starts after the first; kill at its first checkpoint
        while not (
            (runs / CELLS[0] / "result.json").is_file()
            and (runs / CELLS[1] / "checkpoint.pt").is_file()
        ):
            assert proc.poll() is None, "the sweep ended before it could be killed"
            assert time.monotonic() < deadline
            time.sleep(0.05)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    dry = _sweep(str(spec), "--dry-run")
    assert [x.split()[0] for x in dry.stdout.splitlines()[:2]] == ["done", "partial"]
    restarted = _sweep(str(spec))
    assert restarted.returncode == 0, restarted.stderr
    lines = restarted.stdout.splitlines()
    assert lines[0].startswith("sweep tiny: 2 cells, 1 done, 0 failed")
    assert lines[1].split()[1:3] == ["done", CELLS[1]]
    for t in TABLES:
        assert (tmp_path / "out" / t).read_bytes() == (reference / t).read_bytes(), t
    # the resumed training ends with the unbroken run's weights
    got = torch.load(runs / CELLS[1] / "model.pt", weights_only=True)
    want = torch.load(reference / "runs" / CELLS[1] / "model.pt", weights_only=True)
    assert got["value_state"].keys() == want["value_state"].keys()
    for name, tensor in want["value_state"].items():
        assert torch.equal(got["value_state"][name], tensor), name
