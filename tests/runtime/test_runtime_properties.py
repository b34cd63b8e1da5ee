"""Property-based tests over random valid observations (hypothesis)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from cdplan.runtime import Observation, Planner, action_set

coord = st.floats(-20.0, 20.0, allow_nan=False, width=32)
speed = st.floats(-2.0, 2.0, allow_nan=False, width=32)


@st.composite
def observations(draw, max_obstacles: int = 12) -> Observation:
    n = draw(st.integers(0, max_obstacles))
    pos = draw(arrays(np.float64, (n, 2), elements=coord))
    vel = draw(arrays(np.float64, (n, 2), elements=speed))
    rad = draw(arrays(np.float64, (n, 1), elements=st.floats(0.0, 1.0, width=32)))
    return Observation.create(
        robot_pos=[draw(coord), draw(coord)],
        robot_vel=[draw(speed), draw(speed)],
        goal=[draw(coord), draw(coord)],  # may equal robot_pos: goal frame degenerates
        v_pref=draw(st.floats(0.0, 2.0, width=32)),
        radius=draw(st.floats(0.0, 1.0, width=32)),
        obstacles=np.concatenate([pos, vel, rad], axis=1),
    )


SETTINGS = settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)


@pytest.fixture(scope="module")
def planners(model_dir):
    return {s: Planner.load(model_dir / f"{s}.onnx") for s in ("causal", "v5", "v6")}


@SETTINGS
@given(
    obs=st.lists(observations(), min_size=1, max_size=3),
    state=st.sampled_from(["causal", "v5", "v6"]),
)
def test_never_nan_and_always_a_model_action(planners, obs, state):
    planner = planners[state]
    planner.reset()
    for o in obs:
        cmd = planner.step(o, return_q=True)
        assert np.all(np.isfinite(cmd.velocity))
        if cmd.reached:  # within the robot radius of the goal: stop, no graph run
            assert cmd.action == 0 and cmd.q is None and not cmd.velocity.any()
            continue
        assert np.all(np.isfinite(cmd.q))
        assert 0 <= cmd.action < 81
        np.testing.assert_allclose(cmd.velocity, action_set(o.v_pref)[cmd.action], atol=1e-5)


@SETTINGS
@given(
    obs=st.lists(observations(), min_size=1, max_size=4),
    state=st.sampled_from(["causal", "v5", "v6"]),
)
def test_step_batch_equals_looped_step(model_dir, planners, obs, state):
    batch = planners[state]
    batch.reset()
    single = Planner.from_session(batch.session)
    for cmd, o in zip(batch.step_batch(obs, return_q=True), obs, strict=True):
        single.reset()
        ref = single.step(o, return_q=True)
        if ref.reached:
            assert cmd.reached and cmd.q is None and not cmd.velocity.any()
            continue
        scale = max(1.0, float(np.abs(ref.q).max()))
        np.testing.assert_allclose(cmd.q, ref.q, atol=1e-5 * scale)
        top2 = np.sort(ref.q)[-2:]
        if top2[1] - top2[0] >= 1e-5 * scale:
            assert cmd.action == ref.action


huge = st.floats(-1e300, 1e300, allow_nan=False, allow_infinity=False)


@SETTINGS
@given(
    pos=st.tuples(huge, huge),
    goal=st.tuples(huge, huge),
    obstacle=st.tuples(huge, huge, huge, huge, st.floats(0.0, 1e300)),
    state=st.sampled_from(["causal", "v5", "v6"]),
)
def test_no_finite_input_gives_a_non_finite_command(planners, pos, goal, obstacle, state):
    planner = planners[state]
    planner.reset()
    o = Observation.create(
        robot_pos=pos, robot_vel=[0.0, 0.0], goal=goal, v_pref=1.0, obstacles=[obstacle]
    )
    cmd = planner.step(o)
    assert np.all(np.isfinite(cmd.velocity)) and 0 <= cmd.action < 81
