"""Parity between the torch decision module and its ONNX graph (and between two ONNX graphs).

Actions are compared exactly. A *tie* is a sample whose reference top-2 q values differ by less
than ``tie_gap`` (1e-5 by default): there float rounding may legitimately pick the other action,
so ties are counted apart; every other action must agree for the export to pass.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from cdplan.runtime import StateSpec

from ._samples import Sample, pack

Runner = Callable[[dict[str, np.ndarray]], tuple[np.ndarray, np.ndarray, np.ndarray]]


@dataclass
class ParityReport:
    """Agreement of a candidate (ONNX) against a reference (torch or ONNX) on ``samples``."""

    samples: int
    max_q_diff: float
    identical_actions: float  # share of samples with the same action, ties included
    ties: int  # samples whose reference top-2 q gap < tie_gap
    tie_mismatches: int  # ties where the actions differ (allowed)
    mismatches: int  # non-tie samples where the actions differ (must be 0)
    velocity_max_diff: float
    by_source: dict[str, dict[str, float]] = field(default_factory=dict)
    tie_gap: float = 1e-5
    q_tol: float = 1e-4

    @property
    def ok(self) -> bool:
        return self.mismatches == 0 and self.max_q_diff <= self.q_tol

    def to_dict(self) -> dict[str, Any]:
        return {**asdict(self), "ok": self.ok}


def onnx_runner(path: str | os.PathLike[str], *, threads: int = 1) -> Runner:
    """Run a graph file with onnxruntime (CPU, ``threads`` intra-op threads)."""
    import onnxruntime as ort

    so = ort.SessionOptions()
    so.intra_op_num_threads = threads
    so.inter_op_num_threads = 1
    so.log_severity_level = 3
    sess = ort.InferenceSession(str(path), so, providers=["CPUExecutionProvider"])

    def run(feed: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        q, a, v = sess.run(["q", "action", "velocity"], feed)
        # dense tensor outputs come back as ndarrays (asarray: no copy); typed as a wider union
        return np.asarray(q), np.asarray(a), np.asarray(v)

    return run


def torch_runner(module: Any) -> Runner:
    """Run the torch decision module (eval mode, no grad) on graph-input numpy arrays."""
    import torch

    def run(feed: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        was = module.training
        module.eval()
        try:
            with torch.no_grad():
                q, a, v = module(*[torch.from_numpy(x) for x in feed.values()])
        finally:
            module.train(was)
        return q.numpy(), a.numpy(), v.numpy()

    return run


def compare(
    reference: Runner,
    candidate: Runner,
    samples: Sequence[Sample],
    spec: StateSpec,
    *,
    batch: int = 50,
    rows: int | None = None,
    tie_gap: float = 1e-5,
    q_tol: float = 1e-4,
) -> ParityReport:
    """Run both on ``samples`` in padded batches of ``batch`` (``rows``: fixed obstacle rows)."""
    if not samples:
        raise ValueError("samples: expected at least one sample, got none")
    q_diff, same, tie, vdiff, sources = [], [], [], [], []
    for start in range(0, len(samples), batch):
        chunk = samples[start : start + batch]
        feed = pack(chunk, spec, rows=rows)
        q_ref, a_ref, v_ref = reference(feed)
        q_c, a_c, v_c = candidate(feed)
        q_diff.append(np.abs(q_ref.astype(np.float64) - q_c).max(axis=1))
        same.append(a_ref == a_c)
        top2 = np.sort(q_ref, axis=1)[:, -2:]
        tie.append((top2[:, 1] - top2[:, 0]) < tie_gap)
        vdiff.append(np.abs(v_ref - v_c).max(axis=1))
        sources += [s.source for s in chunk]
    qd, sm, ti, vd = map(np.concatenate, (q_diff, same, tie, vdiff))
    src = np.array(sources)
    by_source = {
        s: {
            "samples": int((src == s).sum()),
            "max_q_diff": float(qd[src == s].max()),
            "identical_actions": float(sm[src == s].mean()),
        }
        for s in sorted(set(sources))
    }
    return ParityReport(
        samples=len(samples),
        max_q_diff=float(qd.max()),
        identical_actions=float(sm.mean()),
        ties=int(ti.sum()),
        tie_mismatches=int((ti & ~sm).sum()),
        mismatches=int((~ti & ~sm).sum()),
        velocity_max_diff=float(vd.max()),
        by_source=by_source,
        tie_gap=tie_gap,
        q_tol=q_tol,
    )


def verify_parity(
    module: Any,
    path: str | os.PathLike[str],
    samples: Sequence[Sample],
    *,
    rows: int | None = None,
    tie_gap: float = 1e-5,
    q_tol: float = 1e-4,
) -> ParityReport:
    """Compare the torch ``module`` (reference) with the exported graph at ``path`` (candidate)."""
    return compare(
        torch_runner(module),
        onnx_runner(path),
        samples,
        module.spec,
        rows=rows,
        tie_gap=tie_gap,
        q_tol=q_tol,
    )
