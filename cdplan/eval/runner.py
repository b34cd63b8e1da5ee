"""Run models over test sets: process-parallel over case chunks, with an optional episode cache.

:func:`run_jobs` takes ``(model, test set)`` pairs, splits each set's cases into chunks and runs
them in a :class:`concurrent.futures.ProcessPoolExecutor` (``jobs`` worker processes, each of
which loads its own planner: one ``Planner`` per process, one thread each) or, with
``jobs=1``, in this process. Episode ``i`` (the case index) always runs on a fresh reset of an
env configured by the set alone, and its attack stream is seeded by
``cdplan.sim.attack_episode_seed(attack_seed, i)`` (``run_episodes``' rule): so the records do not
depend on the chunking or on ``jobs``, and equal ``run_episodes`` over the same cases.

:class:`EpisodeCache` keeps records per (model file hash, test stream, simulator + runtime
source hash) on disk, so protocols that share test sets (Table 1 / Table 2, Table 4 / Fig. 5,
the 500-case rows) run each episode once; a change of the model file or of the simulator or
runtime code makes a new key.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import time
from collections.abc import Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from importlib import resources
from pathlib import Path
from typing import Any

from cdplan.files import atomic_write_json
from cdplan.sim import ModelRef

from .testsets import TestSet

Record = dict[str, Any]
_POLICIES: dict[ModelRef, Any] = {}


def default_jobs() -> int:
    """Worker processes by default: the cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not Linux
        return max(1, os.cpu_count() or 1)


def _policy(model: ModelRef) -> Any:
    policy = _POLICIES.get(model)
    if policy is None:
        policy = _POLICIES[model] = model.load()
    return policy


def run_chunk(model: ModelRef, tset: TestSet, start: int, stop: int) -> tuple[list[Record], float]:
    """Run cases ``[start, stop)`` of ``tset`` with ``model``; ``(records, seconds)``."""
    from cdplan.sim import CrowdNavEnv, PositionAttack, attack_episode_seed, run_episode

    t0 = time.perf_counter()
    policy = _policy(model)
    env: Any = CrowdNavEnv(**tset.env_kwargs())
    if tset.attack is not None:
        env = PositionAttack(env, tset.attack)
    out: list[Record] = []
    for k, case in enumerate(tset.make_cases(start, stop)):
        i = start + k
        seed = None if tset.attack is None else attack_episode_seed(tset.episode_attack_seed, i)
        out.append(run_episode(env, policy, case, case_index=i, seed=seed).to_dict())
    env.close()
    return out, time.perf_counter() - t0


def code_hash() -> str:
    """sha256 over the simulator's and runtime's source and the cdplan version (cache key)."""
    from cdplan._version import __version__

    h = hashlib.sha256(__version__.encode())
    root = resources.files("cdplan")
    for pkg in ("sim", "runtime"):
        for path in sorted(Path(str(root / pkg)).glob("*.py")):
            h.update(path.name.encode())
            h.update(path.read_bytes())
    h.update(Path(__file__).read_bytes())
    return h.hexdigest()


class EpisodeCache:
    """Records on disk, one JSON file per (model, test stream); see the module docstring."""

    def __init__(self, directory: str | os.PathLike[str]) -> None:
        self.directory = Path(directory)
        self._code = code_hash()[:16]

    def _path(self, model: ModelRef, tset: TestSet) -> Path:
        name = f"{model.cache_key}__{tset.stream_key()}__{self._code}.json"
        return self.directory / name.replace("/", "_")

    def load(self, model: ModelRef, tset: TestSet) -> dict[int, Record]:
        """The cached records of ``model`` on ``tset`` by case index; ``{}`` if none or damaged."""
        path = self._path(model, tset)
        if not path.is_file():
            return {}
        try:
            data = json.loads(path.read_text())
            return {int(r["case_index"]): r for r in data["records"]}
        except (OSError, ValueError, KeyError, TypeError):
            return {}  # a damaged cache file is recomputed, never trusted

    def save(self, model: ModelRef, tset: TestSet, records: dict[int, Record]) -> None:
        """Store ``records`` (by case index) of ``model`` on ``tset``, atomically."""
        rows = [records[i] for i in sorted(records)]
        data = {"model": model.cache_key, "stream": tset.stream_key(), "records": rows}
        atomic_write_json(self._path(model, tset), data, indent=None)


def _chunks(indices: list[int], size: int) -> list[tuple[int, int]]:
    """Contiguous ``[start, stop)`` runs of sorted ``indices``, each at most ``size`` long."""
    out: list[tuple[int, int]] = []
    i = 0
    while i < len(indices):
        j = i
        while j + 1 < len(indices) and indices[j + 1] == indices[j] + 1 and j + 1 - i < size:
            j += 1
        out.append((indices[i], indices[j] + 1))
        i = j + 1
    return out


def run_jobs(
    pairs: Sequence[tuple[ModelRef, TestSet]],
    *,
    jobs: int | None = None,
    progress: bool = True,
    cache: EpisodeCache | None = None,
    chunk_size: int | None = None,
) -> tuple[dict[tuple[str, str], list[Record]], dict[str, float]]:
    """Run every ``(model, set)`` pair; returns ``(records, compute_s)``.

    ``records[(model.label, set.label)]``: one record dict per case, in case order.
    ``compute_s[model.label]``: seconds spent running that model's episodes (summed over
    workers; cached episodes cost nothing). ``jobs``: worker processes (default: the usable
    cores; 1 = run here).
    """
    jobs = default_jobs() if jobs is None else int(jobs)
    if jobs < 1:
        raise ValueError(f"jobs: expected >= 1, got {jobs}")
    keys = [(m.label, s.label) for m, s in pairs]
    dup = sorted({k for k in keys if keys.count(k) > 1})
    if dup:
        raise ValueError(f"pairs: each (model, set) label pair may appear once, got {dup}")
    have: dict[tuple[str, str], dict[int, Record]] = {}
    todo: list[tuple[ModelRef, TestSet, int, int]] = []
    missing_total = 0
    for model, tset in pairs:
        got = cache.load(model, tset) if cache is not None else {}
        have[(model.label, tset.label)] = got
        need = [i for i in range(tset.start, tset.start + tset.cases) if i not in got]
        missing_total += len(need)
        for lo, hi in _chunks(need, 1 << 30):
            todo.append((model, tset, lo, hi))
    if chunk_size is None:
        chunk_size = max(5, min(50, math.ceil(missing_total / (4 * jobs)) if missing_total else 5))
    work = [
        (m, s, lo2, min(lo2 + chunk_size, hi))
        for m, s, lo, hi in todo
        for lo2 in range(lo, hi, chunk_size)
    ]
    compute: dict[str, float] = {m.label: 0.0 for m, _ in pairs}
    touched: set[tuple[str, str]] = set()

    def done(model: ModelRef, tset: TestSet, recs: list[Record], secs: float) -> None:
        store = have[(model.label, tset.label)]
        for r in recs:
            store[int(r["case_index"])] = r
        compute[model.label] += secs
        touched.add((model.label, tset.label))

    bar = task = None
    if progress and work:
        from .._progress import progress_bar

        bar = progress_bar()
        bar.start()
        task = bar.add_task(f"episodes ({jobs} jobs)", total=missing_total)
    try:
        if jobs == 1 or len(work) <= 1:
            for model, tset, lo, hi in work:
                recs, secs = run_chunk(model, tset, lo, hi)
                done(model, tset, recs, secs)
                if bar is not None:
                    bar.advance(task, hi - lo)
        else:
            import multiprocessing

            # spawn: no onnxruntime thread pools or RVO2 state inherited through fork.
            ctx = multiprocessing.get_context("spawn")
            with ProcessPoolExecutor(max_workers=min(jobs, len(work)), mp_context=ctx) as pool:
                pending = {pool.submit(run_chunk, *w): w for w in work}
                while pending:
                    finished, _ = wait(pending, return_when=FIRST_COMPLETED)
                    for fut in finished:
                        model, tset, lo, hi = pending.pop(fut)
                        recs, secs = fut.result()
                        done(model, tset, recs, secs)
                        if bar is not None:
                            bar.advance(task, hi - lo)
    finally:
        if bar is not None:
            bar.stop()
        if cache is not None:
            for model, tset in pairs:
                if (model.label, tset.label) in touched:
                    cache.save(model, tset, have[(model.label, tset.label)])
    out = {}
    for model, tset in pairs:
        store = have[(model.label, tset.label)]
        out[(model.label, tset.label)] = [
            store[i] for i in range(tset.start, tset.start + tset.cases)
        ]
    return out, compute
