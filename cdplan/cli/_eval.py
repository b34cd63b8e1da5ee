"""``cdplan eval``: evaluate planners (ONNX, through cdplan.runtime) or baselines on test sets."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from .._text import SUMMARY_METRICS, metric_rows, value_text
from ._checks import check_options


class _Given(argparse.Action):
    """``store``, and remember in ``namespace.given`` that the option was given: ``--suite``
    refuses the single-set options and replaces the entries' case counts only when asked, while
    the defaults stay as they are for ``cdplan eval`` without ``--suite``."""

    def __call__(self, parser: Any, namespace: Any, values: Any, option_string: Any = None) -> None:
        setattr(namespace, self.dest, values)
        namespace.given = namespace.given | {self.dest}


HELP = "evaluate planners or baselines over seeded test sets (rates, nav time, reward, CIs)"
DESCRIPTION = (
    "Run each MODEL over seeded test cases of the simulator (split 'test', disjoint from "
    "the training and validation cases) and print a table per model with 95% bootstrap "
    "intervals and a per-obstacle-count breakdown. Planners run through cdplan.runtime "
    "(the ONNX graph a robot embeds). Episodes run in parallel worker processes over "
    "chunks of cases; results do not depend on --jobs. --suite NAME runs every family "
    "of a benchmark suite instead (docs/benchmark.md). Needs the [eval] extra."
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "models",
        nargs="+",
        metavar="MODEL",
        help="bundled planner (cd-lstm-rl, lstm-rl), path to a .onnx planner, a run directory "
        "holding model.onnx, or a baseline (orca, straight); LABEL=MODEL sets its label",
    )
    from cdplan._scenarios import SCENARIOS  # the registry; dependency-free
    from cdplan.eval.suites import SUITES  # dependency-free too

    p.add_argument(
        "--suite",
        default=None,
        metavar="NAME",
        help=f"run every entry of a benchmark suite ({', '.join(SUITES)}): one table per entry "
        "(models side by side: success, collision, timeout, nav time, path efficiency, minimum "
        "separation, 95%% CIs) and a summary; --cases overrides each entry's case count; not "
        "with --scenario, --obstacles, --attack, --attack-seed or --csv",
    )
    p.set_defaults(given=frozenset())
    p.add_argument(
        "--scenario",
        choices=SCENARIOS,
        default=SCENARIOS[0],
        action=_Given,
        help=f"crowd scenario (default {SCENARIOS[0]})",
    )
    p.add_argument(
        "--obstacles",
        default="1-10",
        action=_Given,
        help="obstacle count (5), inclusive range drawn per case (1-10), or a comma list of "
        "them with one test set each (1,2,...,10 or 1-4,6-13); set j of a list uses case "
        "indices [j*CASES, (j+1)*CASES) so the sets are independent (default 1-10)",
    )
    p.add_argument(
        "--cases",
        type=int,
        default=500,
        action=_Given,
        help="test cases per set (default 500; with --suite: each entry's own, 500 in world)",
    )
    p.add_argument("--seed", type=int, default=0, help="test-set seed (split 'test'; default 0)")
    p.add_argument(
        "--attack",
        default=None,
        action=_Given,
        metavar="P,DELTA",
        help="position attack (paper eq. 9): with probability P per tick the robot position the "
        "planner sees is replaced by a uniform sample within +-DELTA m per axis; P as 0.1 or "
        "10%%, e.g. --attack 10%%,0.5 (default: no attack)",
    )
    p.add_argument(
        "--attack-seed",
        type=int,
        default=None,
        action=_Given,
        help="seed of the attack streams (episode i uses SeedSequence([seed, i])); default: --seed",
    )
    p.add_argument(
        "--jobs",
        type=int,
        default=None,
        help="worker processes, each loading its own planner (default: number of usable cores; "
        "1 = run in this process)",
    )
    p.add_argument(
        "--bootstrap",
        type=int,
        default=2000,
        help="bootstrap resamples for the 95%% intervals (default 2000)",
    )
    p.add_argument(
        "--cache",
        type=Path,
        default=None,
        metavar="DIR",
        help="reuse / store episode records in DIR (keyed by model file hash, test set and "
        "simulator code); default: no cache",
    )
    p.add_argument(
        "--json", type=Path, default=None, help="write the results and every episode as JSON"
    )
    p.add_argument(
        "--csv",
        type=Path,
        default=None,
        action=_Given,
        help="write one row per model, set and obstacle count",
    )
    p.add_argument(
        "--markdown",
        type=Path,
        default=None,
        metavar="PATH",
        help="with --suite: write the summary and the per-entry tables as markdown",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def _ci(ci: Any, spec: str = ".3f") -> str:
    return "-" if ci is None else f"[{ci[0]:{spec}}, {ci[1]:{spec}}]"


METRIC_ROWS = metric_rows(*SUMMARY_METRICS, nav_time=".3f", reward=".4f")

CSV_HEADER = (
    "model",
    "state",
    "set",
    "obstacles",
    "cases",
    "success_rate",
    "collision_rate",
    "timeout_rate",
    "failure_rate",
    "nav_time",
    "reward",
    "success_ci_low",
    "success_ci_high",
    "nav_time_ci_low",
    "nav_time_ci_high",
    "reward_ci_low",
    "reward_ci_high",
)


def _csv_rows(results: dict[str, Any]) -> list[list[Any]]:
    rows = []
    for label, m in results["models"].items():
        state = (m.get("spec") or {}).get("state", {}).get("name", "")
        for set_label, s in m["sets"].items():
            groups = [("all", s), *s["by_obstacles"].items()]
            for obst, g in groups:
                ci = g.get("ci95") or {}
                lo_hi = []
                for k in ("success_rate", "nav_time", "reward"):
                    c = ci.get(k)
                    lo_hi += [None, None] if c is None else list(c)
                rows.append(
                    [label, state, set_label, obst, g["cases"]]
                    + [g[k] for k in ("success_rate", "collision_rate", "timeout_rate")]
                    + [g["failure_rate"], g["nav_time"], g["reward"]]
                    + lo_hi
                )
    return rows


#: The minimums of the options a single set and a suite share, checked in this order.
RUN_MINIMUMS = {"--seed": 0, "--jobs": 1, "--bootstrap": 1}

#: Options that fix one test set, refused with --suite (each entry fixes its own).
SET_OPTIONS = (
    ("--scenario", "scenario"),
    ("--obstacles", "obstacles"),
    ("--attack", "attack"),
    ("--attack-seed", "attack_seed"),
    ("--csv", "csv"),
)


def run(args: argparse.Namespace) -> int:
    if args.suite is not None:
        return run_suite(args)
    if args.markdown is not None:
        raise ValueError("--markdown: only with --suite")
    check_options(
        args,
        minimums={"--cases": 1, **RUN_MINIMUMS, "--attack-seed": 0},
        files=["--json", "--csv"],
    )
    from cdplan.eval.testsets import parse_attack, parse_obstacles

    obstacle_sets = parse_obstacles(args.obstacles)
    attack = parse_attack(args.attack)

    from rich.console import Console
    from rich.table import Table

    from cdplan.eval.evaluate import evaluate
    from cdplan.eval.io import write_csv_atomic
    from cdplan.eval.models import resolve_models
    from cdplan.eval.runner import EpisodeCache
    from cdplan.eval.testsets import sets_for
    from cdplan.files import atomic_write_json

    models = resolve_models(args.models)
    sets = sets_for(
        obstacle_sets,
        args.cases,
        seed=args.seed,
        scenario=args.scenario,
        attack=attack,
        attack_seed=args.attack_seed,
    )
    results = evaluate(
        models,
        sets,
        jobs=args.jobs,
        progress=not args.no_progress,
        cache=None if args.cache is None else EpisodeCache(args.cache),
        n_resamples=args.bootstrap,
    )

    console = Console()
    attack_txt = (
        "no attack" if attack is None else f"attack P={attack.p_d:g}, delta={attack.delta:g} m"
    )
    for label, m in results["models"].items():
        state = (m.get("spec") or {}).get("state", {}).get("name")
        kind = f"planner, state {state}" if state else m["model"]["kind"]
        t = Table(
            title=f"{label} ({kind}): {args.scenario}, obstacles {args.obstacles}, "
            f"{attack_txt}, test seed {args.seed}",
            min_width=60,
        )
        t.add_column("metric")
        t.add_column("value", justify="right")
        t.add_column("95% CI (bootstrap over cases)", justify="right")
        t.add_row("cases", str(m["cases"]), "")
        for name, key, spec in METRIC_ROWS:
            t.add_row(name, value_text(m[key], spec), _ci(m["ci95"].get(key), spec))
        t.add_row("decisions", str(m["decisions"]), "")
        t.add_row("compute (s)", f"{m['compute_s']:.1f}", "")
        console.print(t)
        groups = [("set", m["sets"])] if len(m["sets"]) > 1 else []
        groups.append(("obstacles", m["by_obstacles"]))
        for title, rows in groups:
            b = Table(title=f"{label}: by {'test set' if title == 'set' else 'obstacle count'}")
            for col in (title, "cases", "success", "collision", "timeout", "nav time", "reward"):
                b.add_column(col, justify="right")
            for n, g in rows.items():
                b.add_row(
                    n,
                    str(g["cases"]),
                    value_text(g["success_rate"]),
                    value_text(g["collision_rate"]),
                    value_text(g["timeout_rate"]),
                    value_text(g["nav_time"]),
                    value_text(g["reward"], ".4f"),
                )
            console.print(b)
    console.print(f"wall time {results['wall_time_s']:.1f} s ({results['settings']['jobs']} jobs)")
    if args.json is not None:
        atomic_write_json(args.json, results)
        console.print(f"wrote {args.json}")
    if args.csv is not None:
        write_csv_atomic(args.csv, CSV_HEADER, _csv_rows(results))
        console.print(f"wrote {args.csv}")
    return 0


def run_suite(args: argparse.Namespace) -> int:
    """``cdplan eval MODEL ... --suite NAME``: every entry of the suite (cdplan.eval.suites)."""
    from cdplan.eval.suites import suite_entries

    suite_entries(args.suite)  # an unknown name fails before any other check
    for flag, name in SET_OPTIONS:
        if name in args.given:
            raise ValueError(f"{flag}: not with --suite (each suite entry fixes its own)")
    check_options(args, minimums=RUN_MINIMUMS, files=["--json", "--markdown"])

    from rich.console import Console
    from rich.table import Table

    from cdplan.eval.models import resolve_models
    from cdplan.eval.runner import EpisodeCache
    from cdplan.eval.suites import (
        entry_table,
        suite_markdown,
        suite_result,
        suite_sets,
        summary_table,
    )
    from cdplan.files import atomic_write, atomic_write_json

    cases = args.cases if "cases" in args.given else None
    sets, notes = suite_sets(args.suite, cases=cases, seed=args.seed)
    console = Console()
    for note in notes:
        console.print(note, markup=False, highlight=False, soft_wrap=True)
    if not sets:
        raise ValueError(f"--suite: no entry of {args.suite!r} has a registered scenario")
    models = resolve_models(args.models)
    result = suite_result(
        args.suite,
        models,
        sets,
        notes=notes,
        jobs=args.jobs,
        progress=not args.no_progress,
        cache=None if args.cache is None else EpisodeCache(args.cache),
        n_resamples=args.bootstrap,
    )

    def show(title: str, header: list[str], rows: list[list[str]]) -> None:
        t = Table(title=title)
        for i, col in enumerate(header):
            t.add_column(col, justify="left" if i == 0 else "right")
        for row in rows:
            t.add_row(*row)
        console.print(t)

    for s in sets:
        show(
            f"{s.label}: {s.scenario}, obstacles {s.to_dict()['obstacles']}, test seed "
            f"{s.seed} (value [95% CI])",
            *entry_table(result, s.label),
        )
    show(f"suite {args.suite}: success rate [95% CI]", *summary_table(result))
    console.print(f"wall time {result['wall_time_s']:.1f} s ({result['settings']['jobs']} jobs)")
    if args.json is not None:
        atomic_write_json(args.json, result)
        console.print(f"wrote {args.json}")
    if args.markdown is not None:
        atomic_write(args.markdown, suite_markdown(result))
        console.print(f"wrote {args.markdown}")
    return 0
