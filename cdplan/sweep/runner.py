"""Run a sweep's cells on a backend, skip finished ones, gather the table.

Backends run :func:`cdplan.sweep.cell.run_cell_safe` once per cell to run, and yield each
outcome as it finishes:

* ``local``: a :class:`concurrent.futures.ProcessPoolExecutor` of ``jobs`` spawned processes
  (spawn: no torch / onnxruntime thread pools or RVO2 state inherited through fork);
* ``ray``: one ``ray.remote`` task per cell (``num_cpus`` = the cell's torch threads, no
  retries) on a local Ray instance with ``num_cpus=jobs``, or on the cluster at ``ray_address``
  (then Ray's scheduler, not ``jobs``, decides how many run at once).

Restart rules (:func:`run_sweep`): a cell with ``result.json`` is done and skipped (its stored
config and test set must equal the spec's, else the sweep stops before any work); a cell with
``error.txt`` is reported as failed again unless ``retry_failed``; any other cell runs, and its
training resumes from the run's last checkpoint. One cell's exception never stops the others.
A worker process that dies (out of memory, a crash in native code) gives a failed outcome
without ``error.txt`` for the cells it takes down (with ``local``, every cell still in the
broken pool), so a restart runs them again.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, cast

from cdplan.train.config import SPEED_ONLY_FIELDS, TrainConfig

from .cell import ERROR_NAME, CellTask, cell_status, read_result, run_cell, run_cell_safe
from .spec import SweepSpec
from .table import build_table, write_table

CellFn = Callable[[CellTask], dict[str, Any]]


@dataclass
class SweepReport:
    """What :func:`run_sweep` did: every cell's outcome, the table and its files."""

    spec: SweepSpec
    outcomes: dict[str, dict[str, Any]] = field(default_factory=dict)
    table: dict[str, Any] = field(default_factory=dict)
    files: dict[str, Path] = field(default_factory=dict)

    def ids(self, status: str) -> list[str]:
        """Ids of the cells with ``status`` (``done`` / ``failed``), in grid order."""
        return [c.id for c in self.spec.cells if self.outcomes[c.id]["status"] == status]

    @property
    def failed(self) -> list[str]:
        """Ids of the failed cells (this run's failures and the skipped failed ones)."""
        return self.ids("failed")

    @property
    def ok(self) -> bool:
        """Whether every cell is done."""
        return not self.failed


def tasks_for(spec: SweepSpec) -> list[CellTask]:
    """One :class:`CellTask` per cell of ``spec``, in grid order."""
    return [CellTask(c, spec.eval, spec.export_samples, spec.export_seed) for c in spec.cells]


def statuses(spec: SweepSpec) -> dict[str, str]:
    """Cell id -> ``done`` / ``failed`` / ``partial`` / ``todo`` (see :func:`cell_status`)."""
    return {c.id: cell_status(c.run_dir) for c in spec.cells}


def check_done(spec: SweepSpec) -> dict[str, dict[str, Any]]:
    """The results of the done cells; ``ValueError`` when one was made with another config or
    test set (the spec changed under an existing sweep folder)."""
    out = {}
    # the table's metrics are read from the results: changing them needs no rerun
    ev = {k: v for k, v in spec.eval.to_dict().items() if k != "metrics"}
    # a training option added after a result was made is absent from its config: that run had
    # the option's default (as TrainConfig.from_dict reads old configs)
    defaults = TrainConfig().to_dict()
    for cell in spec.cells:
        if cell_status(cell.run_dir) != "done":
            continue
        res = read_result(cell.run_dir)
        cfg = cell.config.to_dict()
        stored = res.get("config", {})
        # options that change only the speed, not the function trained, are not compared: a
        # result made without one is a result of the config with it
        diff = sorted(
            k for k in cfg if k not in SPEED_ONLY_FIELDS and stored.get(k, defaults[k]) != cfg[k]
        )
        diff += sorted(f"eval.{k}" for k in ev if res.get("eval", {}).get(k) != ev[k])
        if diff:
            raise ValueError(
                f"cell {cell.id}: {cell.run_dir / 'result.json'} was made with other settings "
                f"({', '.join(diff)}); use another [sweep] out folder or remove that run"
            )
        out[cell.id] = res
    return out


def _last_line(text: str) -> str:
    lines = [x for x in text.strip().splitlines() if x.strip()]
    return lines[-1] if lines else "(empty error.txt)"


def _lost(task: CellTask, exc: BaseException) -> dict[str, Any]:
    """Outcome of a cell whose worker died (no outcome came back). No error.txt: the crash may
    belong to another cell of the same pool (a dead local worker breaks the whole pool), so
    the next run of the sweep runs this cell again, resuming its checkpoint."""
    return {
        "cell": task.cell.id,
        "status": "failed",
        "seconds": None,
        "error": f"worker lost ({type(exc).__name__}: {exc}); not finished, the next run "
        "of the sweep runs it again",
    }


def _require_ray() -> None:
    import importlib.util

    if importlib.util.find_spec("ray") is None:
        raise ValueError("--backend ray: Ray is not installed (pip install 'cdplan[sweep]')")


def run_local(tasks: Sequence[CellTask], *, jobs: int, cell_fn: CellFn) -> Iterator[dict]:
    """The ``local`` backend: outcomes in the order the cells finish."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    ctx = multiprocessing.get_context("spawn")
    pool = ProcessPoolExecutor(max_workers=min(jobs, len(tasks)), mp_context=ctx)
    try:
        futures = {pool.submit(run_cell_safe, t, cell_fn): t for t in tasks}
        for fut in as_completed(futures):
            try:
                yield fut.result()
            except Exception as exc:  # BrokenProcessPool: a worker died, the pool with it
                yield _lost(futures[fut], exc)
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def run_ray(
    tasks: Sequence[CellTask],
    *,
    jobs: int,
    cell_fn: CellFn,
    address: str | None = None,
    cpus_per_cell: int = 1,
) -> Iterator[dict]:
    """The ``ray`` backend (module docstring). Connects with ``ray.init(address=address)`` or
    starts a local instance of ``jobs`` CPUs; shuts down what it started or connected."""
    _require_ray()
    import ray

    connected = False
    if not ray.is_initialized():
        if address:
            ray.init(address=address, logging_level=logging.WARNING)
        else:
            ray.init(num_cpus=jobs, include_dashboard=False, logging_level=logging.WARNING)
        connected = True
    try:
        # seen with both parameters: ray's overloads would pick the one-argument form (cell_fn
        # has a default) and reject the two-argument .remote call below
        fn = cast(
            "Callable[[CellTask, Callable[[CellTask], dict[str, Any]]], dict[str, Any]]",
            run_cell_safe,
        )
        remote = ray.remote(num_cpus=cpus_per_cell, max_retries=0)(fn)
        refs = {remote.remote(t, cell_fn): t for t in tasks}
        pending = list(refs)
        while pending:
            ready, pending = ray.wait(pending, num_returns=1)
            for ref in ready:
                try:
                    yield ray.get(ref)
                except Exception as exc:  # the task's worker died (WorkerCrashedError, ...)
                    yield _lost(refs[ref], exc)
    finally:
        if connected:
            ray.shutdown()


def _progress_line(k: int, n: int, outcome: dict[str, Any], spec: SweepSpec) -> str:
    secs = "" if outcome["seconds"] is None else f"{outcome['seconds']:7.1f} s  "
    head = f"[{k}/{n}] {outcome['status']:<6} {outcome['cell']}  {secs}"
    if outcome["status"] == "done":
        m = spec.eval.metrics[0]
        value = outcome["result"]["metrics"][m]
        return head + f"{m} {'-' if value is None else format(value, '.3f')}"
    error_txt = spec.runs_dir / outcome["cell"] / ERROR_NAME
    if "traceback" not in outcome:  # a lost worker: nothing was written
        return head + outcome["error"]
    return head + f"{outcome['error']} (traceback: {error_txt})"


def run_sweep(
    spec: SweepSpec,
    *,
    retry_failed: bool = False,
    ray_address: str | None = None,
    cell_fn: CellFn = run_cell,
    log: Callable[[str], None] = print,
) -> SweepReport:
    """Run every cell that is not done on ``spec.backend`` with ``spec.jobs``, then write the
    table (``OUT/table.{md,csv,json}``) over all done cells; see the module docstring.

    ``cell_fn``: the per-cell work (default :func:`run_cell`; tests pass fakes; it must be
    importable by the workers). Failed cells are in ``report.failed``; nothing is raised for
    them. ``log``: one line per finished cell and a summary.
    """
    if ray_address and spec.backend != "ray":
        raise ValueError("--ray-address: only with --backend ray")
    if spec.backend == "ray":
        _require_ray()
    report = SweepReport(spec)
    results = check_done(spec)
    state = statuses(spec)
    todo = []
    for task in tasks_for(spec):
        cid = task.cell.id
        if cid in results:
            report.outcomes[cid] = {"cell": cid, "status": "done", "skipped": True}
        elif state[cid] == "failed" and not retry_failed:
            text = (task.run_dir / ERROR_NAME).read_text(encoding="utf-8", errors="replace")
            report.outcomes[cid] = {
                "cell": cid,
                "status": "failed",
                "skipped": True,
                "error": _last_line(text),
            }
        else:
            todo.append(task)
    n_failed = sum(o["status"] == "failed" for o in report.outcomes.values())
    where = spec.backend if not ray_address else f"ray at {ray_address}"
    log(
        f"sweep {spec.name}: {len(spec.cells)} cells, {len(results)} done, "
        f"{n_failed} failed (not retried; --retry-failed reruns them), {len(todo)} to run "
        f"({where}, {spec.jobs} jobs) in {spec.out}"
    )
    if todo:
        if spec.backend == "local":
            outcomes = run_local(todo, jobs=spec.jobs, cell_fn=cell_fn)
        else:
            outcomes = run_ray(
                todo,
                jobs=spec.jobs,
                cell_fn=cell_fn,
                address=ray_address,
                cpus_per_cell=spec.torch_threads,
            )
        for k, outcome in enumerate(outcomes, 1):
            cid = outcome["cell"]
            if outcome["status"] == "done":
                results[cid] = outcome["result"]
                run_dir = spec.runs_dir / cid
                if cell_status(run_dir) != "done":  # run on a node without the shared folder
                    from .cell import write_result

                    write_result(run_dir, outcome["result"])
            report.outcomes[cid] = {k2: v for k2, v in outcome.items() if k2 != "result"}
            log(_progress_line(k, len(todo), outcome, spec))
    report.table = build_table(spec, results)
    report.files = write_table(report.table, spec.out)
    ran = [o for o in report.outcomes.values() if not o.get("skipped")]
    secs = sum(o["seconds"] or 0.0 for o in ran)
    log(
        f"sweep {spec.name}: {len(report.ids('done'))} of {len(spec.cells)} cells done "
        f"({sum(o['status'] == 'done' for o in ran)} run now, {secs:.1f} s of cell time), "
        f"{len(report.failed)} failed; table: {report.files['markdown']}"
    )
    for cid in report.failed:
        log(f"  failed: {cid}: {report.outcomes[cid]['error']}")
    return report
