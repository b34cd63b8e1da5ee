"""An episode refuses a model planner whose tick differs from the env's (one arrival rule too)."""

from __future__ import annotations

import re

import numpy as np
import pytest

from cdplan import Planner
from cdplan.runtime import goal_reached
from cdplan.sim import CrowdNavEnv, PlannerPolicy, make_cases, run_episode


def test_a_model_at_another_tick_is_refused():
    env = CrowdNavEnv("circle-crossing", 5, time_step=0.1)
    policy = PlannerPolicy(Planner.load("cd-lstm-rl"))
    (case,) = make_cases("circle-crossing", 1, 5, "test", 0)
    msg = (
        "policy: the model's dt 0.25 s (its spec) differs from the env's time_step 0.1 s; "
        "a model plans at the tick it was trained at"
    )
    with pytest.raises(ValueError, match=re.escape(msg)):
        run_episode(env, policy, case=case)


def test_the_env_uses_the_runtime_arrival_rule():
    assert goal_reached(np.array([0.0, 0.0]), np.array([0.29, 0.0]), 0.3)
    # strict, as in CrowdNav
    assert not goal_reached(np.array([0.0, 0.0]), np.array([0.3, 0.0]), 0.3)
