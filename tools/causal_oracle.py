"""The causal question, part (b) (docs/reproduction.md, "The causal question"): trained planners
with and without the oracle look-ahead, paired on the same test cases.

    python tools/causal_oracle.py RUN [RUN ...] [--cases 500] [--obstacles 1-10] [--seed 0]
        [--scenario circle-crossing] [--json OUT] [--markdown OUT]

RUN: a training run directory (``model.pt``, else ``checkpoint.pt``), e.g. the Table 7 sweep's
``runs/sweeps/table7/runs/lstm-rl-v6-circle-crossing-s0-fast``. Each run's trained decision
module plays the test cases (split ``test``, :class:`cdplan.eval.testsets.TestSet`: the cases
``cdplan eval`` and the sweeps use) twice, greedily, in the trainer's batched lockstep
(:func:`cdplan.train.rollout.run_group`):

* ``cv``: the look-ahead propagates every obstacle at its current velocity, as the exported graph
  does;
* ``oracle``: the look-ahead gets the obstacles' true velocities over the coming step
  (:func:`cdplan.train.rollout.next_obstacle_velocities`). That is exact here, because the
  obstacles do not see the robot, so S_{t+1|a} is the true next state of every obstacle.

Everything else is unchanged: the same weights, history, value and reward. The oracle removes
the one error of the one-step model, the one place where history (S_{t-1}) could carry
information that S_t lacks. If the causal or ``v6`` state helps because its history predicts the
obstacles, its edge over the non-causal state should shrink under the oracle.

Reported per run and mode: success, collision and timeout rates with 95 % bootstrap intervals
over cases, and the paired change oracle - cv per case (:func:`cdplan.eval.stats.
paired_difference`). Per state, over the runs given: the mean of the per-run rates and the
paired change over all (run, case) pairs.
"""

from __future__ import annotations

import argparse
import dataclasses
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from cdplan.eval.stats import bootstrap_ci, paired_cells, paired_difference
from cdplan.eval.testsets import TestSet, parse_obstacle_item
from cdplan.sim.cases import check_obstacles
from cdplan.train.checkpoint import load_decision_module
from cdplan.train.config import TrainConfig
from cdplan.train.rollout import make_envs, run_group
from exporters import resolve_checkpoint, training_metadata

MODES = ("cv", "oracle")
OUTCOMES = ("success", "collision", "timeout")


def load_run(run: str | Path, test: TestSet) -> tuple[Any, TrainConfig]:
    """The trained decision module of ``run`` (``model.pt``, else ``checkpoint.pt``) and its
    training config, pointed at the test set's scenario and obstacle counts."""
    checkpoint = resolve_checkpoint(run)
    module = load_decision_module(checkpoint)
    cfg = TrainConfig.from_dict(training_metadata(checkpoint)["config"])
    low, high = check_obstacles(test.obstacles)
    cfg = dataclasses.replace(cfg, scenario=test.scenario, obstacles_low=low, obstacles_high=high)
    return module, cfg


def outcomes(
    module: Any, cfg: TrainConfig, test: TestSet, *, oracle: bool, batch: int = 50
) -> list[str]:
    """The outcome (``success`` / ``collision`` / ``timeout``) of every case of ``test``, in
    case order, for the greedy ``module`` (``batch`` episodes in lockstep)."""
    cases = test.make_cases()
    envs = make_envs(cfg, batch)
    out: list[str] = []
    for start in range(0, len(cases), len(envs)):
        part = cases[start : start + len(envs)]
        results = run_group(
            envs, part, range(len(part)), cfg, module=module, record=False, oracle=oracle
        )
        by_case = {r.case_index: r.outcome for r in results}
        out += [by_case[i] for i in range(len(part))]
    return out


def _rates(rows: list[str], seed: int) -> dict[str, Any]:
    res: dict[str, Any] = {}
    for name in OUTCOMES:
        x = np.array([r == name for r in rows], dtype=np.float64)
        res[f"{name}_rate"] = float(x.mean())
        res[f"{name}_ci95"] = bootstrap_ci(x, np.mean, seed=seed)
    return res


def measure(run: str | Path, test: TestSet, *, batch: int = 50) -> dict[str, Any]:
    """Both modes of one run: ``{"run", "state", "seed", "cv": rates, "oracle": rates,
    "change": {"success_rate": paired, "collision_rate": paired}, "outcomes": {...}}``."""
    module, cfg = load_run(run, test)
    rows = {m: outcomes(module, cfg, test, oracle=m == "oracle", batch=batch) for m in MODES}
    change = {
        f"{name}_rate": paired_difference(
            [r == name for r in rows["cv"]], [r == name for r in rows["oracle"]], seed=test.seed
        )
        for name in ("success", "collision")
    }
    return {
        "run": str(run),
        "state": module.state,
        "backbone": module.backbone,
        "seed": cfg.seed,
        **{mode: _rates(rows[mode], test.seed) for mode in MODES},
        "change": change,
        "outcomes": rows,
    }


def by_state(results: Sequence[dict[str, Any]], seed: int = 0) -> list[dict[str, Any]]:
    """Per (backbone, state): the runs' mean rates per mode and the paired change over all
    (run, case) pairs."""
    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for r in results:
        groups.setdefault((r["backbone"], r["state"]), []).append(r)
    out = []
    for (backbone, state), rs in groups.items():
        row: dict[str, Any] = {"backbone": backbone, "state": state, "runs": len(rs)}
        for mode in MODES:
            for name in OUTCOMES:
                row[f"{mode}_{name}_rate"] = float(np.mean([r[mode][f"{name}_rate"] for r in rs]))
        for name in ("success", "collision"):
            a = [o == name for r in rs for o in r["outcomes"]["cv"]]
            b = [o == name for r in rs for o in r["outcomes"]["oracle"]]
            row[f"change_{name}_rate"] = paired_difference(a, b, seed=seed)
        out.append(row)
    return out


def table(results: Sequence[dict[str, Any]], seed: int = 0) -> str:
    """Markdown: one row per run, then one per state."""
    head = (
        "| {what} | success cv | success oracle | change | collision cv | collision oracle "
        "| change |\n|---|---:|---:|---|---:|---:|---|"
    )
    lines = [head.format(what="run")]
    for r in results:
        cells = [
            paired_cells(r["cv"][f"{o}_rate"], r["oracle"][f"{o}_rate"], r["change"][f"{o}_rate"])
            for o in ("success", "collision")
        ]
        lines.append(f"| {r['backbone']} {r['state']} s{r['seed']} | {' | '.join(cells)} |")
    lines += ["", head.format(what="state (mean of runs; change paired over all cases)")]
    for s in by_state(results, seed):
        cells = [
            paired_cells(s[f"cv_{o}_rate"], s[f"oracle_{o}_rate"], s[f"change_{o}_rate"])
            for o in ("success", "collision")
        ]
        lines.append(f"| {s['backbone']} {s['state']} ({s['runs']} runs) | {' | '.join(cells)} |")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("runs", nargs="+", help="training run directories")
    parser.add_argument("--cases", type=int, default=500, help="test cases per run (500)")
    parser.add_argument("--obstacles", default="1-10", help="obstacle count or range (1-10)")
    parser.add_argument("--seed", type=int, default=0, help="test-case seed (0)")
    parser.add_argument("--scenario", default="circle-crossing")
    parser.add_argument("--batch", type=int, default=50, help="episodes in lockstep (50)")
    parser.add_argument("--torch-threads", type=int, default=1, help="torch threads (1)")
    parser.add_argument("--json", help="also write the results to this JSON file")
    parser.add_argument("--markdown", help="also write the table to this markdown file")
    args = parser.parse_args(argv)
    test = TestSet(
        label=args.obstacles,
        obstacles=parse_obstacle_item(args.obstacles),
        cases=args.cases,
        seed=args.seed,
        scenario=args.scenario,
    )
    import torch

    torch.set_num_threads(args.torch_threads)
    results = []
    for run in args.runs:
        results.append(measure(run, test, batch=args.batch))
        r = results[-1]
        print(
            f"{run}: success cv {r['cv']['success_rate']:.3f} oracle "
            f"{r['oracle']['success_rate']:.3f}",
            flush=True,
        )
    md = table(results, args.seed)
    print(md)
    from cdplan.files import write_report

    doc = {"test_set": test.to_dict(), "results": results, "by_state": by_state(results)}
    write_report(markdown=args.markdown, text=md, json_path=args.json, doc=doc)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
