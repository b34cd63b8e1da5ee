"""Circle- and square-crossing stay exactly as pinned in ``data/spawn_reference.npz``.

The reference was recorded before the spawn parameters became ``SpawnConfig``, by
``data/make_spawn_reference.py`` (seeded ``make_cases`` cases with 1-10 obstacles plus cases the
env draws itself on ``reset(seed=i)``, each run to its end with the ORCA robot).
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

DATA = Path(__file__).with_name("data")


def _generator():
    spec = importlib.util.spec_from_file_location(
        "make_spawn_reference", DATA / "make_spawn_reference.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def fresh():
    return _generator().generate()


@pytest.mark.parametrize("scenario", ["circle", "square"])
def test_arena_cases_and_episodes_match_the_reference(fresh, scenario):
    with np.load(DATA / "spawn_reference.npz", allow_pickle=False) as ref:
        # Integers (counts, steps, outcomes) and the spawned case arrays: bit for bit.
        for part in ("counts", "starts", "goals", "steps", "outcomes"):
            key = f"{scenario}_{part}"
            np.testing.assert_array_equal(fresh[key], ref[key], err_msg=key)
        # Trajectories: same steps and outcomes above; positions to 1e-9 m so that a libm
        # differing in the last bit on another machine does not fail the test.
        for part in ("robot", "crowd"):
            key = f"{scenario}_{part}"
            assert fresh[key].shape == ref[key].shape, key
            np.testing.assert_allclose(fresh[key], ref[key], rtol=0, atol=1e-9, err_msg=key)
