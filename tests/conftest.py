"""Fixtures shared by every test layer."""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from cdplan.runtime import Observation, Planner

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


def _open_goal_time(
    planner: Planner,
    goal: Sequence[float],
    start: Sequence[float] = (0.0, 0.0),
    limit_s: float = 30.0,
) -> float:
    """Seconds until ``planner`` reports arrival at ``goal`` from rest at ``start`` (m, world
    frame) with no obstacles, under exact holonomic kinematics (``p += v dt``); inf past
    ``limit_s``."""
    dt = planner.spec.dt
    planner.reset()
    pos, vel, t, goal_ = np.asarray(start, float), np.zeros(2), 0.0, np.asarray(goal, float)
    while not (cmd := planner.step({"robot_pos": pos, "robot_vel": vel, "goal": goal_})).reached:
        vel = np.asarray(cmd.velocity)
        pos, t = pos + vel * dt, t + dt
        if t > limit_s:
            return math.inf
    return t


@pytest.fixture
def open_goal_time() -> Callable[..., float]:
    """``open_goal_time(planner, goal, start=(0, 0), limit_s=30)``: the arrival time (s) of an
    open-space run from rest, inf if not within ``limit_s``."""
    return _open_goal_time
