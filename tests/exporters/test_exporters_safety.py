"""The safety layer (exporters/_safety.py): its rule against a sampled reference, the splice onto
a planner graph (q untouched, spec format 6-8), the goal-progress tie-break (tolerance in q or
in ticks of delay) and its refusals."""

from __future__ import annotations

import dataclasses
import json
import re
from pathlib import Path

import numpy as np
import pytest

from cdplan.runtime import (
    METADATA_KEY,
    ModelSpec,
    Observation,
    Planner,
    unit_action_set,
)

onnx = pytest.importorskip("onnx")
pytest.importorskip("torch")
ort = pytest.importorskip("onnxruntime")

from exporters import add_safety, add_safety_layer  # noqa: E402
from exporters._safety import _layer_graph  # noqa: E402

HORIZON = 1.0
UNIT = unit_action_set()
#: The bundled networks without the layer (the bundled files carry one).
PLAIN = Path(__file__).resolve().parents[1] / "runtime" / "data" / "mix3" / "lstm-rl.onnx"


def _scene(rng: np.random.Generator, n: int, spread: float = 2.5) -> tuple[np.ndarray, ...]:
    """One robot row, n obstacle rows within ``spread`` m (some static radius-0 'wall
    points', some padding)."""
    robot = np.zeros(8, np.float32)
    robot[6] = rng.uniform(0.5, 1.5)  # v_pref
    robot[7] = rng.uniform(0.2, 0.4)  # radius
    obst = np.zeros((n, 5), np.float32)
    obst[:, :2] = rng.uniform(-spread, spread, (n, 2))
    obst[:, 2:4] = rng.uniform(-1.2, 1.2, (n, 2)) * (rng.random((n, 1)) < 0.7)
    obst[:, 4] = np.where(rng.random(n) < 0.3, 0.0, rng.uniform(0.2, 0.4, n))
    mask = (rng.random(n) < 0.85).astype(np.float32)
    q = rng.normal(0.0, 0.3, 81).astype(np.float32)
    return robot, obst, mask, q


def _first_contact(robot, obst, mask, horizon, margin, steps=301):
    """(81,) first time in [0, horizon] at which each candidate touches a real row while
    approaching it (inf: never), by dense sampling in float64; ``margin`` widens every reach."""
    t = np.linspace(0.0, horizon, steps)
    vel = UNIT * float(robot[6])
    first = np.full(81, np.inf)
    for j in np.flatnonzero(mask > 0):
        rel0 = obst[j, :2].astype(np.float64) - robot[:2]
        w = obst[j, 2:4].astype(np.float64)[None] - vel  # (81, 2)
        rel = rel0[None, None] + w[:, None] * t[None, :, None]  # (81, T, 2)
        gap = np.linalg.norm(rel, axis=-1) - (float(obst[j, 4]) + float(robot[7]) + margin)
        closing = (rel * w[:, None]).sum(-1) < 0
        hit = (gap <= 0) & closing
        tj = np.where(hit.any(1), t[np.argmax(hit, 1)], np.inf)
        first = np.minimum(first, tj)
    return first


def _reference(robot, obst, mask, q, horizon):
    """The layer's choice, or None where a 1e-3 m change of the reach changes the safe set."""
    lo, mid, hi = (_first_contact(robot, obst, mask, horizon, m) for m in (-1e-3, 0.0, 1e-3))
    if not np.array_equal(np.isinf(lo), np.isinf(hi)):
        return None
    safe = np.isinf(mid)
    if safe.any():
        return int(np.argmax(np.where(safe, q, -np.inf)))
    picks = {int(np.argmax(np.minimum(f, horizon) + 1e-3 * q)) for f in (lo, mid, hi)}
    return picks.pop() if len(picks) == 1 else None


@pytest.fixture(scope="module")
def layer():
    sess = ort.InferenceSession(
        _layer_graph(HORIZON, 17).SerializeToString(), providers=["CPUExecutionProvider"]
    )

    def run(robot, obst, mask, q):
        feed = {"robot": robot, "obstacles": obst, "obstacle_mask": mask, "q": q}
        return sess.run(None, {k: v[None] for k, v in feed.items()})

    return run


TOLERANCE = 0.05


@pytest.fixture(scope="module")
def tie_layer():
    graph = _layer_graph(HORIZON, 17, TOLERANCE)
    sess = ort.InferenceSession(graph.SerializeToString(), providers=["CPUExecutionProvider"])

    def run(robot, obst, mask, q):
        feed = {"robot": robot, "obstacles": obst, "obstacle_mask": mask, "q": q}
        return sess.run(None, {k: v[None] for k, v in feed.items()})

    return run


def test_the_tie_break_takes_the_clear_candidate_most_toward_the_goal_near_the_best_q(tie_layer):
    rng = np.random.default_rng(4)
    checked = changed = 0
    for i in range(160):
        robot, obst, mask, q = _scene(rng, int(rng.integers(0, 9)))
        robot[4:6] = rng.uniform(-6, 6, 2)  # the goal, robot-centred
        q = (q * 0.1).astype(np.float32)  # q spread ~0.03: several candidates within tolerance
        lo, hi = (_first_contact(robot, obst, mask, HORIZON, m) for m in (-1e-3, 1e-3))
        safe = np.isinf(lo)
        if not np.array_equal(safe, np.isinf(hi)) or not safe.any():
            continue  # the clear set is ambiguous, or empty (the fallback: tested above)
        gap = q - (np.max(q[safe]) - TOLERANCE)
        if np.any(np.abs(gap[safe]) < 1e-6):
            continue  # a candidate on the tolerance's edge
        near = safe & (gap >= 0)
        g = robot[4:6].astype(np.float64) / np.linalg.norm(robot[4:6])
        ref = int(np.argmax(np.where(near, UNIT @ g, -np.inf)))
        action, velocity = tie_layer(robot, obst, mask, q)
        assert int(action[0]) == ref, f"scene {i}"
        np.testing.assert_allclose(velocity[0], UNIT[ref] * robot[6], rtol=1e-6, atol=1e-6)
        checked += 1
        changed += ref != int(np.argmax(np.where(safe, q, -np.inf)))
    assert checked >= 100 and changed >= 50  # the tie-break decides in most scenes


@pytest.mark.parametrize("q_tol", [0.0, 0.004])
def test_a_tolerance_in_ticks_scales_with_the_best_clear_q_and_v_pref(q_tol):
    # eps = max(q_tol, k max(q*, 0) (1 - gamma^(dt v_pref))): k ticks of delay at the best
    # clear q, so in q units it is k ticks near the goal (q* ~ 1) and far from it (q* ~ 0.1)
    k, dt, gamma = 1.5, 0.25, 0.9
    graph = _layer_graph(HORIZON, 17, q_tol, q_tolerance_ticks=k, dt=dt, gamma=gamma)
    sess = ort.InferenceSession(graph.SerializeToString(), providers=["CPUExecutionProvider"])
    rng = np.random.default_rng(5)
    checked = changed = 0
    for i in range(200):
        robot, obst, mask, q = _scene(rng, int(rng.integers(0, 6)))
        robot[4:6] = rng.uniform(-6, 6, 2)
        robot[6] = rng.uniform(0.5, 1.5)  # v_pref (m/s)
        scale = rng.choice([-0.3, 0.1, 0.5, 1.0])  # q* of a far goal, a near one, a lost cause
        q = (scale + 0.02 * scale * q).astype(np.float32)
        lo, hi = (_first_contact(robot, obst, mask, HORIZON, m) for m in (-1e-3, 1e-3))
        safe = np.isinf(lo)
        if not np.array_equal(safe, np.isinf(hi)) or not safe.any():
            continue
        best = float(np.max(q[safe]))
        eps = max(q_tol, k * max(best, 0.0) * (1 - gamma ** (dt * float(robot[6]))))
        gap = q - (best - eps)
        if np.any(np.abs(gap[safe]) < 1e-6):
            continue
        near = safe & (gap >= 0)
        g = robot[4:6].astype(np.float64) / np.linalg.norm(robot[4:6])
        ref = int(np.argmax(np.where(near, UNIT @ g, -np.inf)))
        feed = {"robot": robot, "obstacles": obst, "obstacle_mask": mask, "q": q}
        action, _ = sess.run(None, {key: v[None] for key, v in feed.items()})
        assert int(action[0]) == ref, f"scene {i}"
        checked += 1
        changed += ref != int(np.argmax(np.where(safe, q, -np.inf)))
    assert checked >= 120 and changed >= 30


def test_the_tie_break_never_leaves_the_clear_set_and_zero_tolerance_is_the_plain_layer(
    layer, tie_layer
):
    # full speed toward the goal has the best q but is blocked: the tie-break picks among clear
    # candidates only, the most goal-ward of those within the tolerance of the best clear q
    robot = np.array([0, 0, 0, 0, 5, 0, 1.0, 0.3], np.float32)
    obst = np.array([[1.0, 0.0, 0.0, 0.0, 0.3]], np.float32)  # 1 m ahead, still
    q = np.zeros(81, np.float32)
    q[1 + 0 * 5 + 4] = 1.0  # heading 0, full speed: into the obstacle
    q[1 + 2 * 5 + 4] = 0.5  # heading pi/4, full speed: clear
    q[1 + 2 * 5 + 2] = 0.5 + 0.9 * TOLERANCE  # the same heading, slower, a little better q
    action, _ = tie_layer(robot, obst, np.ones(1, np.float32), q)
    assert int(action[0]) == 1 + 2 * 5 + 4
    plain, _ = layer(robot, obst, np.ones(1, np.float32), q)
    assert int(plain[0]) == 1 + 2 * 5 + 2
    zero = ort.InferenceSession(
        _layer_graph(HORIZON, 17, 0.0).SerializeToString(), providers=["CPUExecutionProvider"]
    )
    assert len(zero.get_inputs()) == 4
    assert [n.op_type for n in _layer_graph(HORIZON, 17, 0.0).graph.node] == [
        n.op_type for n in _layer_graph(HORIZON, 17).graph.node
    ]


def test_the_layer_picks_the_best_q_candidate_clear_for_the_horizon(layer):
    rng = np.random.default_rng(0)
    checked = fallback = 0
    for i in range(160):
        # the last 40 scenes are crowded, so that often no candidate is clear (the fallback)
        robot, obst, mask, q = (
            _scene(rng, int(rng.integers(0, 9))) if i < 120 else _scene(rng, 12, spread=1.0)
        )
        ref = _reference(robot, obst, mask, q, HORIZON)
        if ref is None:
            continue
        action, velocity = layer(robot, obst, mask, q)
        assert int(action[0]) == ref, f"scene {i}"
        np.testing.assert_allclose(velocity[0], UNIT[ref] * robot[6], rtol=1e-6, atol=1e-6)
        checked += 1
        fallback += not np.isinf(_first_contact(robot, obst, mask, HORIZON, 0.0)).any()
    assert checked >= 130 and fallback >= 5  # the fallback branch is exercised too


def test_no_obstacles_or_only_padding_leave_the_argmax_of_q(layer):
    rng = np.random.default_rng(1)
    robot, obst, mask, q = _scene(rng, 4)
    for o, m in ((obst[:0], mask[:0]), (obst, np.zeros_like(mask))):
        action, _ = layer(robot, o, m, q)
        assert int(action[0]) == int(np.argmax(q))


def test_an_overlapping_row_allows_only_stopping_or_moving_away(layer):
    robot = np.array([0, 0, 0, 0, 5, 0, 1.0, 0.3], np.float32)
    obst = np.array([[0.5, 0.0, 0.0, 0.0, 0.3]], np.float32)  # 0.1 m inside the robot, ahead
    q = np.zeros(81, np.float32)
    q[1 + 0 * 5 + 4] = 1.0  # the best q drives into it (heading 0, full speed)
    action, velocity = layer(robot, obst, np.ones(1, np.float32), q)
    assert int(action[0]) == 0 and float(velocity[0, 0]) == 0  # stop: q ties, first wins
    q[1 + 8 * 5 + 2] = 0.5  # heading pi (away), third speed
    action, velocity = layer(robot, obst, np.ones(1, np.float32), q)
    assert int(action[0]) == 1 + 8 * 5 + 2 and float(velocity[0, 0]) < 0


@pytest.fixture(scope="module")
def shielded(tmp_path_factory):
    path = tmp_path_factory.mktemp("safety") / "lstm-rl-safety.onnx"
    spec = add_safety(PLAIN, path, horizon_s=HORIZON)
    return path, spec


def test_the_spliced_planner_keeps_q_and_records_the_layer(shielded, make_obs):
    path, spec = shielded
    assert spec.safety_horizon_s == HORIZON
    d = json.loads(onnx.load(str(path)).metadata_props[-1].value)
    assert d["format_version"] == 8
    assert d["safety"] == {"rule": "constant-velocity-contact", "horizon_s": HORIZON}
    plain, safe = Planner.load(PLAIN), Planner.load(path)
    assert plain.spec.safety_horizon_s is None and safe.spec.safety_horizon_s == HORIZON
    assert [i.name for i in onnx.load(str(path)).graph.output] == ["q", "action", "velocity"]
    rng = np.random.default_rng(2)
    for n in (0, 1, 3, 6, 10, 14):
        o = dataclasses.replace(make_obs(rng, n), v_pref=1.0, radius=0.3)
        a, b = plain.step(o, return_q=True), safe.step(o, return_q=True)
        np.testing.assert_array_equal(a.q, b.q)
        if n == 0:
            assert a.action == b.action
    assert ModelSpec.from_dict(d) == spec


def test_the_spliced_planner_is_the_layer_on_the_planners_q(shielded, layer, make_obs):
    path, _ = shielded
    plain, safe = Planner.load(PLAIN), Planner.load(path)
    rng = np.random.default_rng(3)
    for n in (2, 5, 9):
        o = dataclasses.replace(make_obs(rng, n), v_pref=1.0, radius=0.3)
        feed = plain._pack((o,), (plain._history,))  # the inputs the graph saw
        q = plain.step(o, return_q=True).q
        action, _ = layer(feed["robot"][0], feed["obstacles"][0], feed["obstacle_mask"][0], q)
        assert safe.step(o).action == int(action[0])
    # head-on in a corridor: a pedestrian 1.2 m ahead walking at the robot, walls 0.6 m aside
    o = Observation.create(
        robot_pos=[0.0, 0.0],
        robot_vel=[1.0, 0.0],
        goal=[6.0, 0.0],
        obstacles=[[1.2, 0.0, -1.0, 0.0, 0.3]],
        walls=[[-5.0, -0.9, 10.0, -0.9], [-5.0, 0.9, 10.0, 0.9]],
    )
    feed = plain._pack((o,), (plain._history,))
    first = _first_contact(feed["robot"][0], feed["obstacles"][0], feed["obstacle_mask"][0], 1.0, 0)
    cmd = safe.step(o)
    assert np.isinf(first[cmd.action]) or not np.isinf(first).any()


def test_the_layer_is_refused_twice_on_quantized_files_and_for_bad_horizons(shielded, tmp_path):
    path, _ = shielded
    with pytest.raises(ValueError, match=re.escape("already has a safety layer (horizon 1.0 s)")):
        add_safety(path, tmp_path / "x.onnx", horizon_s=2.0)
    for bad in (0.0, -1.0, float("inf"), float("nan")):
        with pytest.raises(ValueError, match="safety horizon: expected a finite number"):
            add_safety(PLAIN, tmp_path / "x.onnx", horizon_s=bad)
    model = onnx.load(str(PLAIN))
    entry = next(p for p in model.metadata_props if p.key == METADATA_KEY)
    d = json.loads(entry.value)
    entry.value = json.dumps({**d, "quantization": "int8-dynamic"})
    with pytest.raises(ValueError, match=re.escape("quantized (int8-dynamic)")):
        add_safety_layer(model, 1.0)
    assert not (tmp_path / "x.onnx").exists()


def test_the_tie_break_makes_the_planner_drive_an_open_goal_at_full_speed(tmp_path, open_goal_time):
    # the network without it crawls at 0.3-0.5 m/s for the first seconds (9.25 s for 8 m)
    spec = add_safety(PLAIN, tmp_path / "tie.onnx", horizon_s=HORIZON, q_tolerance=0.005)
    assert spec.safety_q_tolerance == 0.005
    d = json.loads(onnx.load(str(tmp_path / "tie.onnx")).metadata_props[-1].value)
    assert d["format_version"] == 8
    assert d["safety"] == {
        "rule": "constant-velocity-contact",
        "horizon_s": HORIZON,
        "q_tolerance": 0.005,
    }
    planner = Planner.load(tmp_path / "tie.onnx")
    for heading in (0.3, 2.0, 4.4):
        goal = 8.0 * np.array([np.cos(heading), np.sin(heading)])
        assert open_goal_time(planner, goal, limit_s=20) <= 8.3, heading


def test_the_tie_break_is_refused_without_a_layer_or_with_a_bad_tolerance(tmp_path):
    for bad in (-0.1, float("inf"), float("nan")):
        with pytest.raises(ValueError, match="q tolerance: expected a finite number >= 0"):
            add_safety(PLAIN, tmp_path / "x.onnx", horizon_s=1.0, q_tolerance=bad)
    spec = Planner.load(PLAIN).spec
    with pytest.raises(ValueError, match=re.escape("safety 'q_tolerance' expected a finite")):
        dataclasses.replace(spec, safety_q_tolerance=0.01)  # no layer
    d = json.loads(spec.with_safety(1.0, 0.01).to_json())
    assert ModelSpec.from_dict(d).safety_q_tolerance == 0.01
    with pytest.raises(ValueError, match=re.escape("unknown fields ['q_tolerance']")):
        ModelSpec.from_dict({**d, "format_version": 6})
    with pytest.raises(ValueError, match=re.escape("safety 'q_tolerance' expected a finite")):
        ModelSpec.from_dict({**d, "safety": {**d["safety"], "q_tolerance": -1}})
    assert "q_tolerance" not in json.loads(spec.with_safety(1.0).to_json())["safety"]


def test_splicing_the_bundled_layer_again_gives_the_bundled_graph(tmp_path):
    # the bundled lstm-rl is PLAIN with the 1.5 s layer at 0.01 (unit q, written in format 7):
    # today's exporter must rebuild it node for node and weight for weight
    from cdplan.runtime import bundled_model_path

    add_safety(PLAIN, tmp_path / "again.onnx", horizon_s=1.5, q_tolerance=0.01)
    again, bundled = (
        onnx.load(str(tmp_path / "again.onnx")),
        onnx.load(str(bundled_model_path("lstm-rl"))),
    )
    assert [(n.op_type, n.input, n.output) for n in again.graph.node] == [
        (n.op_type, n.input, n.output) for n in bundled.graph.node
    ]
    weights = {i.name: onnx.numpy_helper.to_array(i) for i in bundled.graph.initializer}
    assert len(again.graph.initializer) == len(weights)
    for init in again.graph.initializer:
        np.testing.assert_array_equal(onnx.numpy_helper.to_array(init), weights[init.name])


def test_the_tolerance_in_ticks_is_format_8_and_checked(tmp_path):
    spec = add_safety(
        PLAIN, tmp_path / "ticks.onnx", horizon_s=1.5, q_tolerance=0.01, q_tolerance_ticks=1.0
    )
    assert (spec.safety_q_tolerance, spec.safety_q_tolerance_ticks) == (0.01, 1.0)
    d = json.loads(onnx.load(str(tmp_path / "ticks.onnx")).metadata_props[-1].value)
    assert d["format_version"] == 8 and d["safety"]["q_tolerance_ticks"] == 1.0
    assert Planner.load(tmp_path / "ticks.onnx").spec == spec
    doc = onnx.load(str(tmp_path / "ticks.onnx")).doc_string
    assert "tie-break within the larger of 0.01 of q and 1 ticks of delay" in doc
    # without ticks the block is what format 7 wrote, so those files read the same in either
    assert "q_tolerance_ticks" not in json.loads(spec.with_safety(1.5, 0.01).to_json())["safety"]
    with pytest.raises(ValueError, match=re.escape("unknown fields ['q_tolerance_ticks']")):
        ModelSpec.from_dict({**d, "format_version": 7})
    bad = {**d, "safety": {**d["safety"], "q_tolerance_ticks": -1}}
    with pytest.raises(ValueError, match=re.escape("safety 'q_tolerance_ticks' expected a finite")):
        ModelSpec.from_dict(bad)
    plain = Planner.load(PLAIN).spec
    with pytest.raises(ValueError, match=re.escape("safety 'q_tolerance_ticks' expected a finite")):
        dataclasses.replace(plain, safety_q_tolerance_ticks=1.0)  # no layer
    with pytest.raises(ValueError, match="q tolerance in ticks: expected a finite number >= 0"):
        add_safety(PLAIN, tmp_path / "x.onnx", horizon_s=1.0, q_tolerance_ticks=float("nan"))
    assert not (tmp_path / "x.onnx").exists()


def test_format_6_safety_block_is_checked():
    d = json.loads(Planner.load(PLAIN).spec.with_safety(0.5).to_json())
    assert ModelSpec.from_dict(d).safety_horizon_s == 0.5
    for block, message in (
        ({"rule": "ttc", "horizon_s": 1.0}, "field 'rule' expected one of"),
        ({"rule": "constant-velocity-contact"}, "missing field 'horizon_s'"),
        ({"rule": "constant-velocity-contact", "horizon_s": 0}, "'horizon_s' expected a number"),
        ({"rule": "constant-velocity-contact", "horizon_s": 1, "x": 1}, "unknown fields ['x']"),
    ):
        with pytest.raises(ValueError, match=re.escape(message)):
            ModelSpec.from_dict({**d, "safety": block})
    with pytest.raises(ValueError, match=re.escape("unknown fields ['safety']")):
        ModelSpec.from_dict({**d, "format_version": 5})
