"""The training-run convention of ``cdplan reproduce``: where each protocol's planners live.

A protocol of family ``F`` with training seed ``S`` uses the run directories

* ``paper``: ``RUNS/paper-lstm-rl-{noncausal,causal}-s{S}/`` — ``cdplan train --backbone
  lstm-rl --state {noncausal,causal} --preset paper --seed S`` (1-10 obstacles per episode);
* ``t5``: ``RUNS/t5-lstm-rl-{noncausal,causal}-s{S}/`` — the same with ``--obstacles-low 5
  --obstacles-high 5`` (Table 5: trained on 5 obstacles);

each exported to ``model.onnx`` inside the run directory (``cdplan export RUN -o
RUN/model.onnx``). A run with ``model.pt`` but no ``model.onnx`` is exported on the spot (and
said so); a missing run is trained only with ``--train-missing`` (never silently); a run
directory without ``model.pt`` (training in progress or interrupted) is never touched.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from cdplan.sim import RUN_ONNX_NAME, ModelRef, resolve_model

STATES = ("noncausal", "causal")
FAMILIES: dict[str, dict] = {
    "paper": {"pattern": "paper-lstm-rl-{state}-s{seed}", "overrides": {}},
    "t5": {
        "pattern": "t5-lstm-rl-{state}-s{seed}",
        "overrides": {"obstacles_low": 5, "obstacles_high": 5},
    },
}


@dataclass(frozen=True)
class RunDir:
    """One training run of the convention."""

    family: str
    state: str
    seed: int
    path: Path

    @property
    def onnx(self) -> Path:
        """Path of the run's exported graph (``model.onnx``; it may not exist yet)."""
        return self.path / RUN_ONNX_NAME

    def status(self) -> str:
        """``"ready"`` (model.onnx), ``"trained"`` (model.pt, not exported), ``"incomplete"``
        (directory without model.pt) or ``"missing"``."""
        if self.onnx.is_file():
            return "ready"
        if (self.path / "model.pt").is_file():
            return "trained"
        if self.path.exists():
            return "incomplete"
        return "missing"

    def train_command(self) -> str:
        """The ``cdplan train`` command line that creates this run."""
        extra = "".join(
            f" --{k.replace('_', '-')} {v}" for k, v in FAMILIES[self.family]["overrides"].items()
        )
        return (
            f"cdplan train --backbone lstm-rl --state {self.state} --preset paper "
            f"--seed {self.seed}{extra} --out {self.path}"
        )

    def export_command(self) -> str:
        """The ``cdplan export`` command line that writes this run's ``model.onnx``."""
        return f"cdplan export {self.path} -o {self.onnx}"


def run_dirs(runs_dir: str | Path, family: str, seeds: Sequence[int]) -> list[RunDir]:
    """The run directories of ``family`` for ``seeds``, non-causal then causal per seed."""
    if family not in FAMILIES:
        raise ValueError(f"family: expected one of {list(FAMILIES)}, got {family!r}")
    pattern = FAMILIES[family]["pattern"]
    return [
        RunDir(family, state, int(seed), Path(runs_dir) / pattern.format(state=state, seed=seed))
        for seed in seeds
        for state in STATES
    ]


def export(run: RunDir, log: Callable[[str], None] = print) -> None:
    """Export ``run``'s model.pt to model.onnx (verified parity); ValueError when it fails."""
    from exporters import export_run

    log(f"exporting {run.path} -> {run.onnx}")
    report = export_run(run.path, run.onnx)
    if not report["ok"]:
        run.onnx.unlink(missing_ok=True)
        raise ValueError(f"export of {run.path}: ONNX / torch parity failed ({report['parity']})")


def train(run: RunDir, *, progress: bool = True, log: Callable[[str], None] = print) -> None:
    """Train ``run`` with the paper preset and the family's overrides (``cdplan.train``)."""
    from cdplan.train import preset
    from cdplan.train import train as train_run

    cfg = preset(
        "paper",
        backbone="lstm-rl",
        state=run.state,
        seed=run.seed,
        **FAMILIES[run.family]["overrides"],
    )
    log(f"training {run.path} ({run.train_command()})")
    train_run(cfg, run.path, progress=progress)


def prepare(
    runs: Sequence[RunDir],
    *,
    train_missing: bool = False,
    progress: bool = True,
    log: Callable[[str], None] = print,
) -> dict[RunDir, ModelRef]:
    """A :class:`ModelRef` per run: export trained runs, train missing ones when allowed.

    Raises ``ValueError`` listing every run that is missing (with the commands that make it)
    or incomplete, before doing any work.
    """
    problems = []
    for run in runs:
        status = run.status()
        if status == "incomplete":
            problems.append(
                f"  {run.path}: exists without model.pt (training in progress or interrupted; "
                f"finish it with `{run.train_command()} --resume`)"
            )
        elif status == "missing" and not train_missing:
            problems.append(
                f"  {run.path}: missing; `{run.train_command()}` then `{run.export_command()}`"
                " (or pass --train-missing)"
            )
    if problems:
        raise ValueError("training runs not available:\n" + "\n".join(problems))
    out = {}
    for run in runs:
        status = run.status()
        if status == "missing":
            train(run, progress=progress, log=log)
            status = run.status()
        if status == "trained":
            export(run, log=log)
        out[run] = resolve_model(f"{run.state}-s{run.seed}={run.path}")
    return out
