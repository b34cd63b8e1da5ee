"""Observation helpers for the runtime tests (``model_dir``, the planner graphs, is in
``tests/conftest.py``: the runtime tests need only numpy + onnxruntime)."""

from __future__ import annotations

import numpy as np
import pytest

from cdplan.runtime import Observation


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
