"""``cdplan sweep SPEC.toml``: train and evaluate a grid of runs, gather one table.

Exit status: 0 when every cell is done, 1 when a cell failed (the others still ran; the table
holds the done ones), 2 for a bad spec or option (before any work). See docs/sweeps.md.
"""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING

from ._checks import check_options, check_output_dir

if TYPE_CHECKING:
    from cdplan.sweep.spec import SweepSpec


HELP = "train and evaluate a grid (backbone x state x scenario x seed x preset), one table"
DESCRIPTION = (
    "Train, export and evaluate every cell of SPEC.toml's grid into OUT/runs/<cell>/ "
    "(result.json when done), then write OUT/table.{md,csv,json}: per (backbone, "
    "state, scenario, preset) the mean over seeds with a 95% t-interval, and a row per "
    "seed. Restarting skips done cells and resumes the others from their checkpoints; "
    "a failed cell (error.txt) does not stop the others (exit status 1). "
    "See docs/sweeps.md."
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("spec", metavar="SPEC.toml", help="the sweep spec (docs/sweeps.md)")
    p.add_argument(
        "--backend",
        choices=["local", "ray"],
        default=None,
        help="local: a process pool; ray: Ray tasks (default: the spec's [sweep] backend)",
    )
    p.add_argument(
        "--jobs",
        type=int,
        default=None,
        metavar="N",
        help="cells at once (local pool size, CPUs of a local Ray instance; default: the spec's)",
    )
    p.add_argument(
        "--ray-address",
        default=None,
        metavar="ADDR",
        help="run on the Ray cluster at ADDR (e.g. HEAD:6379 or auto); default: start a local "
        "Ray instance with --jobs CPUs",
    )
    p.add_argument(
        "--torch-threads",
        type=int,
        default=None,
        metavar="N",
        help="torch threads per cell (default: the spec's [sweep] torch_threads, else 1)",
    )
    p.add_argument("--out", default=None, metavar="DIR", help="sweep folder (default: the spec's)")
    p.add_argument(
        "--dry-run",
        action="store_true",
        help="list the cells and their status (done / partial / todo / failed); run nothing",
    )
    p.add_argument(
        "--retry-failed",
        action="store_true",
        help="run the failed cells again (default: report them and skip them)",
    )


def _dry_run(spec: SweepSpec) -> int:
    from cdplan.sweep.runner import statuses

    state = statuses(spec)
    width = max(len(c.id) for c in spec.cells)
    for cell in spec.cells:
        print(f"{state[cell.id]:<8} {cell.id:<{width}}  {cell.run_dir}")
    counts = {s: sum(v == s for v in state.values()) for s in ("done", "partial", "todo", "failed")}
    print(
        f"sweep {spec.name}: {len(spec.cells)} cells: "
        + ", ".join(f"{n} {s}" for s, n in counts.items())
        + f" ({spec.out})"
    )
    return 0


def run(args: argparse.Namespace) -> int:
    from cdplan.sweep.spec import load_spec

    check_options(args, minimums={"--jobs": 1, "--torch-threads": 1})
    spec = load_spec(args.spec)
    changes = {
        k: v
        for k, v in {
            "backend": args.backend,
            "jobs": args.jobs,
            "out": args.out,
            "torch_threads": args.torch_threads,
        }.items()
        if v is not None
    }
    if changes:
        spec = spec.replace(**changes)
    if args.ray_address and spec.backend != "ray":
        raise ValueError("--ray-address: only with --backend ray")
    if args.dry_run:
        return _dry_run(spec)
    check_output_dir(spec.out, flag="[sweep] out" if args.out is None else "--out")
    from cdplan.sweep.runner import run_sweep

    report = run_sweep(spec, retry_failed=args.retry_failed, ray_address=args.ray_address)
    print()
    print(open(report.files["markdown"], encoding="utf-8").read(), end="")
    return 0 if report.ok else 1
