"""tools/route_probe.py: the route around static geometry, and one tiny run on validation cases."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
NO_CIRCLES = np.zeros((0, 3))
#: A wall along x = 0 with a gap |y| < 0.7 m.
DOOR = np.array([[0.0, -6.0, 0.0, -0.7], [0.0, 0.7, 0.0, 6.0]])


def _tool():
    spec = importlib.util.spec_from_file_location("route_probe", ROOT / "tools/route_probe.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_no_route_when_the_straight_line_is_free():
    tool = _tool()
    through_gap = tool.route(
        np.array([-4.0, 3.0]), np.array([4.0, -3.0]), walls=DOOR, circles=NO_CIRCLES, clearance=0.4
    )
    assert through_gap is None


def test_the_route_takes_the_shorter_way_around_a_wall():
    tool = _tool()
    start, goal = np.array([-4.0, 4.0]), np.array([4.0, 4.0])
    path = tool.route(start, goal, walls=DOOR, circles=NO_CIRCLES, clearance=0.4)
    # round the wall's end at y = 6 (9.5 m) rather than through the gap at y = 0 (11.2 m)
    np.testing.assert_allclose(path, [[-4, 4], [-0.42, 6.42], [0.42, 6.42], [4, 4]], atol=1e-9)
    low = tool.route(
        np.array([-4.0, -1.0]), np.array([4.0, -1.0]), walls=DOOR, circles=NO_CIRCLES, clearance=0.4
    )
    assert np.abs(low[1:-1, 1]).max() < 0.7  # through the gap
    np.testing.assert_allclose(tool.point_along(path, 5.0), [0.2588, 6.42], atol=1e-4)


def test_the_route_goes_round_a_circle_with_clearance():
    tool = _tool()
    circle = np.array([[0.0, 0.0, 0.5]])
    path = tool.route(
        np.array([-4.0, 0.0]),
        np.array([4.0, 0.0]),
        walls=np.zeros((0, 4)),
        circles=circle,
        clearance=0.4,
    )
    assert path.shape == (3, 2) and np.hypot(*path[1]) > 0.9


def test_probe_rows_on_validation_cases(tmp_path, capsys):
    pytest.importorskip("pyrvo")
    tool = _tool()
    out = tmp_path / "r.json"
    model = str(ROOT / "tests/runtime/data/mix3/lstm-rl.onnx")
    argv = ["--model", model, "--extend", "2", "--cases", "1", "--entries", "doorway 1-10"]
    assert tool.main([*argv, "--json", str(out)]) == 0
    d = json.loads(out.read_text())
    assert d["split"] == "val" and [r["extend_m"] for r in d["rows"]] == [None, 2.0]
    (fam,) = d["rows"][1]["families"]
    assert (
        fam["entry"] == "doorway 1-10" and fam["success"] + fam["collision"] + fam["timeout"] == 1
    )
    assert "success/collision/timeout" in capsys.readouterr().out
    assert tool.main(["--entries", "nowhere"]) == 2
