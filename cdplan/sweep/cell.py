"""One cell of a sweep: train (or resume), export, evaluate, write ``result.json``.

A cell's run folder ``OUT/runs/<cell id>/`` holds the training run (``log.csv``,
``checkpoint.pt``, ``model.pt``, ``summary.json``: :func:`cdplan.train.train`), the exported
graph ``model.onnx`` (:func:`exporters.export_run`, what ``cdplan export`` runs) and
``result.json`` (the evaluation through ``cdplan.runtime``, :func:`cdplan.eval.evaluate.evaluate`),
written atomically last: a folder with ``result.json`` is a finished cell. A cell that raises
leaves ``error.txt`` (the traceback) instead.

:func:`run_cell` is what every backend calls in its worker; :func:`run_cell_safe` wraps any cell
function so that an exception becomes a ``"failed"`` outcome, never a lost worker.
"""

from __future__ import annotations

import json
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ._files import write_json, write_text
from .spec import TABLE_METRICS, Cell, EvalSpec

RESULT_NAME = "result.json"
ERROR_NAME = "error.txt"
MODEL_ONNX_NAME = "model.onnx"
#: Format of result.json; bump when keys change incompatibly.
RESULT_FORMAT = 1
STATUSES = ("done", "failed", "partial", "todo")
#: One letter per episode in result.json's ``outcomes`` strings.
OUTCOME_LETTERS = {"success": "s", "collision": "c", "timeout": "t"}
#: Keys of the training run's final validation copied into result.json.
_VALIDATION_KEYS = ("cases", "success_rate", "collision_rate", "timeout_rate", "nav_time", "reward")


@dataclass(frozen=True)
class CellTask:
    """Everything a worker needs to run one cell (picklable, plain paths)."""

    cell: Cell
    eval: EvalSpec
    export_samples: int = 1000
    export_seed: int = 0

    @property
    def run_dir(self) -> Path:
        """The cell's run folder ``OUT/runs/<cell id>``."""
        return self.cell.run_dir


def cell_status(run_dir: Path) -> str:
    """``done`` (result.json), ``failed`` (error.txt), ``partial`` (a run folder with training
    files, e.g. a killed run that resumes from its checkpoint) or ``todo``."""
    run_dir = Path(run_dir)
    if (run_dir / RESULT_NAME).is_file():
        return "done"
    if (run_dir / ERROR_NAME).is_file():
        return "failed"
    if run_dir.is_dir() and any(run_dir.iterdir()):
        return "partial"
    return "todo"


def read_result(run_dir: Path) -> dict[str, Any]:
    """The content of ``run_dir/result.json``."""
    return json.loads((Path(run_dir) / RESULT_NAME).read_text(encoding="utf-8"))


def write_result(run_dir: Path, result: dict[str, Any]) -> None:
    """Write ``result.json`` into ``run_dir`` (atomic: its presence means the cell is done)."""
    write_json(Path(run_dir) / RESULT_NAME, result)


def _train(task: CellTask) -> dict[str, Any]:
    from cdplan.train import train
    from cdplan.train.trainer import SUMMARY_NAME

    run = task.run_dir
    summary_path = run / SUMMARY_NAME
    if summary_path.is_file() and (run / "model.pt").is_file():
        return json.loads(summary_path.read_text(encoding="utf-8"))
    # resume=True also starts a fresh run when there is no checkpoint yet
    return train(task.cell.config, run, resume=True, progress=False)


def _export(task: CellTask) -> dict[str, Any]:
    import torch

    from exporters import export_run

    out = task.run_dir / MODEL_ONNX_NAME
    threads = torch.get_num_threads()
    torch.set_num_threads(task.cell.config.torch_threads)
    try:
        report = export_run(task.run_dir, out, samples=task.export_samples, seed=task.export_seed)
    finally:
        torch.set_num_threads(threads)
    if not report["ok"]:
        out.unlink(missing_ok=True)
        raise RuntimeError(f"export: ONNX / torch parity failed ({report['parity']})")
    return report


def _evaluate(task: CellTask) -> dict[str, Any]:
    from cdplan.eval.evaluate import evaluate
    from cdplan.eval.models import resolve_model

    label = task.cell.id
    result = evaluate(
        [resolve_model(f"{label}={task.run_dir}")],
        task.eval.test_sets(task.cell.scenario),
        jobs=1,
        progress=False,
        n_resamples=task.eval.bootstrap,
    )
    return result["models"][label]


def outcome_strings(episodes: list[dict[str, Any]]) -> dict[str, str]:
    """Test set label -> one letter per case in case order (``s`` success, ``c`` collision,
    ``t`` timeout): the cell's per-case outcomes, for comparisons paired on the same cases."""
    by_set: dict[str, list[dict[str, Any]]] = {}
    for e in episodes:
        by_set.setdefault(str(e["set"]), []).append(e)
    return {
        label: "".join(
            OUTCOME_LETTERS[e["outcome"]] for e in sorted(eps, key=lambda e: e["case_index"])
        )
        for label, eps in by_set.items()
    }


def run_cell(task: CellTask) -> dict[str, Any]:
    """Train (resuming a checkpoint; skipped when the run finished), export, evaluate; writes
    and returns ``result.json``'s content. Wall times are in ``timing`` (seconds), which the
    table leaves out (they differ between a run and its resumed copy)."""
    from cdplan._version import __version__

    cell = task.cell
    cell.run_dir.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    summary = _train(task)
    t1 = time.perf_counter()
    report = _export(task)
    t2 = time.perf_counter()
    ev = _evaluate(task)
    t3 = time.perf_counter()
    val = summary.get("validation") or {}
    result = {
        "format": RESULT_FORMAT,
        "cell": cell.id,
        "axes": cell.axes(),
        "config": cell.config.to_dict(),
        "eval": task.eval.to_dict(),
        "metrics": {"cases": ev["cases"], **{k: ev[k] for k in TABLE_METRICS}},
        "ci95": ev["ci95"],
        "by_obstacles": ev["by_obstacles"],
        "outcomes": outcome_strings(ev["episodes"]),
        "validation": {k: val.get(k) for k in _VALIDATION_KEYS},
        "export": {
            "model": MODEL_ONNX_NAME,
            "sha256": report["sha256"],
            "parity": {k: report["parity"][k] for k in ("max_q_diff", "identical_actions")},
        },
        "timing": {
            "train_wall_s": summary.get("wall_time_s"),
            "train_s": t1 - t0,
            "export_s": t2 - t1,
            "eval_s": t3 - t2,
        },
        "cdplan": __version__,
    }
    write_result(cell.run_dir, result)
    return result


def run_cell_safe(
    task: CellTask, cell_fn: Callable[[CellTask], dict[str, Any]] = run_cell
) -> dict[str, Any]:
    """``cell_fn(task)`` as an outcome ``{"cell", "status", "seconds", "result" | "error"}``.

    An exception writes ``error.txt`` (the traceback) into the run folder and gives status
    ``"failed"`` with the exception's last line as ``error``; the stale ``error.txt`` of an
    earlier try is removed first. ``KeyboardInterrupt`` / ``SystemExit`` pass through.
    """
    error_path = task.run_dir / ERROR_NAME
    t0 = time.perf_counter()
    try:
        error_path.unlink(missing_ok=True)
        result = cell_fn(task)
    except Exception as exc:
        text = traceback.format_exc()
        try:
            write_text(error_path, text)
        except Exception:  # the outcome still carries the error
            text += "\n(could not write error.txt)\n"
        return {
            "cell": task.cell.id,
            "status": "failed",
            "seconds": time.perf_counter() - t0,
            "error": f"{type(exc).__name__}: {exc}",
            "traceback": text,
        }
    return {
        "cell": task.cell.id,
        "status": "done",
        "seconds": time.perf_counter() - t0,
        "result": result,
    }
