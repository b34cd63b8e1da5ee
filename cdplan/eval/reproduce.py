"""``cdplan reproduce PROTOCOL``: run one of the paper's experiments and write its report.

Steps: resolve the planners (training runs of the protocol's family for each training seed, see
:mod:`cdplan.eval.runs`, or explicit ``models``), run them over the protocol's test sets
(:mod:`cdplan.eval.protocols`; process-parallel, episode cache), summarise each (model, set)
with bootstrap intervals over cases, aggregate over training seeds (mean and t-interval of the
per-seed values when there are several), add the protocol's statistics (Table 2) and figures
(Figs. 4, 5), and write into ``out``:

* ``PROTOCOL.json``: settings (test sets, every seed stream, model files and specs), results,
  the paper's numbers and wall / compute time;
* ``PROTOCOL.md``: the paper's numbers beside ours;
* ``episodes.csv.gz``: every episode (method, training seed, set, case index, outcome, ...);
* ``PROTOCOL.png`` for figures.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from cdplan.files import atomic_write, atomic_write_json

from .io import write_csv_atomic
from .models import NONCAUSAL_STATES, ModelRef, resolve_models
from .protocols import Protocol, get_protocol
from .runner import EpisodeCache, default_jobs, run_jobs
from .stats import METRICS, N_RESAMPLES, levene_ttest, paired_difference, seed_interval
from .summary import summarize_records
from .testsets import TestSet

#: Metrics aggregated over seeds (the paper's five plus failure = collision + timeout).
AGG_METRICS = (*METRICS, "failure_rate")
#: Table 2's metrics.
TABLE2_METRICS = ("success_rate", "failure_rate", "nav_time", "reward")
#: Derived rows: the mean of some sets' metrics (Table 1's "Average", Table 5's "unseen").
EPISODE_COLUMNS = (
    "method",
    "training_seed",
    "model",
    "set",
    "case_index",
    "n_obstacles",
    "outcome",
    "time",
    "reward",
    "min_distance",
    "path_length",
    "steps",
)


@dataclass
class Group:
    """One method column: a model over training seeds. ``role`` = ``"noncausal"`` /
    ``"causal"`` (matched with the paper's columns) or None (e.g. a baseline)."""

    label: str
    role: str | None
    members: list[tuple[int | None, ModelRef]] = field(default_factory=list)


def role_of(ref: ModelRef) -> str | None:
    """``"causal"`` or ``"noncausal"`` for a planner of that state (``v4`` counts as
    non-causal), None for a baseline or another ablation.
    """
    if ref.kind != "planner":
        return None
    state = ref.info()["spec"]["state"]["name"]
    if state == "causal":
        return "causal"
    if state in NONCAUSAL_STATES:
        return "noncausal"
    return None


def groups_from_models(texts: Sequence[str]) -> list[Group]:
    """One group per explicit model (a single unknown training seed each)."""
    groups = []
    for ref in resolve_models(list(texts)):
        groups.append(Group(label=ref.label, role=role_of(ref), members=[(None, ref)]))
    return groups


def groups_from_runs(refs: dict[Any, ModelRef]) -> list[Group]:
    """Groups ``noncausal`` and ``causal`` from :func:`cdplan.eval.runs.prepare`'s result."""
    groups = {s: Group(label=s, role=s) for s in ("noncausal", "causal")}
    for run, ref in refs.items():
        groups[run.state].members.append((run.seed, ref))
    return [g for g in groups.values() if g.members]


def _merged_sets(sets: Sequence[TestSet]) -> tuple[list[TestSet], dict[str, tuple[str, int]]]:
    """Nested sets (same stream and start, different sizes) run once, as the largest one.
    Returns the sets to run and, per original label, (label of the set run, its size)."""
    biggest: dict[tuple[str, int], TestSet] = {}
    for s in sets:
        key = (s.stream_key(), s.start)
        if key not in biggest or s.cases > biggest[key].cases:
            biggest[key] = s
    where = {s.label: (biggest[(s.stream_key(), s.start)].label, s.cases) for s in sets}
    return list(biggest.values()), where


def _mean(values: Sequence[float | None]) -> float | None:
    x = [v for v in values if v is not None]
    return None if not x else float(sum(x) / len(x))


def aggregate(per_seed: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Mean over training seeds of each metric and its 95% interval: the t-interval of the
    per-seed values with >= 2 seeds, else the single seed's bootstrap interval over cases."""
    mean = {k: _mean([s["summary"][k] for s in per_seed]) for k in AGG_METRICS}
    if len(per_seed) >= 2:
        ci = {k: seed_interval([s["summary"][k] for s in per_seed]) for k in AGG_METRICS}
        kind = "t-interval over training seeds"
    else:
        ci = dict(per_seed[0]["summary"].get("ci95") or {})
        kind = "percentile bootstrap over cases (one training seed)"
    return {
        "mean": mean,
        "ci95": {k: None if (c := ci.get(k)) is None else list(c) for k in AGG_METRICS},
        "ci_kind": kind,
        "seeds": [s["seed"] for s in per_seed],
        "cases": per_seed[0]["summary"]["cases"],
    }


def _derived(protocol: Protocol, labels: list[str]) -> dict[str, list[str]]:
    if protocol.name == "table1":
        return {"Average": list(labels)}
    if protocol.name == "table5":
        return {"unseen": [x for x in ("1-4", "6-13") if x in labels]}
    return {}


def run_protocol(
    name: str,
    *,
    models: Sequence[str] | None = None,
    baselines: Sequence[str] = (),
    seeds: Sequence[int] = (0, 1, 2),
    train_missing: bool = False,
    runs_dir: str | Path = "runs",
    out: str | Path | None = None,
    test_seed: int = 0,
    sizes: Sequence[int] | None = None,
    cases: int | None = None,
    case: int = 0,
    jobs: int | None = None,
    cache_dir: str | Path | None = None,
    n_resamples: int = N_RESAMPLES,
    progress: bool = True,
    log: Callable[[str], None] = print,
) -> dict[str, Any]:
    """Run protocol ``name`` and write its outputs into ``out`` (default ``results/NAME``);
    returns the JSON-ready result. ``baselines``: extra columns (``orca``, ``straight``) beside
    the planners. ``cache_dir`` None = ``RUNS/eval-cache``; ``""`` = none."""
    from cdplan._version import __version__

    protocol = get_protocol(name)
    if test_seed < 0:
        raise ValueError(f"test_seed: expected >= 0, got {test_seed}")
    seeds = [int(s) for s in seeds]
    if not seeds or any(s < 0 for s in seeds) or len(set(seeds)) != len(seeds):
        raise ValueError(f"seeds: expected distinct training seeds >= 0, got {seeds}")
    sets = protocol.test_sets(seed=test_seed, sizes=sizes, cases=cases, case=case)
    out_dir = Path("results") / name if out is None else Path(out)
    t0 = time.perf_counter()
    if models:
        groups = groups_from_models(models)
        source = {"models": list(models)}
    else:
        from .runs import prepare, run_dirs

        dirs = run_dirs(runs_dir, protocol.family, seeds)
        groups = groups_from_runs(
            prepare(dirs, train_missing=train_missing, progress=progress, log=log)
        )
        source = {
            "runs": [str(d.path) for d in dirs],
            "family": protocol.family,
            "training_seeds": seeds,
        }
    if baselines:
        from cdplan.sim import BASELINES

        bad = [b for b in baselines if b not in BASELINES]
        if bad:
            raise ValueError(f"baselines: expected names from {list(BASELINES)}, got {bad}")
        groups += groups_from_models(list(baselines))
        source["baselines"] = list(baselines)
    prep_s = time.perf_counter() - t0
    jobs = default_jobs() if jobs is None else int(jobs)
    if cache_dir is None:
        cache_dir = Path(runs_dir) / "eval-cache"
    cache = EpisodeCache(cache_dir) if str(cache_dir) else None

    result: dict[str, Any] = {
        "protocol": name,
        "paper": protocol.paper,
        "summary": protocol.summary,
        "settings": {
            "sets": [s.to_dict() for s in sets],
            "test_seed": test_seed,
            "source": source,
            "jobs": jobs,
            "bootstrap": {"method": "percentile", "resamples": n_resamples, "seed": 0},
            "cdplan": __version__,
            "seed_streams": {
                "training": "each run's summary.json / ONNX metadata (models below)",
                "validation": "split 'val' with the training seed (cdplan.train)",
                "test": f"split 'test', seed {test_seed}, case indices per set above",
                "disjoint": "SeedSequence([seed, split, index]) differs per split",
            },
        },
        "models": {
            g.label: [{"training_seed": s, **ref.info()} for s, ref in g.members] for g in groups
        },
    }
    for g in result["models"].values():
        for m in g:
            if m.get("spec"):
                m["training"] = (m["spec"].get("training") or {}).get("summary", {}).get("seeds")
                m["spec"] = {k: m["spec"][k] for k in ("backbone", "state", "dt", "gamma")}
    t1 = time.perf_counter()
    if protocol.name == "fig4":
        from .figures import plot_fig4, record_trajectory

        trajectories = {
            g.label: {s.label: record_trajectory(g.members[0][1], s) for s in sets} for g in groups
        }
        result["trajectories"] = trajectories
        png = plot_fig4(trajectories, [g.label for g in groups], out_dir / "fig4.png")
        result["figure"] = png.name
        result["note"] = (
            f"first training seed of each method ({[g.members[0][0] for g in groups]}); test "
            f"case index {case} of the 5- and 10-obstacle test streams (no selection)"
        )
    else:
        run_sets, where = _merged_sets(sets)
        pairs = [(ref, s) for g in groups for _, ref in g.members for s in run_sets]
        records, compute = run_jobs(pairs, jobs=jobs, progress=progress, cache=cache)
        result["compute_s"] = compute
        results: dict[str, dict[str, Any]] = {}
        episode_rows = []
        labels = [s.label for s in sets]
        derived = _derived(protocol, labels)
        for g in groups:
            per_set: dict[str, Any] = {}
            seed_rows: dict[str, list[dict[str, Any]]] = {s.label: [] for s in sets}
            for seed, ref in g.members:
                for s in sets:
                    run_label, size = where[s.label]
                    recs = records[(ref.label, run_label)][:size]
                    summ = summarize_records(recs, n_resamples=n_resamples)
                    seed_rows[s.label].append({"seed": seed, "model": ref.label, "summary": summ})
                for s in run_sets:
                    for r in records[(ref.label, s.label)]:
                        episode_rows.append(
                            [g.label, seed, ref.label, s.label]
                            + [r[c] for c in EPISODE_COLUMNS[4:]]
                        )
            for s in sets:
                per_set[s.label] = {**aggregate(seed_rows[s.label]), "per_seed": seed_rows[s.label]}
            for row, members in derived.items():
                if not members:
                    continue
                rows = []
                for k, (seed, ref) in enumerate(g.members):
                    summ = {
                        key: _mean([seed_rows[m][k]["summary"][key] for m in members])
                        for key in AGG_METRICS
                    }
                    summ["cases"] = None  # a mean of sets, not one set
                    rows.append({"seed": seed, "model": ref.label, "summary": summ})
                agg = aggregate(rows)
                per_set[row] = {**agg, "per_seed": rows, "mean_of": members}
            results[g.label] = per_set
        result["results"] = results
        result["paired"] = paired_outcomes(groups, sets, where, records, n_resamples)
        result["rows"] = labels + [r for r, m in derived.items() if m]
        if protocol.name == "table2":
            result["stats"] = table2_stats(groups, results, labels)
        if protocol.name == "fig5":
            from .figures import plot_fig5

            png = plot_fig5(result, out_dir / "fig5.png")
            result["figure"] = png.name
        write_csv_atomic(out_dir / "episodes.csv.gz", EPISODE_COLUMNS, episode_rows)
        result["episodes_file"] = "episodes.csv.gz"
    result["wall_time_s"] = {
        "prepare": prep_s,
        "evaluate": time.perf_counter() - t1,
        "total": time.perf_counter() - t0,
    }
    from .paper_tables import paper_numbers, render_markdown

    result["paper_numbers"] = paper_numbers(protocol.name)
    atomic_write_json(out_dir / f"{name}.json", result)
    atomic_write(out_dir / f"{name}.md", render_markdown(result))
    return result


def table2_stats(
    groups: Sequence[Group], results: dict[str, Any], labels: Sequence[str]
) -> dict[str, Any]:
    """Levene + t-test between the non-causal and causal groups over the sets ``labels``
    (one value per set: its mean over training seeds)."""
    by_role = {g.role: g.label for g in groups if g.role}
    if "noncausal" not in by_role or "causal" not in by_role:
        return {"note": "needs one non-causal and one causal planner"}
    out: dict[str, Any] = {"sample": f"one value per test set ({len(labels)} sets)"}
    for metric in TABLE2_METRICS:
        a = [results[by_role["noncausal"]][x]["mean"][metric] for x in labels]
        b = [results[by_role["causal"]][x]["mean"][metric] for x in labels]
        if any(v is None or (isinstance(v, float) and math.isnan(v)) for v in a + b):
            out[metric] = None
            continue
        out[metric] = levene_ttest(a, b)
    return out


def paired_outcomes(
    groups: Sequence[Group],
    sets: Sequence[TestSet],
    where: dict[str, tuple[str, int]],
    records: dict[tuple[str, str], list[dict[str, Any]]],
    n_resamples: int,
) -> dict[str, Any] | None:
    """Causal minus non-causal outcome rates on the same cases, per set and training seed
    (seeds matched by number), with paired bootstrap intervals; None without both roles."""
    by_role = {g.role: g for g in groups if g.role}
    if "noncausal" not in by_role or "causal" not in by_role:
        return None
    nc = dict(by_role["noncausal"].members)
    out: dict[str, Any] = {}
    for seed, ref_c in by_role["causal"].members:
        ref_nc = nc.get(seed)
        if ref_nc is None:
            continue
        for s in sets:
            run_label, size = where[s.label]
            a = records[(ref_nc.label, run_label)][:size]
            b = records[(ref_c.label, run_label)][:size]
            out.setdefault(s.label, {})[str(seed)] = {
                o: paired_difference(
                    [r["outcome"] == o for r in a],
                    [r["outcome"] == o for r in b],
                    n_resamples=n_resamples,
                )
                for o in ("success", "collision", "timeout")
            }
    return out
