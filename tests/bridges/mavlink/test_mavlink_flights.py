"""End-to-end: ``cdplan mavlink --mock px4|ardupilot`` as a user runs it (mock as a process)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.slow

MODEL = Path(__file__).resolve().parents[3] / "cdplan" / "models" / "cd-lstm-rl.onnx"
# 5 Hz heartbeats; a generous loss limit so a CPU-starved runner cannot abort a flight test
# (heartbeat loss itself is tested in test_mavlink_failsafes.py)
FAST_MOCK = ["--mock-arg=--heartbeat-rate=5", "--heartbeat-timeout", "10"]


def cdplan(*args: str, timeout: float = 60.0) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "cdplan", *args], capture_output=True, text=True, timeout=timeout
    )


@pytest.mark.parametrize("flavor", ["px4"])
def test_mock_flight_cli_orca(flavor, tmp_path):
    # the ORCA baseline through the same path the bundled planner takes; obstacles visible
    # to the vehicle so the baseline's outcome does not hinge on the seed
    report = tmp_path / "report.json"
    traj = tmp_path / "flight.csv"
    p = cdplan(
        "mavlink",
        "--mock",
        flavor,
        "--planner",
        "orca",
        "--obstacles",
        "3",
        "--start",
        "0,-2",
        "--goal",
        "0,2",
        "--altitude",
        "1.5",
        "--json",
        str(report),
        "--trajectory",
        str(traj),
        "--mock-arg=--crossing-radius=2",
        "--mock-arg=--obstacle-altitude=1.5",
        "--mock-arg=--vehicle-visible",
        *FAST_MOCK,
    )
    assert p.returncode == 0, p.stdout + p.stderr
    assert "outcome            reached" in p.stdout
    # progress on stderr about once a second (not silent until the report)
    progress = [line for line in p.stderr.splitlines() if " m to goal " in line]
    r = json.loads(report.read_text())
    assert len(progress) >= r["total_time_s"] - 2, p.stderr
    assert not any(" m to goal " in line for line in p.stdout.splitlines())
    assert r["outcome"] == "reached" and r["exit_code"] == 0 and r["flavor"] == flavor
    assert r["obstacles_seen"] == 3 and r["min_separation_m"] > 0
    assert r["setpoint_rate_hz"] == pytest.approx(4.0, rel=0.15)
    assert r["tick_period_mean_s"] == pytest.approx(0.25, rel=0.1)
    assert r["final_distance_to_goal_m"] <= 0.3
    rows = traj.read_text().splitlines()
    assert rows[0].startswith("t_s,body,id,x_m,y_m")
    own = [line.split(",") for line in rows[1:] if ",own," in line]
    assert float(own[0][4]) == pytest.approx(-2.0, abs=0.05)  # starts at (0, -2)
    assert any(",obstacle," in line for line in rows)


@pytest.mark.skipif(
    not MODEL.is_file(), reason="bundled planner cdplan/models/cd-lstm-rl.onnx not built yet"
)
@pytest.mark.parametrize("flavor", ["px4", "ardupilot"])
def test_mock_flight_bundled_planner(flavor, tmp_path):
    """The issue's demo: the bundled planner from (0,-4) to (0,4) at 2 m through 5 obstacles."""
    report = tmp_path / "report.json"
    traj = tmp_path / "flight.csv"
    # px4 flies the default (bundled); ardupilot names the same file as an .onnx path
    planner = [] if flavor == "px4" else ["--planner", str(MODEL)]
    p = cdplan(
        "mavlink",
        "--mock",
        flavor,
        *planner,
        "--json",
        str(report),
        "--trajectory",
        str(traj),
        *FAST_MOCK,
    )
    assert report.is_file(), p.stdout + p.stderr
    r = json.loads(report.read_text())
    why = p.stdout + p.stderr
    assert r["planner"] == ("bundled" if flavor == "px4" else str(MODEL)), why  # label = as given
    assert r["obstacles_seen"] == 5 and r["planner_errors"] == 0, why
    assert r["setpoint_rate_hz"] == pytest.approx(4.0, rel=0.15), why
    assert traj.read_text().startswith("t_s,body,id,x_m,y_m")
    assert r["start_world"] == [0.0, -4.0] and r["goal_world"] == [0.0, 4.0]
    assert p.returncode == 0 and r["outcome"] == "reached", p.stdout + p.stderr


def _ignore_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)


@pytest.mark.parametrize(
    ("stop", "inherited", "said"),
    [
        (signal.SIGINT, None, "Ctrl-C"),
        (signal.SIGINT, _ignore_sigint, "Ctrl-C"),  # a shell's background job ignores SIGINT
        (signal.SIGTERM, None, "SIGTERM"),  # kill, systemd, docker stop
    ],
    ids=["sigint", "sigint-inherited-ignored", "sigterm"],
)
def test_ctrl_c_hovers_then_exits(tmp_path, stop, inherited, said):
    record = tmp_path / "mock.json"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "cdplan",
            "mavlink",
            "--mock",
            "px4",
            "--planner",
            "straight",
            "--obstacles",
            "0",
            "--goal",
            "0,20",
            "--altitude",
            "1",
            "--time-limit",
            "60",
            f"--mock-arg=--record={record}",
            "--mock-arg=--obstacle-altitude=1",
            *FAST_MOCK,
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=inherited,
    )
    try:
        deadline = time.monotonic() + 30
        for line in proc.stderr:
            if "at altitude" in line or time.monotonic() > deadline:
                break
        time.sleep(1.0)  # flying north now
        proc.send_signal(stop)
        out, err = proc.communicate(timeout=60)  # a loaded CI machine can be slow to hover
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, out + err
    assert f"interrupted ({said})" in out
    log = json.loads(record.read_text())
    sp = np.asarray(log["setpoints"], dtype=np.float64)
    moving = np.nonzero(sp[:, 2] > 0.5)[0]  # flying north: vx (north) > 0.5
    assert len(moving) > 0
    after = sp[moving[-1] + 1 :]
    # after the last moving setpoint: only hovers, for ~hover_s (1 s) at the tick rate
    assert len(after) >= 3 and np.all(after[:, 2:5] == 0.0)
    assert after[-1, 0] - after[0, 0] >= 0.6


def test_bridge_cli_errors_are_clear():
    p = cdplan("mavlink", "--connection", "udpin:127.0.0.1:14540")
    assert p.returncode == 2 and "--goal: required unless --mock" in p.stderr
    p = cdplan("mavlink", "--connection", "udpin:0.0.0.0:14540", "--goal", "0,4")
    assert p.returncode == 2 and "not loopback" in p.stderr
    p = cdplan("mavlink", "--goal", "0,4", "--dt", "0.001")
    assert p.returncode == 2 and "dt (--dt): expected 1/50 s" in p.stderr
    p = cdplan("mavlink", "--goal", "0,4", "--dt", "0.1")
    assert p.returncode == 2 and "dt (--dt): expected the model's dt 0.25 s" in p.stderr
    p = cdplan("mavlink", "--goal", "0,4", "--planner", "missing.onnx")
    assert p.returncode == 2 and "planner:" in p.stderr


def test_import_does_not_load_pymavlink():
    code = (
        "import sys, cdplan, cdplan.bridges.mavlink; "
        "bad = [m for m in ('pymavlink', 'torch', 'viser') if m in sys.modules]; "
        "print(bad); assert not bad; assert 'MAVLINK20' not in __import__('os').environ"
    )
    env = {k: v for k, v in os.environ.items() if k != "MAVLINK20"}
    p = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=60
    )
    assert p.returncode == 0, p.stdout + p.stderr
