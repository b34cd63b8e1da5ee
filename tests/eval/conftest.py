"""Shared fixtures of the eval tests: untrained planner graphs (exported once per session)."""

from __future__ import annotations

from pathlib import Path

import pytest


@pytest.fixture(scope="session")
def planner_files(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """``{"noncausal": path, "causal": path}``: untrained LSTM-RL decision modules as ONNX.

    Untrained graphs decide deterministically and run through the same runtime as trained
    ones; exporting needs torch (the ``[train]`` extra), the evaluation under test does not.
    """
    torch = pytest.importorskip("torch")
    from cdplan.train import DecisionModule
    from exporters import export_onnx

    out = tmp_path_factory.mktemp("eval-planners")
    paths = {}
    for state in ("noncausal", "causal"):
        torch.manual_seed(0)
        paths[state] = out / f"{state}.onnx"
        export_onnx(DecisionModule(backbone="lstm-rl", state=state), paths[state])
    return paths


@pytest.fixture(scope="session")
def runs_dir(tmp_path_factory: pytest.TempPathFactory, planner_files) -> Path:
    """A runs folder of the reproduction convention with training seeds 0 and 1 (untrained
    graphs; seed 1 from another initialisation)."""
    import shutil

    torch = pytest.importorskip("torch")
    from cdplan.train import DecisionModule
    from exporters import export_onnx

    root = tmp_path_factory.mktemp("runs")
    for state in ("noncausal", "causal"):
        for seed in (0, 1):
            run = root / f"paper-lstm-rl-{state}-s{seed}"
            run.mkdir()
            if seed == 0:
                shutil.copy(planner_files[state], run / "model.onnx")
            else:
                torch.manual_seed(seed)
                export_onnx(DecisionModule(backbone="lstm-rl", state=state), run / "model.onnx")
    return root
