"""Robot-centred packing: the same scene far from the world origin gives the same decisions.

docs/runtime.md, "Outside the arena" / "Frames": ``pack_inputs`` subtracts the current robot
position in float64 before the float32 cast, so UTM-scale coordinates (1e6-1e7 m) decide as
the same scene at the origin. Bundled models need only the base install; the history variants
(v5: past action, v6: past observation) come from the torch-exported fixtures when available.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import onnxruntime as ort
import pytest

from cdplan.runtime import (
    OBSTACLE_POS,
    Observation,
    Planner,
    bundled_model_path,
)

OFFSETS = [(4.5e5, 5.2e6), (1e7, -1e7), (-1e7, 1e7)]
TICKS = 4
ROBOTS = 3


def shifted(o: Observation, offset: np.ndarray) -> Observation:
    obst = o.obstacles.copy()
    obst[:, OBSTACLE_POS] += offset
    return Observation.create(
        robot_pos=o.robot_pos + offset,
        robot_vel=o.robot_vel,
        goal=o.goal + offset,
        v_pref=o.v_pref,
        radius=o.radius,
        obstacles=obst,
    )


def _planner(name, model_dir_factory) -> Planner:
    if name in ("cd-lstm-rl", "lstm-rl"):
        if not bundled_model_path(name).is_file():
            pytest.skip(f"bundled model {name!r} not installed")
        return Planner.load(name)
    return Planner.load(model_dir_factory() / f"{name}.onnx")


@pytest.fixture
def model_dir_factory(request):
    return lambda: request.getfixturevalue("model_dir")


def _episodes(make_obs, seed: int) -> list[list[Observation]]:
    """ROBOTS episodes of TICKS ticks each (obstacle counts 0..9, 0 included)."""
    rng = np.random.default_rng(seed)
    return [
        [make_obs(rng, int(rng.integers(0, 10)) * (t != 1)) for t in range(TICKS)]
        for _ in range(ROBOTS)
    ]


@pytest.mark.parametrize("name", ["cd-lstm-rl", "lstm-rl", "v5", "v6"])
@pytest.mark.parametrize("offset", OFFSETS, ids=["utm", "1e7,-1e7", "-1e7,1e7"])
def test_far_scene_decides_as_at_the_origin(name, offset, make_obs, model_dir_factory):
    planner = _planner(name, model_dir_factory)
    far = Planner.from_session(planner.session)
    off = np.asarray(offset)
    lo, hi = planner.spec.v_pref_interval
    rlo, rhi = planner.spec.radius_interval

    def trained(o: Observation) -> Observation:  # the bundled models know v_pref 1, radius 0.3
        v, r = min(max(o.v_pref, lo), hi), min(max(o.radius, rlo), rhi)
        return dataclasses.replace(o, v_pref=v, radius=r)

    for seed in range(3):
        episodes = [[trained(o) for o in robot] for robot in _episodes(make_obs, seed)]
        for robot in episodes:  # step: one robot, history across the episode's ticks
            planner.reset()
            far.reset()
            for o in robot:
                a = planner.step(o, return_q=True)
                b = far.step(shifted(o, off), return_q=True)
                assert a.action == b.action
                np.testing.assert_array_equal(a.velocity, b.velocity)
                np.testing.assert_allclose(a.q, b.q, rtol=0, atol=1e-5)
        planner.reset()
        far.reset()
        for t in range(TICKS):  # step_batch: the robots together
            near = planner.step_batch([e[t] for e in episodes], return_q=True)
            away = far.step_batch([shifted(e[t], off) for e in episodes], return_q=True)
            assert [c.action for c in near] == [c.action for c in away]
            for a, b in zip(near, away, strict=True):
                np.testing.assert_allclose(a.q, b.q, rtol=0, atol=1e-5)


def test_world_frame_float32_would_not(make_obs):
    """Why: the same graph fed world-frame float32 at UTM scale gets q far off (positions are
    rounded to 0.5 m at 5.2e6 m), while the runtime's packing gets the origin's q."""
    if not bundled_model_path("lstm-rl").is_file():
        pytest.skip("bundled model 'lstm-rl' not installed")
    planner = Planner.load("lstm-rl")
    sess = ort.InferenceSession(str(bundled_model_path("lstm-rl")))
    off = np.array([4.5e5, 5.2e6])
    rng = np.random.default_rng(0)
    worst = 0.0
    for _ in range(5):
        o = dataclasses.replace(make_obs(rng, 6), v_pref=1.0, radius=0.3)  # the trained robot
        far = shifted(o, off)
        world = {
            "robot": far.robot_vector()[None].astype(np.float32),
            "obstacles": far.obstacles[None].astype(np.float32),
            "obstacle_mask": np.ones((1, 6), np.float32),
        }
        q_world = sess.run(["q"], world)[0][0]
        q = planner.step(far, return_q=True).q
        np.testing.assert_allclose(q, planner.step(o, return_q=True).q, rtol=0, atol=1e-5)
        worst = max(worst, float(np.abs(q_world - q).max()))
    assert worst > 1e-2
