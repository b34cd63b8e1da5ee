"""Shared helpers of the sweep tests: a small spec as TOML text and as parsed tables."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

#: Two smoke-preset cells, a handful of test cases: the end-to-end tests' spec.
TINY_TOML = """\
[sweep]
name = "tiny"
out = "{out}"
jobs = {jobs}

[grid]
backbone = ["lstm-rl"]
state = ["noncausal", "causal"]
scenario = ["circle-crossing"]
seed = [0]
preset = ["smoke"]

[train]
il_episodes = 4
rl_episodes = 16
val_cases = 4
final_val_cases = 4

[export]
samples = 40

[eval]
cases = 6
obstacles = "1-3"
bootstrap = 200
"""


def _write_tiny(path: Path, out: Path, *, jobs: int = 1) -> Path:
    path.write_text(TINY_TOML.format(out=out, jobs=jobs))
    return path


@pytest.fixture(scope="session")
def write_tiny():
    """``write_tiny(path, out, jobs=1)``: writes the tiny spec to ``path``; returns ``path``."""
    return _write_tiny


@pytest.fixture
def spec_data(tmp_path: Path) -> dict[str, Any]:
    """A valid spec's tables: 2 backbones x 2 states x 1 scenario x 2 seeds x 1 preset."""
    return {
        "sweep": {"name": "t", "out": str(tmp_path / "out"), "jobs": 2},
        "grid": {
            "backbone": ["lstm-rl", "sarl"],
            "state": ["noncausal", "causal"],
            "scenario": ["circle-crossing"],
            "seed": [0, 1],
            "preset": ["fast"],
        },
        "presets": {"fast": {"base": "smoke", "rl_episodes": 8}},
        "train": {"il_episodes": 4},
        "eval": {"cases": 5, "obstacles": "1-3", "metrics": ["success_rate", "nav_time"]},
    }
