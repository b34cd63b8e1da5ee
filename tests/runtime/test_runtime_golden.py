"""Shipped planners' decisions on recorded simulator ticks are pinned (golden fixtures).

Five fixtures, all written by ``tools/record_golden.py`` (its docstring has the layout):

* ``data/golden_bundled.npz``: the bundled planners (scenario mix with the 1.5 s safety layer
  and its goal-progress tie-break, spec format 7): 13 seeded episodes, circle-crossing at 0..10
  obstacles and one each of open, pillars, corridor and doorway (walls). Replaying them through
  ``Planner.step`` (reset at each episode start) must give the same action and velocity on
  every tick and q within 1e-5.
* ``data/mix4-tie01/golden.npz``: the causal planner bundled in sessions 15-17 (the ``mix4``
  network at 8000 episodes with the same layer, the file ``data/mix4-tie01/cd-lstm-rl.onnx``),
  recorded the same way when it was bundled: it must still load by path and decide as
  recorded (its ``lstm-rl`` keys are today's bundled non-causal file, pinned above).
* ``data/mix3-safety1/golden.npz``: the planners bundled in sessions 13-14 (the ``mix3``
  networks with the 1 s layer, spec format 6, the files ``data/mix3-safety1/*.onnx``),
  recorded the same way: they must still load by path and decide as recorded.
* ``data/mix3/golden.npz``: the same networks before the safety layer (spec format 5, the
  files ``data/mix3/*.onnx``, bundled until session 13), recorded the same way.
* ``data/arena/golden.npz``: the previously bundled arena planners, kept as files in
  ``data/arena/`` (spec format 3): they must still load by path and decide as they did when the
  fixture was recorded, before the runtime's input packing was rewritten. That recording
  predates the far-goal carrot: on the few ticks where the robot has drifted past the model's
  trained goal distance (8.0-8.2 m right after the start) the command is the graph's decision
  for the carrot goal instead, checked separately.

Base install only: the fixtures hold the observations, no simulator or torch is needed.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from cdplan.runtime import Observation, Planner, bundled_model_path, intermediate_goal

DATA = Path(__file__).parent / "data"
BUNDLED_FIXTURE = DATA / "golden_bundled.npz"
ARENA_FIXTURE = DATA / "arena" / "golden.npz"
MIX3_FIXTURE = DATA / "mix3" / "golden.npz"
MIX3_SAFETY1_FIXTURE = DATA / "mix3-safety1" / "golden.npz"
MIX4_TIE01_FIXTURE = DATA / "mix4-tie01" / "golden.npz"
MODELS = ("cd-lstm-rl", "lstm-rl")


def golden_ticks(path: Path) -> tuple[dict[str, np.ndarray], list[Observation]]:
    """A fixture's arrays and its ticks as observations, in recording order."""
    with np.load(path, allow_pickle=False) as f:
        d = {k: f[k] for k in f.files}
    t = d["episode_start"].size
    rows = np.split(d["obstacles"], np.cumsum(d["n_obstacles"])[:-1])
    n_walls = d.get("n_walls", np.zeros(t, np.int64))
    walls = np.split(d.get("walls", np.zeros((0, 4), np.float32)), np.cumsum(n_walls)[:-1])
    obs = [
        Observation.create(
            robot_pos=d["robot_pos"][i],
            robot_vel=d["robot_vel"][i],
            goal=d["goal"][i],
            v_pref=d["v_pref"][i],
            radius=d["radius"][i],
            obstacles=rows[i],
            walls=walls[i],
        )
        for i in range(t)
    ]
    return d, obs


def replay(planner: Planner, d: dict[str, np.ndarray], obs: list[Observation]) -> tuple:
    """``(actions, velocities, qs)`` of ``planner`` over the fixture, reset at episode starts."""
    actions, velocities, qs = [], [], []
    for start, o in zip(d["episode_start"], obs, strict=True):
        if start:
            planner.reset()
        cmd = planner.step(o, return_q=True)
        actions.append(cmd.action)
        velocities.append(cmd.velocity)
        qs.append(cmd.q)
    return np.array(actions), np.array(velocities), np.array(qs)


def assert_replays(planner: Planner, model: str, fixture: Path) -> None:
    """Same action and velocity on every tick of ``fixture`` as recorded for ``model``, and q
    within 1e-5."""
    d, obs = golden_ticks(fixture)
    actions, velocities, qs = replay(planner, d, obs)
    np.testing.assert_array_equal(actions, d[f"{model}/action"])
    np.testing.assert_array_equal(velocities, d[f"{model}/velocity"])
    np.testing.assert_allclose(qs, d[f"{model}/q"], rtol=0, atol=1e-5)


def test_fixtures_cover_open_space_crowds_and_walls():
    for path in (
        BUNDLED_FIXTURE,
        ARENA_FIXTURE,
        MIX3_FIXTURE,
        MIX3_SAFETY1_FIXTURE,
        MIX4_TIE01_FIXTURE,
    ):
        d, obs = golden_ticks(path)
        counts = {o.n_obstacles for o in obs}
        assert 0 in counts and 10 in counts and len(obs) >= 300
        assert int(d["episode_start"].sum()) >= 5 and bool(d["episode_start"][0])
    _, obs = golden_ticks(BUNDLED_FIXTURE)
    assert max(o.n_walls for o in obs) == 2


@pytest.fixture(params=MODELS)
def bundled(request) -> tuple[str, Planner]:
    """``(name, planner)`` of each bundled model (skipped when not installed)."""
    if not bundled_model_path(request.param).is_file():
        pytest.skip(f"bundled model {request.param!r} not installed")
    return request.param, Planner.load(request.param)


@pytest.fixture(params=MODELS)
def arena(request) -> tuple[str, Planner]:
    """``(name, planner)`` of each previously bundled arena model, loaded by path."""
    return request.param, Planner.load(DATA / "arena" / f"{request.param}.onnx")


@pytest.mark.parametrize("model", MODELS)
def test_files_before_the_safety_layer_load_by_path_and_decide_as_recorded(model):
    planner = Planner.load(DATA / "mix3" / f"{model}.onnx")
    assert planner.spec.safety_horizon_s is None and planner.spec.wall_rows.points == 5
    assert_replays(planner, model, MIX3_FIXTURE)


@pytest.mark.parametrize("model", MODELS)
def test_files_with_the_1s_layer_load_by_path_and_decide_as_recorded(model):
    planner = Planner.load(DATA / "mix3-safety1" / f"{model}.onnx")
    assert planner.spec.safety_horizon_s == 1.0 and planner.spec.safety_q_tolerance == 0
    assert_replays(planner, model, MIX3_SAFETY1_FIXTURE)


def test_the_causal_file_of_sessions_15_17_loads_by_path_and_decides_as_recorded():
    planner = Planner.load(DATA / "mix4-tie01" / "cd-lstm-rl.onnx")
    assert planner.spec.safety_horizon_s == 1.5 and planner.spec.safety_q_tolerance == 0.01
    assert planner.spec.training["config"]["rl_episodes"] == 8000
    assert_replays(planner, "cd-lstm-rl", MIX4_TIE01_FIXTURE)


def test_bundled_step_replays_the_recorded_decisions(bundled):
    model, planner = bundled
    assert planner.spec.safety_horizon_s == 1.5 and planner.spec.safety_q_tolerance == 0.01
    assert_replays(planner, model, BUNDLED_FIXTURE)


def test_previous_bundled_files_load_by_path_and_decide_as_recorded(arena):
    model, planner = arena
    assert planner.spec.wall_rows.points == 1  # format 3: one nearest point per wall
    d, obs = golden_ticks(ARENA_FIXTURE)
    actions, velocities, qs = replay(planner, d, obs)
    dist = np.hypot(*(d["goal"] - d["robot_pos"]).T)
    inside = dist <= planner.spec.goal_range_m
    assert 0 < (~inside).sum() < 0.2 * inside.size  # the fixture has both kinds of tick
    np.testing.assert_array_equal(actions[inside], d[f"{model}/action"][inside])
    np.testing.assert_array_equal(velocities[inside], d[f"{model}/velocity"][inside])
    np.testing.assert_allclose(qs[inside], d[f"{model}/q"][inside], rtol=0, atol=1e-5)


def test_previous_files_see_the_carrot_past_their_trained_distance(arena):
    """Past the trained distance the command is the graph's decision for the carrot goal."""
    _, planner = arena
    _, obs = golden_ticks(ARENA_FIXTURE)
    r = planner.spec.goal_range_m
    checked = 0
    for o in obs:
        if np.hypot(*(o.goal - o.robot_pos)) <= r:
            continue
        carrot = intermediate_goal(o.robot_pos, o.goal, range_m=r, carrot_m=planner.carrot_m)
        assert np.hypot(*(carrot - o.robot_pos)) <= r
        planner.reset()
        got = planner.step(o, return_q=True)
        planner.reset()
        want = planner.step(dataclasses.replace(o, goal=carrot), return_q=True)
        assert got.action == want.action and np.array_equal(got.q, want.q)
        checked += 1
    assert checked > 0
