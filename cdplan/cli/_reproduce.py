"""``cdplan reproduce PROTOCOL``: run one of the paper's experiments (docs/reproduction.md)."""

from __future__ import annotations

import argparse
from pathlib import Path

from ._checks import check_options

#: Kept here as plain data so ``cdplan --help`` imports nothing heavy (tests check the sync).
PROTOCOL_NAMES = ("table1", "table2", "table3", "table4", "table5", "fig4", "fig5")


def _int_list(text: str, option: str) -> list[int]:
    try:
        values = [int(s) for s in str(text).split(",")]
    except ValueError:
        raise ValueError(
            f"{option}: expected a comma list of integers like 0,1,2, got {text!r}"
        ) from None
    if not values or any(v < 0 for v in values) or len(set(values)) != len(values):
        raise ValueError(f"{option}: expected distinct integers >= 0, got {text!r}")
    return values


HELP = "reproduce one of the paper's tables / figures (table1..table5, fig4, fig5)"
DESCRIPTION = (
    "Run one of the paper's experiments with the deployed ONNX planners and write "
    "PROTOCOL.json, PROTOCOL.md (the paper's numbers beside ours), episodes.csv.gz and, "
    "for figures, PROTOCOL.png into --out. Planners come from the training runs "
    "RUNS/paper-lstm-rl-{noncausal,causal}-s{SEED}/model.onnx (table5: "
    "RUNS/t5-lstm-rl-...; trained on 5 obstacles), or from --models. Protocols: table1 "
    "(sets of 100..1500 cases), table2 (Levene + t-test over table1's sets), table3 "
    "(500 cases per obstacle count 1..10), table4 (no attack + 8 attacks), table5 "
    "(seen / unseen obstacle counts), fig4 (trajectories), fig5 (metrics vs attack). "
    "Needs the [eval] extra ([train] too for --train-missing or to export a run)."
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("protocol", choices=PROTOCOL_NAMES, help="the experiment to run")
    p.add_argument(
        "--models",
        nargs="+",
        default=None,
        metavar="MODEL",
        help="evaluate these instead of the training runs: bundled names, .onnx paths, run "
        "directories or baselines (orca, straight), LABEL=MODEL to label; planners with state "
        "noncausal / causal are matched with the paper's columns",
    )
    p.add_argument(
        "--baselines",
        nargs="+",
        default=[],
        choices=["orca", "straight"],
        help="also run these baseline robot policies, as extra columns (e.g. orca, the "
        "imitation teacher)",
    )
    p.add_argument(
        "--seeds",
        default="0,1,2",
        help="training seeds of the runs to use (default 0,1,2); several seeds give mean and "
        "t-interval over seeds",
    )
    p.add_argument(
        "--train-missing",
        action="store_true",
        help="train (cdplan train --preset paper) and export every missing run first "
        "(~15 min or more each on 2 cores); without it a missing run is an error that lists "
        "the commands",
    )
    p.add_argument("--runs", type=Path, default=Path("runs"), help="runs folder (default runs)")
    p.add_argument(
        "--out", type=Path, default=None, help="output folder (default results/PROTOCOL)"
    )
    p.add_argument(
        "--test-seed", type=int, default=0, help="test-set seed (split 'test'; default 0)"
    )
    p.add_argument(
        "--sizes",
        default=None,
        help="table1/table2: comma list of set sizes (default 100,200,...,1500)",
    )
    p.add_argument(
        "--cases",
        type=int,
        default=None,
        help="table3/table4/table5/fig5: cases per test set (default 500, as the paper)",
    )
    p.add_argument("--case", type=int, default=0, help="fig4: test case index to draw (default 0)")
    p.add_argument(
        "--jobs",
        type=int,
        default=None,
        help="worker processes (default: number of usable cores)",
    )
    p.add_argument(
        "--cache",
        type=Path,
        default=None,
        metavar="DIR",
        help="episode cache shared by protocols (default RUNS/eval-cache)",
    )
    p.add_argument("--no-cache", action="store_true", help="run every episode afresh")
    p.add_argument("--bootstrap", type=int, default=2000, help="bootstrap resamples (default 2000)")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")


def run(args: argparse.Namespace) -> int:
    seeds = _int_list(args.seeds, "--seeds")
    sizes = None if args.sizes is None else _int_list(args.sizes, "--sizes")
    if sizes is not None and 0 in sizes:
        raise ValueError(f"--sizes: expected sizes >= 1, got {args.sizes!r}")
    check_options(
        args,
        minimums={"--cases": 1, "--jobs": 1, "--test-seed": 0, "--case": 0, "--bootstrap": 1},
    )

    from rich.console import Console

    from cdplan.eval.reproduce import run_protocol

    console = Console()
    out = Path("results") / args.protocol if args.out is None else args.out
    result = run_protocol(
        args.protocol,
        models=args.models,
        baselines=args.baselines,
        seeds=seeds,
        train_missing=args.train_missing,
        runs_dir=args.runs,
        out=out,
        test_seed=args.test_seed,
        sizes=sizes,
        cases=args.cases,
        case=args.case,
        jobs=args.jobs,
        cache_dir="" if args.no_cache else args.cache,
        n_resamples=args.bootstrap,
        progress=not args.no_progress,
        log=lambda msg: console.print(f"[bold]reproduce:[/bold] {msg}"),
    )
    # The report as markdown text: its tables are wider than a terminal renders well.
    print((out / f"{args.protocol}.md").read_text())
    console.print(f"wrote {out}/ ({result['wall_time_s']['total']:.0f} s)")
    return 0
