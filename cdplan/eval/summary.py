"""Summaries of episode records: the paper's metrics, 95% intervals, per-count breakdown.

The metric keys are ``cdplan sim``'s (:func:`cdplan.sim.summarize`): ``cases``,
``success_rate``, ``collision_rate``, ``timeout_rate``, ``nav_time`` (mean time of successful
episodes, s; None without any), ``reward`` (mean discounted return); plus ``failure_rate``
(collision + timeout, the paper's "failure") and ``ci95`` (bootstrap over cases).
:func:`suite_metrics` adds the benchmark suite's path efficiency and minimum separation.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from .stats import N_RESAMPLES, bootstrap_ci, low_quantile, masked_mean, metric_cis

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


def suite_metrics(
    records: Sequence[Record], *, ci_seed: int = 0, n_resamples: int = N_RESAMPLES
) -> dict[str, Any]:
    """Path efficiency and minimum separation of episode records, with 95% bootstrap intervals.

    * ``path_efficiency``: per successful episode, the straight-line time
      ``straight_distance / v_pref`` (s) over the time taken (s); the mean over successes. 1 is a
      straight drive at full speed; it can exceed 1 slightly, since arrival counts within the
      robot radius of the goal. Episodes without ``straight_distance`` / ``v_pref`` (records
      from before those fields) are left out; None without any.
    * ``min_separation`` / ``min_separation_p5``: the mean and the 5th percentile over episodes
      of the episode's smallest robot-obstacle surface distance (m; negative in a collision),
      over the episodes that have obstacles; None without any.

    ``ci95``: percentile bootstrap over cases (seed ``ci_seed``); the efficiency resamples every
    case and averages the successes of each resample (as nav time does).
    """
    success = np.array([r["outcome"] == "success" for r in records], dtype=np.float64)
    eff = np.zeros(len(records), dtype=np.float64)
    for i, r in enumerate(records):
        d, v = r.get("straight_distance"), r.get("v_pref")
        if success[i] and d is not None and v and float(r["time"]) > 0:
            eff[i] = float(d) / float(v) / float(r["time"])
        else:
            success[i] = 0.0  # not a success with a straight-line reference: not averaged
    sep = np.array(
        [float(r["min_distance"]) for r in records if r.get("min_distance") is not None],
        dtype=np.float64,
    )
    sep = sep[np.isfinite(sep)]
    kw: dict[str, Any] = {"n_resamples": n_resamples, "seed": ci_seed}
    have_eff = bool(success.any())
    ci = {
        "path_efficiency": bootstrap_ci((success, eff), masked_mean, **kw) if have_eff else None,
        "min_separation": bootstrap_ci(sep, np.mean, **kw),
        "min_separation_p5": bootstrap_ci(sep, low_quantile, **kw),
    }
    return {
        "path_efficiency": float(masked_mean(success, eff)) if have_eff else None,
        "min_separation": float(np.mean(sep)) if sep.size else None,
        "min_separation_p5": float(low_quantile(sep)) if sep.size else None,
        "ci95": {k: None if v is None else list(v) for k, v in ci.items()},
    }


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
