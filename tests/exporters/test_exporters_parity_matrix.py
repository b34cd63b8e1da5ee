"""Parity through the shipped exporter for every backbone x state, at n = 0, 1 and 7.

Each (untrained, seeded) decision module is exported with ``export_onnx`` (the path
``cdplan export`` takes) and checked against torch with ``verify_parity``: no non-tie action
mismatch, q within the parity tolerance. n = 0 is a truly empty obstacle axis: every sample of
the batch has no obstacle (current and history), so the graph gets [B, 0, 5] inputs.
"""

from __future__ import annotations

import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("onnx")

from cdplan.train import DecisionModule  # noqa: E402
from cdplan.train.backbones import BACKBONES  # noqa: E402
from exporters import export_onnx, pack, random_samples, verify_parity  # noqa: E402

STATES = ("noncausal", "causal", "v5", "v6")


@pytest.mark.parametrize("state", STATES)
@pytest.mark.parametrize("backbone", BACKBONES)
def test_exported_graph_matches_torch(backbone, state, tmp_path):
    torch.manual_seed(0)
    module = DecisionModule(backbone=backbone, state=state)
    path = tmp_path / "m.onnx"
    export_onnx(module, path)
    for n in (0, 1, 7):
        samples = random_samples(module.spec, 12, seed=n, n_obstacles=n)
        feed = pack(samples, module.spec)
        assert all(feed[k].shape[1] == n for k in feed if k.startswith("obstacle"))
        report = verify_parity(module, path, samples)
        assert report.ok, (n, report.to_dict())
        assert report.samples == 12
