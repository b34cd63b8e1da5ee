"""The episode runner: jobs-independence, equality with cdplan.sim.run_episodes, the cache."""

from __future__ import annotations

import re

import pytest

from cdplan.eval.models import resolve_models
from cdplan.eval.runner import EpisodeCache, run_jobs
from cdplan.eval.testsets import TestSet, parse_attack
from cdplan.sim import make_policy, resolve_model, run_episodes


def _sets():
    return [
        TestSet(label="a", obstacles=(1, 4), cases=6, seed=3, attack=parse_attack("40%,1")),
        TestSet(label="b", obstacles=2, cases=3, seed=3, start=6),
    ]


def test_jobs_two_gives_the_same_records_as_jobs_one(planner_files):
    models = [resolve_model("orca"), resolve_model(f"c={planner_files['causal']}")]
    pairs = [(m, s) for m in models for s in _sets()]
    one, _ = run_jobs(pairs, jobs=1, progress=False, chunk_size=2)
    two, compute = run_jobs(pairs, jobs=2, progress=False, chunk_size=2)
    assert one == two
    assert set(compute) == {"orca", "c"}
    assert [r["case_index"] for r in one[("orca", "b")]] == [6, 7, 8]


def test_records_equal_sim_run_episodes():
    tset = _sets()[0]
    ours, _ = run_jobs([(resolve_model("orca"), tset)], jobs=1, progress=False, chunk_size=4)
    ref = run_episodes(
        make_policy("orca"),
        tset.make_cases(),
        env_kwargs=tset.env_kwargs(),
        attack=tset.attack,
        attack_seed=tset.seed,
        progress=False,
    )
    assert ours[("orca", "a")] == [r.to_dict() for r in ref]


def test_cache_reuses_and_extends(tmp_path):
    cache = EpisodeCache(tmp_path)
    orca = resolve_model("orca")
    small = TestSet(label="s", obstacles=3, cases=3, seed=1)
    first, _ = run_jobs([(orca, small)], jobs=1, progress=False, cache=cache)
    again, c2 = run_jobs([(orca, small)], jobs=1, progress=False, cache=cache)
    assert again == first and c2["orca"] == 0.0  # nothing ran
    big = TestSet(label="s", obstacles=3, cases=5, seed=1)
    more, _ = run_jobs([(orca, big)], jobs=1, progress=False, cache=cache)
    assert more[("orca", "s")][:3] == first[("orca", "s")]
    fresh, _ = run_jobs([(orca, big)], jobs=1, progress=False)
    assert fresh == more


def test_model_labels_must_be_unique():
    with pytest.raises(
        ValueError, match=re.escape("models: labels must be unique, got ['orca'] more than once")
    ):
        resolve_models(["orca", "orca"])
