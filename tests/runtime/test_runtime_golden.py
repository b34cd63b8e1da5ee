"""The bundled planners' decisions on recorded simulator ticks are pinned (golden fixture).

``tests/runtime/data/golden_bundled.npz`` was written by ``tools/record_golden.py`` with the
runtime as it was before its input packing was rewritten: observations of 9 seeded
circle-crossing episodes (0..10 obstacles) and, for both bundled models, each tick's action,
velocity and q. Replaying them through ``Planner.step`` (reset at each episode start) must give
the same action and velocity on every tick whose goal is inside the model's trained goal
distance, and q within 1e-5. The few ticks where the robot has drifted past it (8.0-8.2 m
right after the start) get the far-goal carrot by design: there the recorded command is
replayed with the carrot goal. Base install only: the fixture
holds the observations, no simulator or torch is needed.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from cdplan.runtime import Observation, Planner, bundled_model_path, intermediate_goal

GOLDEN = Path(__file__).parent / "data" / "golden_bundled.npz"
MODELS = ("cd-lstm-rl", "lstm-rl")


def bundled_planner(model: str) -> Planner:
    """The bundled planner ``model``; skips the test where it is not installed."""
    if not bundled_model_path(model).is_file():
        pytest.skip(f"bundled model {model!r} not installed")
    return Planner.load(model)


def golden_ticks() -> tuple[dict[str, np.ndarray], list[Observation]]:
    """The fixture's arrays and its ticks as observations, in recording order."""
    with np.load(GOLDEN, allow_pickle=False) as f:
        d = {k: f[k] for k in f.files}
    ends = np.cumsum(d["n_obstacles"])
    rows = np.split(d["obstacles"], ends[:-1])
    obs = [
        Observation.create(
            robot_pos=d["robot_pos"][t],
            robot_vel=d["robot_vel"][t],
            goal=d["goal"][t],
            v_pref=d["v_pref"][t],
            radius=d["radius"][t],
            obstacles=rows[t],
        )
        for t in range(d["episode_start"].size)
    ]
    return d, obs


def test_fixture_covers_open_space_and_crowds():
    d, obs = golden_ticks()
    counts = {o.n_obstacles for o in obs}
    assert 0 in counts and 10 in counts and len(obs) >= 300
    assert int(d["episode_start"].sum()) >= 5 and bool(d["episode_start"][0])


@pytest.mark.parametrize("model", MODELS)
def test_step_replays_the_recorded_decisions(model):
    planner = bundled_planner(model)
    d, obs = golden_ticks()
    actions, velocities, qs = [], [], []
    for start, o in zip(d["episode_start"], obs, strict=True):
        if start:
            planner.reset()
        cmd = planner.step(o, return_q=True)
        actions.append(cmd.action)
        velocities.append(cmd.velocity)
        qs.append(cmd.q)
    dist = np.hypot(*(d["goal"] - d["robot_pos"]).T)
    inside = dist <= planner.spec.goal_range_m
    assert 0 < (~inside).sum() < 0.2 * inside.size  # the fixture has both kinds of tick
    np.testing.assert_array_equal(np.array(actions)[inside], d[f"{model}/action"][inside])
    np.testing.assert_array_equal(np.array(velocities)[inside], d[f"{model}/velocity"][inside])
    np.testing.assert_allclose(np.array(qs)[inside], d[f"{model}/q"][inside], rtol=0, atol=1e-5)


@pytest.mark.parametrize("model", MODELS)
def test_out_of_range_ticks_see_the_carrot(model):
    """Past the trained distance the command is the graph's decision for the carrot goal."""
    planner = bundled_planner(model)
    _, obs = golden_ticks()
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
