"""``evaluate``: models x test sets -> the JSON-ready result of ``cdplan eval``.

Result layout (``results["models"][label]``): the metric keys of ``cdplan sim`` over all the
model's episodes (``cases``, ``success_rate``, ``collision_rate``, ``timeout_rate``,
``nav_time``, ``reward``) plus ``failure_rate``, ``ci95``, ``by_obstacles``, ``episodes`` (one
record per episode, with its ``set``), ``sets`` (the same summary per test set), ``model``
(kind, source, sha256), ``spec`` (the planner's ONNX metadata spec; None for baselines),
``settings`` (the test sets and the training / validation / test seed streams), ``decisions``
and ``compute_s``.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

from cdplan.sim import ModelRef

from .runner import EpisodeCache, default_jobs, run_jobs
from .stats import N_RESAMPLES
from .summary import summarize_records, training_seeds
from .testsets import TestSet


def seed_streams(sets: Sequence[TestSet], spec: dict[str, Any] | None) -> dict[str, Any]:
    """Every random stream behind a result: training and validation (from the model's
    metadata, when it has them) and the test sets (split, seed, case indices, attack seed)."""
    return {
        "training": training_seeds(spec),
        "test": [
            {
                "set": s.label,
                "split": "test",
                "seed": s.seed,
                "case_indices": [s.start, s.start + s.cases],
                "attack_seed": None if s.attack is None else s.episode_attack_seed,
            }
            for s in sets
        ],
        "disjoint": "train / val / test cases use different splits of "
        "SeedSequence([seed, split, index]) (cdplan.sim.cases), so they never share a stream",
    }


def evaluate(
    models: Sequence[ModelRef],
    sets: Sequence[TestSet],
    *,
    jobs: int | None = None,
    progress: bool = True,
    cache: EpisodeCache | None = None,
    n_resamples: int = N_RESAMPLES,
    ci_seed: int = 0,
) -> dict[str, Any]:
    """Run every model on every set (see :func:`cdplan.eval.runner.run_jobs`) and summarise."""
    if not models:
        raise ValueError("models: expected at least one model")
    if not sets:
        raise ValueError("sets: expected at least one test set")
    labels = [s.label for s in sets]
    if len(set(labels)) != len(labels):
        raise ValueError(f"sets: labels must be unique, got {labels}")
    jobs = default_jobs() if jobs is None else jobs
    infos = {m.label: m.info() for m in models}
    t0 = time.perf_counter()
    records, compute = run_jobs(
        [(m, s) for m in models for s in sets], jobs=jobs, progress=progress, cache=cache
    )
    wall = time.perf_counter() - t0
    out_models: dict[str, Any] = {}
    for m in models:
        info = dict(infos[m.label])
        spec = info.pop("spec", None)
        per_set = {}
        episodes = []
        for s in sets:
            recs = records[(m.label, s.label)]
            per_set[s.label] = {
                **summarize_records(recs, ci_seed=ci_seed, n_resamples=n_resamples),
                "settings": s.to_dict(),
            }
            episodes += [{**r, "set": s.label} for r in recs]
        total = summarize_records(episodes, ci_seed=ci_seed, n_resamples=n_resamples)
        out_models[m.label] = {
            **total,
            "decisions": int(sum(r["steps"] for r in episodes)),
            "compute_s": compute[m.label],
            "model": info,
            "spec": spec,
            "settings": {"sets": [s.to_dict() for s in sets], "seeds": seed_streams(sets, spec)},
            "sets": per_set,
            "episodes": episodes,
        }
    from cdplan._version import __version__

    return {
        "settings": {
            "sets": [s.to_dict() for s in sets],
            "jobs": jobs,
            "bootstrap": {"method": "percentile", "resamples": n_resamples, "seed": ci_seed},
            "cdplan": __version__,
        },
        "wall_time_s": wall,
        "models": out_models,
    }
