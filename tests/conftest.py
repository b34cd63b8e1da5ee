"""Fixtures shared by every test layer."""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from cdplan.runtime import Observation

MODELS_DIR = Path(__file__).resolve().parent / "models"


@pytest.fixture(scope="session")
def model_dir() -> Path:
    """Committed planner graphs: ``causal``, ``v5``, ``v6`` and ``fixed8`` (causal, 8 rows).

    Untrained LSTM-RL decision modules, torch seed 0, committed so that the runtime tests run
    in a base install (no torch to export them); tests/exporters/test_exporters_test_models.py
    checks that they equal fresh exports and regenerates them.
    """
    return MODELS_DIR


@pytest.fixture(scope="session")
def summary_keys() -> frozenset[str]:
    """The keys of a ``--json`` run summary of ``cdplan sim`` and of each model of ``cdplan
    eval``: the metrics of :func:`cdplan.sim.summarize` and the episode records."""
    return frozenset(
        {
            "success_rate",
            "collision_rate",
            "timeout_rate",
            "nav_time",
            "reward",
            "cases",
            "episodes",
        }
    )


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


def _cli_json(argv: Sequence[str], path: Path) -> Any:
    from cdplan.cli import main

    assert main(list(argv)) == 0
    return json.loads(Path(path).read_text())


@pytest.fixture
def cli_json() -> Callable[[Sequence[str], Path], Any]:
    """``cli_json(argv, path)``: run ``cdplan`` with ``argv``, which writes JSON to ``path``;
    check that it exits 0 and return the parsed JSON."""
    return _cli_json
