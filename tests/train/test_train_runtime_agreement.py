"""The runtime's history equals the trainer's, tick by tick, on a recorded simulator episode.

The Planner packs its history inputs from its own HistoryBuffer; the trainer builds the same
inputs with ``cdplan.train.causal.decision_history``. Feeding the trainer's inputs to the torch
``DecisionModule`` must give the q values the Planner got from the exported graph.
"""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("gymnasium")

from cdplan.runtime import Observation, Planner  # noqa: E402
from cdplan.sim import CrowdNavEnv  # noqa: E402
from cdplan.train import DecisionModule  # noqa: E402
from cdplan.train.causal import decision_history, history_buffer, pad_obstacles  # noqa: E402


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
        buf.begin(obs)
        hist = decision_history(module.spec, buf, max_obstacles)
        o, m = pad_obstacles(obs, max_obstacles)
        inputs = [obs.robot_vector().astype(np.float32), o, m, *hist]
        with torch.no_grad():
            q, _, _ = module(*[torch.from_numpy(np.asarray(x))[None] for x in inputs])
        np.testing.assert_allclose(cmd.q, q[0].numpy(), atol=1e-5)
        buf.push(obs, cmd.velocity)
        raw, _, terminated, truncated, _ = env.step(cmd.velocity)
        if terminated or truncated:
            break
    env.close()
