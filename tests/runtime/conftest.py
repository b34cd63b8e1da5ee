"""Planner graphs for the runtime tests: untrained decision modules exported once per session.

Exporting needs torch (the ``[train]`` extra); the runtime under test never imports it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cdplan.runtime import Observation


@pytest.fixture(scope="session")
def model_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    torch = pytest.importorskip("torch")
    from cdplan.train import DecisionModule
    from exporters import export_onnx

    out = tmp_path_factory.mktemp("planner-models")
    for state in ("causal", "v5", "v6"):
        torch.manual_seed(0)
        export_onnx(DecisionModule(backbone="lstm-rl", state=state), out / f"{state}.onnx")
    torch.manual_seed(0)
    export_onnx(
        DecisionModule(backbone="lstm-rl", state="causal"), out / "fixed8.onnx", fixed_obstacles=8
    )
    return out


def random_obs(rng: np.random.Generator, n: int) -> Observation:
    """A random valid observation with n obstacles."""
    return Observation.create(
        robot_pos=rng.uniform(-4, 4, 2),
        robot_vel=rng.uniform(-0.7, 0.7, 2),
        goal=rng.uniform(-4, 4, 2),
        v_pref=rng.uniform(0.5, 1.5),
        radius=rng.uniform(0.2, 0.4),
        obstacles=np.concatenate(
            [rng.uniform(-4, 4, (n, 2)), rng.uniform(-1, 1, (n, 2)), rng.uniform(0.2, 0.4, (n, 1))],
            axis=1,
        ),
    )


@pytest.fixture
def make_obs():
    """``make_obs(rng, n)``: a random valid observation with n obstacles."""
    return random_obs
