"""``cdplan export``: a trained run (or checkpoint) -> one verified ONNX planner graph."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

from ._checks import check_options
from ._options import option_values

HELP = "export a trained run to an ONNX planner graph and verify it"
DESCRIPTION = (
    "Export the trained decision module of a run directory (model.pt, else "
    "checkpoint.pt) or of a .pt file to one ONNX graph with the versioned cdplan spec "
    "in its metadata; run onnx.checker; check parity against torch on simulator and "
    "random observations; time Planner.step; optionally quantize to int8. Prints the "
    "report; exits 1 when parity fails. With --safety-horizon S the graph also gets the "
    "safety layer (the best-q command that keeps clear of every obstacle for S seconds at "
    "constant velocities; docs/runtime.md, 'Safety layer'); a .onnx source with "
    "--safety-horizon adds the layer to that file, no checkpoint needed. Needs the [train] "
    "extra."
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "source",
        metavar="RUN_OR_CHECKPOINT",
        help="run directory or .pt file; or a planner .onnx file (with --safety-horizon only)",
    )
    p.add_argument("-o", "--output", required=True, help="path of the .onnx file to write")
    p.add_argument(
        "--quantize",
        choices=["int8"],
        default=None,
        help="also write an int8 dynamically quantized graph as <output stem>.int8.onnx and "
        "report its action agreement with the float graph and its speed",
    )
    p.add_argument(
        "--fixed-obstacles",
        type=int,
        default=None,
        metavar="K",
        help="fixed-shape variant: every obstacle input has exactly K rows (pad with mask 0) "
        "for accelerators without dynamic shapes; default: dynamic obstacle count",
    )
    p.add_argument(
        "--samples",
        type=int,
        default=1000,
        help="parity observations, half from simulator rollouts, half random (default 1000)",
    )
    p.add_argument(
        "--obstacle-range",
        default="none",
        metavar="auto|none|M",
        help="obstacles and walls farther than this from the robot are left out of what the "
        "graph sees (spec format 5): auto = the distance within which 95%% of the obstacles of "
        "the run's training scenario were (measured; the bundled planners), a distance in m, "
        "or none (default: the graph sees every obstacle; docs/runtime.md, 'Far obstacles')",
    )
    p.add_argument(
        "--predictor",
        default=None,
        metavar="NPZ",
        help="a learned one-step obstacle model (tools/obstacle_predictor.py fit) for the "
        "look-ahead instead of constant velocity; states with S_{t-1} (e.g. v6) only "
        "(docs/reproduction.md, 'The causal question'); 'constant-velocity' forces constant "
        "velocity. Default: the look-ahead the run was trained with (--lookahead-predictor of "
        "cdplan train, kept in model.pt; else constant velocity)",
    )
    p.add_argument(
        "--safety-horizon",
        type=float,
        default=None,
        metavar="S",
        help="add the safety layer with this horizon in seconds (spec format 6+; the bundled "
        "planners: 1.5): action and velocity become the best-q candidate that keeps clear of "
        "every obstacle row for S s at constant velocities; q stays the network's. Default: "
        "no layer (action = argmax q, as the paper)",
    )
    p.add_argument(
        "--q-tolerance",
        type=float,
        default=0.0,
        metavar="EPS",
        help="with --safety-horizon: the layer's goal-progress tie-break (spec format 7; the "
        "bundled planners: 0.01). Among the clear candidates whose q is within EPS of the "
        "best clear q, take the one that moves most toward the goal, so that differences the "
        "value network does not resolve do not make the robot crawl. Default 0: the best "
        "clear q (docs/runtime.md, 'Safety layer')",
    )
    p.add_argument(
        "--q-tolerance-ticks",
        type=float,
        default=0.0,
        metavar="K",
        help="with --safety-horizon: the same tie-break with a tolerance of K ticks of delay "
        "(spec format 8): K x best clear q x (1 - gamma^(dt v_pref)), what K ticks of delay "
        "cost there, so it means the same near and far from the goal. With --q-tolerance "
        "too, the larger of the two. Default 0: none",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the parity observations")
    p.add_argument("--opset", type=int, default=17, help="ONNX opset (>= 17, default 17)")
    p.add_argument("--json", metavar="PATH", default=None, help="also write the report as JSON")


def _print_report(report: dict[str, Any]) -> None:
    from rich.console import Console
    from rich.table import Table

    par = report["parity"]
    sources = ", ".join(f"{k} {v['samples']}" for k, v in par["by_source"].items())
    t = Table(title=f"cdplan export: {report['output']}", show_header=False)
    t.add_row("model", f"{report['backbone']} / state {report['state']}")
    t.add_row("inputs", ", ".join(report["inputs"]))
    rng = report["obstacle_range_m"]
    t.add_row(
        "ranges",
        f"goals {report['goal_range_m']:.2f} m, obstacles "
        + ("all" if rng is None else f"within {rng:.1f} m"),
    )
    look = report["lookahead"]
    t.add_row(
        "look-ahead",
        "constant velocity"
        if look["kind"] == "constant-velocity"
        else f"learned obstacle model {look['predictor']}",
    )
    t.add_row(
        "obstacles",
        "dynamic" if report["fixed_obstacles"] is None else f"fixed {report['fixed_obstacles']}",
    )
    t.add_row("sha256", report["sha256"])
    t.add_row(
        "source",
        f"{report['source_checkpoint']} (sha256 {report['source_checkpoint_sha256'][:16]}...)",
    )
    t.add_row(
        "parity samples",
        f"{par['samples']} ({sources})",
    )
    t.add_row("max |q torch - q onnx|", f"{par['max_q_diff']:.3g}")
    t.add_row("identical actions", f"{par['identical_actions']:.4f}")
    t.add_row(
        "near-ties (top-2 gap < 1e-5)", f"{par['ties']} (of which differ: {par['tie_mismatches']})"
    )
    t.add_row("non-tie disagreements", str(par["mismatches"]))
    s = report["step_ms_n10"]
    t.add_row("Planner.step, n=10, 1 thread", f"median {s['median']:.3f} ms, p99 {s['p99']:.3f} ms")
    if "int8" in report:
        q = report["int8"]
        a = q["against_float"]
        t.add_row("int8 graph", q["output"])
        t.add_row(
            "int8 action agreement",
            f"{a['identical_actions']:.4f} (max |q diff| {a['max_q_diff']:.3g})",
        )
        t.add_row(
            "int8 step, n=10",
            f"median {q['step_ms_n10']['median']:.3f} ms ({q['speedup']:.2f}x float)",
        )
    if "safety" in report:
        sr = report["safety"]
        t.add_row(
            "safety layer",
            f"{_describe(sr)}; changed {sr['changed_actions']:.4f} of the actions",
        )
    t.add_row("parity", "[green]OK[/green]" if report["ok"] else "[red]FAILED[/red]")
    Console().print(t)


def _check_args(args: argparse.Namespace) -> None:
    """Every argument error before torch is imported (that alone takes seconds)."""
    check_options(args, minimums={"--samples": 1, "--opset": 17, "--fixed-obstacles": 1})
    args.obstacle_range = _obstacle_range(args.obstacle_range)
    h = args.safety_horizon
    if h is not None and not (math.isfinite(h) and h > 0):
        raise ValueError(f"--safety-horizon: expected a number of seconds > 0, got {h}")
    for flag, tol in (
        ("--q-tolerance", args.q_tolerance),
        ("--q-tolerance-ticks", args.q_tolerance_ticks),
    ):
        if not (math.isfinite(tol) and tol >= 0):
            raise ValueError(f"{flag}: expected a number >= 0, got {tol}")
        if tol > 0 and h is None:
            raise ValueError(
                f"{flag}: the tie-break is part of the safety layer; add --safety-horizon S"
            )
    if not Path(args.source).exists():
        raise ValueError(f"RUN_OR_CHECKPOINT: no such file or directory {args.source!r}")
    if _is_graph(args):
        if h is None:
            raise ValueError(
                "RUN_OR_CHECKPOINT: a .onnx source is already exported; the only change export "
                "makes to it is the safety layer (add --safety-horizon S)"
            )
        given = [
            flag
            for flag, value, default in (
                ("--quantize", args.quantize, None),
                ("--fixed-obstacles", args.fixed_obstacles, None),
                ("--obstacle-range", args.obstacle_range, None),
                ("--predictor", args.predictor, None),
                ("--opset", args.opset, 17),
            )
            if value != default
        ]
        if given:
            raise ValueError(
                f"{', '.join(given)}: not with a .onnx source (they are choices of the export "
                "from a run; only --safety-horizon, --q-tolerance(-ticks), --samples, --seed and "
                "--json apply)"
            )
    check_options(args, files=["-o/--output", "--json"])


def _is_graph(args: argparse.Namespace) -> bool:
    return Path(args.source).suffix.lower() == ".onnx"


def _print_safety_report(report: dict[str, Any]) -> None:
    from rich.console import Console
    from rich.table import Table

    s = report["safety"]
    t = Table(title=f"cdplan export: {report['output']}", show_header=False)
    t.add_row("source", report["source"])
    t.add_row("safety layer", _describe(s))
    t.add_row("sha256", report["sha256"])
    t.add_row("max |q source - q output|", f"{s['max_q_diff']:.3g}")
    t.add_row("actions the layer changed", f"{s['changed_actions']:.4f} of {s['samples']}")
    m = report["step_ms_n10"]
    t.add_row("Planner.step, n=10, 1 thread", f"median {m['median']:.3f} ms, p99 {m['p99']:.3f} ms")
    t.add_row("q unchanged", "[green]OK[/green]" if report["ok"] else "[red]FAILED[/red]")
    Console().print(t)


def _describe(safety: dict[str, Any]) -> str:
    """A report's safety block in words (the exporter is imported by then: see ``run``)."""
    from exporters import describe_safety_layer

    return describe_safety_layer(
        safety["horizon_s"], safety.get("q_tolerance", 0.0), safety.get("q_tolerance_ticks", 0.0)
    )


def _obstacle_range(text: str) -> str | float | None:
    """``--obstacle-range`` text -> what ``export_run`` takes (ValueError naming the flag)."""
    if text in ("auto", "none"):
        return None if text == "none" else "auto"
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"--obstacle-range: expected auto, none or a distance > 0 m, got {text!r}")
    return value


def run(args: argparse.Namespace) -> int:
    _check_args(args)
    from rich.console import Console

    from cdplan._progress import progress_bar
    from cdplan.files import atomic_write

    console = Console(stderr=True)
    # One stage line per step on stderr and, on a terminal, an elapsed-time bar while a stage
    # runs (erased when done); in logs only the stage lines. stdout keeps only the report.
    with progress_bar(console=console, transient=True, disable=not console.is_terminal) as bar:
        task = bar.add_task("importing torch and the exporter", total=None)

        def stage(msg: str) -> None:
            bar.console.print(f"cdplan export: {msg}", highlight=False)
            bar.update(task, description=msg)

        stage("importing torch and the exporter")

        from exporters import export_run, export_safety

        if _is_graph(args):
            report = export_safety(
                args.source,
                args.output,
                horizon_s=args.safety_horizon,
                q_tolerance=args.q_tolerance,
                q_tolerance_ticks=args.q_tolerance_ticks,
                log=stage,
                **option_values(args, "samples", "seed"),
            )
        else:
            options = option_values(args, "quantize", "fixed_obstacles", "samples", "seed", "opset")
            report = export_run(
                args.source,
                args.output,
                obstacle_range=args.obstacle_range,
                predictor=args.predictor,
                safety_horizon_s=args.safety_horizon,
                safety_q_tolerance=args.q_tolerance,
                safety_q_tolerance_ticks=args.q_tolerance_ticks,
                log=stage,
                **options,
            )
    (_print_safety_report if _is_graph(args) else _print_report)(report)
    if args.json:
        atomic_write(args.json, json.dumps(report, indent=2) + "\n")
    return 0 if report["ok"] else 1
