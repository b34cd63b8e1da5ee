"""Two models of a training seed, paired on the run's own validation cases.

    python tools/val_compare.py RUN_DIR [RUN_DIR ...] [--cases 500] [--json OUT]
    python tools/val_compare.py RUN_DIR [RUN_DIR ...] --versus OTHER_DIR [OTHER_DIR ...]

For each run trained with ``weight_average_episodes`` (``model.pt`` the average, ``model-last.pt``
the last online weights; docs/training.md, "Averaged weights"), both play the run's first
``--cases`` validation cases (split 'val', the run's seed: the cases of its final validation,
never the test cases) through the trainer's own greedy episodes, and the tool prints success,
collision and timeout rates of both and the paired change average - last per case with a 95 %
bootstrap interval (:func:`cdplan.eval.stats.paired_difference`), then over all runs' cases.
This is how the option was screened on training seeds other than the acceptance seeds.

With ``--versus``, each run's ``model.pt`` is paired instead with the ``model.pt`` of the
matching other run (same seed and scenario; e.g. the run extended with ``cdplan train
--extend-from``): the change printed is other - run, on the first run's validation cases.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence
from pathlib import Path

import torch

from cdplan.eval.stats import paired_difference
from cdplan.files import atomic_write_json
from cdplan.train.checkpoint import load_decision_module
from cdplan.train.config import TrainConfig
from cdplan.train.rollout import make_envs
from cdplan.train.session import episode_setup
from cdplan.train.trainer import LAST_MODEL_NAME, MODEL_NAME, SUMMARY_NAME
from cdplan.train.workers import run_block

MODELS = {"average": MODEL_NAME, "last": LAST_MODEL_NAME}


def _config(run: Path) -> TrainConfig:
    return TrainConfig.from_dict(json.loads((run / SUMMARY_NAME).read_text())["config"])


def outcomes(
    run: Path, model: Path, cases: int, threads: int, *, split: str = "val", start: int = 0
) -> list[str]:
    """Outcome per case ``start .. start + cases - 1`` of ``split`` (the validation cases by
    default) of ``run``'s seed for the model file."""
    cfg = _config(run)
    module = load_decision_module(model)
    session = episode_setup(module, cfg, threads=threads)
    envs = make_envs(cfg, cfg.parallel_envs)
    results = run_block(cfg, envs, split, start, start + cases, module=module, session=session)
    return [r.outcome for r in sorted(results, key=lambda r: r.case_index)]


def _change(d: dict) -> str:
    ci = d["ci95"]
    return f"{d['difference']:+.3f}" + ("" if ci is None else f" [{ci[0]:+.3f}, {ci[1]:+.3f}]")


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("runs", nargs="+", type=Path, help="finished run directories")
    ap.add_argument("--cases", type=int, default=500, help="validation cases (default 500)")
    ap.add_argument("--threads", type=int, default=2, help="torch/onnxruntime threads")
    ap.add_argument(
        "--versus",
        nargs="+",
        type=Path,
        help="pair each run's model.pt with the model.pt of this run instead (one per run)",
    )
    ap.add_argument("--json", type=Path, help="write the per-run rates and changes here")
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)
    if args.versus is None:
        base, other = "last", "average"
        pairs = [(run, {k: run / f for k, f in MODELS.items()}) for run in args.runs]
        hint = "a finished run with weight averaging?"
    else:
        if len(args.versus) != len(args.runs):
            ap.error(
                f"--versus: expected {len(args.runs)} runs (one per run), got {len(args.versus)}"
            )
        base, other = "run", "versus"
        pairs = [
            (run, {"run": run / MODEL_NAME, "versus": o / MODEL_NAME})
            for run, o in zip(args.runs, args.versus, strict=True)
        ]
        hint = "a finished run?"
    for run, models in pairs:
        dirs = {run, *(m.parent for m in models.values())}
        files = [*(d / SUMMARY_NAME for d in sorted(dirs)), *models.values()]
        missing = [p for p in files if not p.is_file()]
        if missing:
            ap.error(f"{run}: no {', '.join(map(str, missing))} ({hint})")
        a = _config(run)
        for d in dirs - {run}:
            b = _config(d)
            if (a.seed, a.scenario) != (b.seed, b.scenario):
                ap.error(
                    f"--versus: expected seed {a.seed} and scenario {a.scenario!r} (as {run}), "
                    f"got {b.seed} and {b.scenario!r}"
                )
    rows, pooled = [], {base: [], other: []}
    print(f"{'run':48s} {base:>7s} {other:>8s}  change [95% CI]")
    for run, models in pairs:
        got = {k: outcomes(run, f, args.cases, args.threads) for k, f in models.items()}
        row = {
            "run": str(run),
            "models": {k: str(f) for k, f in models.items()},
            "cases": args.cases,
        }
        for k, out in got.items():
            for o in ("success", "collision", "timeout"):
                row[f"{k}_{o}_rate"] = sum(x == o for x in out) / len(out)
            pooled[k] += [float(x == "success") for x in out]
        a, b = ([float(x == "success") for x in got[k]] for k in (base, other))
        row["success_change"] = paired_difference(a, b)
        rows.append(row)
        print(
            f"{run.name:48s} {row[f'{base}_success_rate']:7.3f} {row[f'{other}_success_rate']:8.3f}"
            f"  {_change(row['success_change'])}"
        )
    total = paired_difference(pooled[base], pooled[other])
    print(f"{'all runs':64s}  {_change(total)}")
    if args.json:
        atomic_write_json(args.json, {"runs": rows, "success_change": total}, sort_keys=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
