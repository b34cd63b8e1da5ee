"""The committed test graphs in ``tests/models`` equal fresh exports (they are not stale).

The runtime tests run in a base install (numpy + onnxruntime, no torch), so they cannot export
their planner graphs; they load these committed ones instead. Each is an untrained LSTM-RL
decision module with torch seed 0, the weights the trainer-agreement test rebuilds. After a
change to the decision module or the exporter, regenerate them with
``python tests/exporters/test_exporters_test_models.py``.
"""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import numpy as np
import pytest

from cdplan.runtime import Observation, Planner

#: File stem -> (decision state, fixed obstacle rows or None for a dynamic graph).
TEST_MODELS = {
    "causal": ("causal", None),
    "v5": ("v5", None),
    "v6": ("v6", None),
    "fixed8": ("causal", 8),
}
TEST_RANGES = {"v_pref_range": [0.0, 2.0], "radius_range": [0.0, 1.0]}
MODELS_DIR = Path(__file__).resolve().parents[1] / "models"


def export_test_models(out: Path) -> None:
    """Write the test graphs of :data:`TEST_MODELS` into ``out`` (needs the ``[train]`` extra)."""
    import torch

    from cdplan.train import DecisionModule
    from exporters import export_onnx

    out.mkdir(parents=True, exist_ok=True)
    for stem, (state, fixed) in TEST_MODELS.items():
        torch.manual_seed(0)
        module = DecisionModule(backbone="lstm-rl", state=state)
        # untrained graphs that test the runtime's mechanics over many robots: they declare
        # wide v_pref / radius ranges so that the range checks let those observations through
        export_onnx(module, out / f"{stem}.onnx", fixed_obstacles=fixed, metadata=TEST_RANGES)


@pytest.fixture(scope="module")
def fresh_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    pytest.importorskip("torch")
    out = tmp_path_factory.mktemp("fresh-test-models")
    export_test_models(out)
    return out


@pytest.mark.parametrize("stem", list(TEST_MODELS))
def test_committed_test_model_equals_a_fresh_export(fresh_dir, stem):
    stale = f"tests/models/{stem}.onnx is stale: run python tests/exporters/{Path(__file__).name}"
    committed = Planner.load(MODELS_DIR / f"{stem}.onnx")
    fresh = Planner.load(fresh_dir / f"{stem}.onnx")
    # Provenance (versions, date) may differ; everything the runtime acts on may not.
    drop = {"provenance": {}}
    assert dataclasses.replace(committed.spec, **drop) == dataclasses.replace(fresh.spec, **drop), (
        stale
    )
    rng = np.random.default_rng(0)
    for _tick in range(4):
        n = int(rng.integers(0, 8))
        obs = Observation.create(
            robot_pos=rng.uniform(-4, 4, 2),
            robot_vel=rng.uniform(-0.7, 0.7, 2),
            goal=rng.uniform(-4, 4, 2),
            obstacles=np.concatenate(
                [rng.uniform(-4, 4, (n, 4)), rng.uniform(0.2, 0.4, (n, 1))], axis=1
            ),
        )
        a, b = committed.step(obs, return_q=True), fresh.step(obs, return_q=True)
        np.testing.assert_allclose(a.q, b.q, rtol=0, atol=1e-6, err_msg=stale)


if __name__ == "__main__":
    export_test_models(MODELS_DIR)
    sys.exit(0)
