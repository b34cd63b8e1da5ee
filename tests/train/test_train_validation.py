"""Validation over worker processes (``val_workers``) runs the episodes one process runs."""

from __future__ import annotations

import re

import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("gymnasium")

from cdplan.train import train  # noqa: E402
from cdplan.train.config import preset  # noqa: E402
from cdplan.train.validation import ValidationWorkers, validation_blocks  # noqa: E402


def test_blocks_are_whole_lockstep_groups_the_first_the_largest():
    assert validation_blocks(200, 8, 2) == [(0, 104), (104, 200)]
    assert validation_blocks(20, 8, 2) == [(0, 16), (16, 20)]
    assert validation_blocks(8, 8, 3) == [(0, 8)]  # one group: nothing for the workers
    assert validation_blocks(0, 8, 2) == []
    assert validation_blocks(30, 4, 3) == [(0, 12), (12, 24), (24, 30)]  # 8 groups: 3, 3, 2


def test_blocks_reject_impossible_layouts():
    with pytest.raises(ValueError, match=re.escape("got 10, 0, 2")):
        validation_blocks(10, 0, 2)


def test_workers_need_at_least_two():
    with pytest.raises(ValueError, match=re.escape("workers: expected an integer >= 2, got 1")):
        ValidationWorkers(preset("smoke"), 1)


@pytest.mark.parametrize("onnx_rollouts", [False, True])
def test_a_run_with_a_validation_worker_validates_exactly_as_one_process(tmp_path, onnx_rollouts):
    cfg = preset(
        "smoke", rl_episodes=8, val_cases=12, final_val_cases=20, onnx_rollouts=onnx_rollouts
    )
    one = train(cfg, tmp_path / "one")
    two = train(cfg.replace(val_workers=2), tmp_path / "two")
    assert two["validation_history"] == one["validation_history"]
    assert two["config"]["val_workers"] == 2


def test_a_failing_block_is_raised_in_the_trainer():
    cfg = preset("smoke")
    workers = ValidationWorkers(cfg, 2)
    try:
        wait = workers.run({"module": {}}, [(0, 4)])  # no module config: the worker fails
        with pytest.raises(RuntimeError, match="validation worker failed: KeyError"):
            wait()
    finally:
        workers.close()
    assert workers.procs == []
