"""``cdplan demo``: the bundled causal and non-causal planners side by side on a test set."""

from __future__ import annotations

import argparse
import time
from typing import Any

from .._text import SUMMARY_METRICS, metric_rows, value_text
from ._checks import check_options
from ._options import add_run_report_options

#: What the demo compares by default: the bundled causal (CD-DRL-MP) and non-causal planners.
DEFAULT_MODELS = ("cd-lstm-rl", "lstm-rl")


HELP = "run the bundled causal and non-causal planners over a test set, side by side"
DESCRIPTION = (
    "Run the bundled causal planner (cd-lstm-rl, CD-DRL-MP on LSTM-RL) and the bundled "
    "non-causal planner (lstm-rl) through the same seeded test cases of the simulator "
    "and print their success / collision / timeout rates, nav time and reward side by "
    "side. Each planner is the ONNX runtime (cdplan.Planner), exactly as a robot embeds "
    "it. Needs the [sim] extra."
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--cases", type=int, default=100, help="number of test cases (default 100)")
    p.add_argument(
        "--obstacles",
        default="1-10",
        help="obstacle count (5) or inclusive range drawn per case (1-10); default 1-10",
    )
    p.add_argument(
        "--scenario",
        choices=["circle-crossing", "square-crossing"],
        default="circle-crossing",
        help="crowd scenario (default circle-crossing)",
    )
    p.add_argument("--seed", type=int, default=0, help="test-set seed (default 0)")
    p.add_argument(
        "--models",
        nargs="+",
        default=list(DEFAULT_MODELS),
        metavar="MODEL",
        help="planners to compare: bundled names or .onnx paths (default: cd-lstm-rl lstm-rl)",
    )
    p.add_argument(
        "--threads", type=int, default=1, help="onnxruntime threads per planner (default 1)"
    )
    add_run_report_options(p, json_help="also write the metrics as JSON here")


def run(args: argparse.Namespace) -> int:
    check_options(args, minimums={"--cases": 1, "--seed": 0}, files=["--json"])

    from rich.console import Console
    from rich.table import Table

    from cdplan.files import atomic_write_json
    from cdplan.runtime import Planner
    from cdplan.sim import PlannerPolicy, make_cases, run_episodes, summarize

    from ._sim import parse_obstacles

    obstacles = parse_obstacles(args.obstacles)
    try:
        planners = {name: Planner.load(name, threads=args.threads) for name in args.models}
    except FileNotFoundError as exc:  # an unknown name or a missing file: a user's error
        raise ValueError(f"--models: {str(exc).removeprefix('model: ')}") from None
    cases = make_cases(args.scenario, args.cases, obstacles, "test", args.seed)
    results: dict[str, dict[str, Any]] = {}
    for name, planner in planners.items():
        t0 = time.perf_counter()
        records = run_episodes(
            PlannerPolicy(planner, name=name),
            cases,
            env_kwargs={"scenario": args.scenario, "obstacles": obstacles},
            progress=not args.no_progress,
            description=f"{name} ({planner.spec.state_name})",
        )
        wall = time.perf_counter() - t0
        steps = sum(r.steps for r in records)
        results[name] = {
            **summarize(records),
            "state": planner.spec.state_name,
            "backbone": planner.spec.backbone,
            "model": planner.source,
            "wall_time_s": wall,
            "decisions": steps,
        }

    table = Table(
        title=f"cdplan demo: {args.scenario}, {args.obstacles} obstacles, {args.cases} test cases"
    )
    table.add_column("metric")
    for name, r in results.items():
        table.add_column(f"{name}\n({r['state']})", justify="right")
    for label, key, spec in metric_rows(*SUMMARY_METRICS, "decisions", "wall_time_s"):
        table.add_row(label, *(value_text(r[key], spec) for r in results.values()))
    Console().print(table)
    if args.json is not None:
        settings = {
            "scenario": args.scenario,
            "obstacles": list(obstacles) if isinstance(obstacles, tuple) else obstacles,
            "cases": args.cases,
            "split": "test",
            "seed": args.seed,
        }
        atomic_write_json(args.json, {"settings": settings, "planners": results})
    return 0
