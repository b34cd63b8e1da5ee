"""ORCA: the obstacles' per-agent view (ObstacleCrowd) and the robot's ORCA policy."""

from __future__ import annotations

import re

import numpy as np
import pyrvo
import pytest

from cdplan.runtime import Observation
from cdplan.sim import CrowdNavEnv, ObstacleCrowd, ORCAPolicy, StraightPolicy, swept_distances
from cdplan.sim.policies import PlannerPolicy, Policy

PARAMS = (10.0, 10, 5.0, 5.0)


def _min_pair_gap(positions, radii):
    n = len(positions)
    gaps = [
        np.linalg.norm(positions[i] - positions[j]) - radii[i] - radii[j]
        for i in range(n)
        for j in range(i + 1, n)
    ]
    return min(gaps)


@pytest.mark.parametrize("offset", [0.0, 0.05])
def test_two_agents_head_on_do_not_collide(offset):
    crowd = ObstacleCrowd([(-3.0, offset), (3.0, 0.0)], [(3.0, offset), (-3.0, 0.0)])
    gaps = []
    for _ in range(120):
        p0 = crowd.positions.copy()
        v = crowd.plan().copy()
        # swept gap of the pair during the step
        gaps.append(swept_distances((p0[1] - p0[0])[None], (v[1] - v[0])[None], 0.25, 0.6)[0])
        assert np.all(np.linalg.norm(v, axis=1) <= 1.0 + 1e-5)  # max_speed = v_pref
        crowd.advance()
    assert min(gaps) > 0.0
    if offset:  # an asymmetric start resolves; both arrive (within their radius)
        assert crowd.reached_goal().all()


def test_obstacles_slow_near_goal_and_stop_there():
    crowd = ObstacleCrowd([(0.0, 0.0)], [(3.0, 0.0)])
    speeds = [float(np.linalg.norm(crowd.step()[0])) for _ in range(40)]
    assert speeds[0] == pytest.approx(1.0, abs=1e-5)
    assert speeds[-1] < 1e-3 and np.linalg.norm(crowd.positions[0] - (3, 0)) < 1e-3
    assert np.all(np.diff(speeds[10:]) <= 1e-6)  # monotone slow-down within 1 m


def _reference_plan(positions, velocities, goals, radii, v_pref, robot=None):
    """CrowdNav's ORCA policy, literally: a fresh RVO2 simulator per obstacle per step."""
    out = []
    n = len(positions)
    for i in range(n):
        sim = pyrvo.RVOSimulator(0.25, *PARAMS, 0.3, 1.0)
        sim.add_agent(
            tuple(positions[i]), *PARAMS, radii[i] + 0.01, v_pref[i], tuple(velocities[i])
        )
        for j in range(n):
            if j != i:
                sim.add_agent(
                    tuple(positions[j]), *PARAMS, radii[j] + 0.01, 1.0, tuple(velocities[j])
                )
        if robot is not None:
            sim.add_agent(tuple(robot[0]), *PARAMS, 0.3 + 0.01, 1.0, tuple(robot[1]))
        d = goals[i] - positions[i]
        speed = np.linalg.norm(d)
        sim.set_agent_pref_velocity(0, tuple(d / speed if speed > 1 else d))
        for k in range(1, sim.get_num_agents()):
            sim.set_agent_pref_velocity(k, (0.0, 0.0))
        sim.do_step()
        out.append(sim.get_agent_velocity(0).to_tuple())
    return np.array(out)


@pytest.mark.parametrize("visible", [False, True])
def test_persistent_simulators_match_crowdnav_reference(visible):
    env = CrowdNavEnv(obstacles=6, robot_visible=visible)
    obs, _ = env.reset(seed=4)
    pol = ORCAPolicy()
    pol.reset()
    for _ in range(30):
        c = env.crowd
        robot = (env.robot_pos.copy(), env.robot_vel.copy()) if visible else None
        ref = _reference_plan(c.positions, c.velocities, c.goals, c.radii, c.v_pref, robot)
        got = c.plan(env.robot_pos, env.robot_vel).copy()
        np.testing.assert_allclose(got, ref, atol=1e-6)
        obs, _r, term, trunc, _ = env.step(pol(obs))
        if term or trunc:
            break


def test_invisible_robot_is_ignored_visible_robot_is_avoided():
    # An obstacle walks straight at a robot standing still in its way.
    def run(visible):
        crowd = ObstacleCrowd([(0.0, 3.0)], [(0.0, -3.0)], robot_visible=visible)
        gaps = []
        for _ in range(40):
            crowd.step(np.zeros(2), np.zeros(2))
            gaps.append(np.linalg.norm(crowd.positions[0]) - 0.6)
        return min(gaps)

    assert run(False) < 0  # walks through the invisible robot
    assert run(True) > 0  # avoids it


def test_orca_policy_avoids_a_reciprocal_crowd():
    # With a visible robot every agent runs ORCA: nobody collides.
    env = CrowdNavEnv(obstacles=5, robot_visible=True)
    pol = ORCAPolicy()
    outcomes = []
    for seed in range(20):
        obs, _ = env.reset(seed=seed)
        pol.reset()
        while True:
            v = pol(obs)
            assert np.linalg.norm(v) <= 1.0 + 1e-5
            obs, _r, term, trunc, info = env.step(v)
            if term or trunc:
                outcomes.append(info["outcome"])
                break
    assert outcomes.count("collision") == 0
    assert outcomes.count("success") >= 18


def test_orca_policy_head_on_and_layouts():
    obs = Observation.create(
        robot_pos=(0, -4),
        robot_vel=(0, 1),
        goal=(0, 4),
        obstacles=[(0.05, -2.0, 0.0, -1.0, 0.3)],
    )
    v = ORCAPolicy()(obs)
    assert v[1] < 1.0 and abs(v[0]) > 1e-3  # deviates from straight ahead
    d = obs.to_dict(max_obstacles=3)
    np.testing.assert_allclose(ORCAPolicy()(d), v, atol=1e-6)  # padded mapping: same command
    free = Observation.create(robot_pos=(0, -4), robot_vel=(0, 0), goal=(0, 4))
    np.testing.assert_allclose(ORCAPolicy()(free), [0, 1], atol=1e-6)
    with pytest.raises(ValueError, match=re.escape("safety_space")):
        ORCAPolicy(safety_space=-1)


def test_orca_safety_space_grows_every_radius():
    pol = ORCAPolicy(safety_space=0.15)
    obs = Observation.create(
        robot_pos=(0, 0), robot_vel=(0, 0), goal=(0, 8), obstacles=[(2.0, 1.0, 0, 0, 0.3)]
    )
    pol(obs)
    assert pol._sim.get_agent_radius(0) == pytest.approx(0.46, abs=1e-6)
    assert pol._sim.get_agent_radius(1) == pytest.approx(0.46, abs=1e-6)


def test_straight_policy():
    pol = StraightPolicy()
    obs = Observation.create(robot_pos=(0, -4), robot_vel=(0, 0), goal=(0, 4))
    np.testing.assert_allclose(pol(obs), [0, 1])
    near = Observation.create(robot_pos=(0, 3.5), robot_vel=(0, 0), goal=(0, 4))
    np.testing.assert_allclose(pol(near), [0, 0.5])  # goal - position within 1 m


def test_policy_protocol_and_planner_adapter():
    class Command:
        def __init__(self, v):
            self.velocity = v

    class FakePlanner:
        resets = 0

        def reset(self):
            self.resets += 1

        def step(self, obs):
            return Command(np.array([0.1, 0.2]))

    fake = FakePlanner()
    pol = PlannerPolicy(fake)
    assert isinstance(pol, Policy) and isinstance(ORCAPolicy(), Policy)
    pol.reset()
    assert fake.resets == 1
    np.testing.assert_allclose(pol({}), [0.1, 0.2])
    with pytest.raises(ValueError, match=re.escape("planner")):
        PlannerPolicy(object())
