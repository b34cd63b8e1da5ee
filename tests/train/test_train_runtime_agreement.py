"""The runtime's history equals the trainer's, tick by tick, on a recorded simulator episode.

The Planner packs its history inputs from its own HistoryBuffer; the trainer builds the same
inputs from its own ``cdplan.train.causal.history_buffer`` (deeper: it also serves C_t) with the
same ``pack_inputs``. Feeding the trainer's inputs to the torch ``DecisionModule`` must give the
q values the Planner got from the exported graph.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("gymnasium")

from cdplan.runtime import (  # noqa: E402
    Observation,
    Planner,
    intermediate_goal,
    pack_inputs,
)
from cdplan.sim import CrowdNavEnv  # noqa: E402
from cdplan.train import DecisionModule  # noqa: E402
from cdplan.train.causal import history_buffer  # noqa: E402


@pytest.mark.parametrize("state", ["v5", "v6"])
def test_history_agrees_with_the_trainer_tick_by_tick(model_dir, state):
    torch.manual_seed(0)  # the same weights as the exported fixture
    module = DecisionModule(backbone="lstm-rl", state=state).eval()
    planner = Planner.load(model_dir / f"{state}.onnx")
    env = CrowdNavEnv(scenario="circle-crossing", obstacles=(2, 6), action_mode="velocity")
    raw, _ = env.reset(seed=7)
    buf = history_buffer(module.spec)
    max_obstacles = env.max_obstacles
    planner.reset()
    for _tick in range(30):
        obs = Observation.create(**raw)
        cmd = planner.step(raw, return_q=True)
        if cmd.reached:
            break
        # what the planner's graph saw: the far-goal carrot replaces a goal past the trained
        # distance (the untrained robot may drift there); docs/runtime.md
        carrot = intermediate_goal(
            obs.robot_pos, obs.goal, range_m=planner.spec.goal_range_m, carrot_m=planner.carrot_m
        )
        obs = dataclasses.replace(obs, goal=carrot)
        buf.begin(obs)
        feed = pack_inputs(module.spec, [obs], histories=[buf], rows=max_obstacles)
        with torch.no_grad():
            q, _, _ = module(*(torch.from_numpy(x) for x in feed.values()))
        np.testing.assert_allclose(cmd.q, q[0].numpy(), atol=1e-5)
        buf.push(obs, cmd.velocity)
        raw, _, terminated, truncated, _ = env.step(cmd.velocity)
        if terminated or truncated:
            break
    env.close()
