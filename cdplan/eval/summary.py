"""Summaries of episode records: the paper's metrics, 95% intervals, per-count breakdown.

The metric keys are ``cdplan sim``'s (:func:`cdplan.sim.summarize`): ``cases``,
``success_rate``, ``collision_rate``, ``timeout_rate``, ``nav_time`` (mean time of successful
episodes, s; None without any), ``reward`` (mean discounted return); plus ``failure_rate``
(collision + timeout, the paper's "failure") and ``ci95`` (bootstrap over cases).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from .stats import N_RESAMPLES, metric_cis

Record = Mapping[str, Any]


def metrics(records: Sequence[Record]) -> dict[str, Any]:
    """The metric keys of :func:`cdplan.sim.summarize` plus ``failure_rate``."""
    from cdplan.sim import summarize

    s = summarize(records)
    s["failure_rate"] = None if s["cases"] == 0 else s["collision_rate"] + s["timeout_rate"]
    return s


def by_obstacles(records: Sequence[Record]) -> dict[str, dict[str, Any]]:
    """Metrics per obstacle count, keys ``"1"``, ``"2"``, ... in increasing order."""
    groups: dict[int, list[Record]] = {}
    for r in records:
        groups.setdefault(int(r["n_obstacles"]), []).append(r)
    return {str(n): metrics(groups[n]) for n in sorted(groups)}


def summarize_records(
    records: Sequence[Record],
    *,
    ci_seed: int = 0,
    n_resamples: int = N_RESAMPLES,
    breakdown: bool = True,
) -> dict[str, Any]:
    """Metrics, ``ci95`` (percentile bootstrap over cases, seeded) and, with ``breakdown``,
    ``by_obstacles``."""
    out = metrics(records)
    cis = metric_cis(records, seed=ci_seed, n_resamples=n_resamples) if records else {}
    out["ci95"] = {k: None if v is None else list(v) for k, v in cis.items()}
    if breakdown:
        out["by_obstacles"] = by_obstacles(records)
    return out


def training_seeds(spec: Mapping[str, Any] | None) -> dict[str, Any] | None:
    """The training / validation seed streams a planner's spec records (from the run's
    summary.json, copied into the ONNX metadata by the exporter), or None if it has none."""
    if not spec:
        return None
    training = spec.get("training") or {}
    summary = training.get("summary") or {}
    if "seeds" in summary:
        return summary["seeds"]
    config = training.get("config") or {}
    if "seed" in training or "seed" in config:
        seed = training.get("seed", config.get("seed"))
        return {
            "training": seed,
            "cases": {"split": "train", "seed": seed},
            "validation": {"split": "val", "seed": seed},
        }
    return None
