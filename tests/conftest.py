"""Fixtures shared by every test layer."""

from __future__ import annotations

from pathlib import Path

import pytest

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
