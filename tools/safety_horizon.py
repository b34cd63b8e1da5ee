"""Choose a safety-layer horizon on validation cases: success per world-suite family per horizon.

For each horizon H (0 = the planner as it is) and each goal-progress tie-break tolerance
(``--q-tolerances``; with a layer only), the model gets the safety layer
(``exporters.add_safety``, docs/runtime.md "Safety layer") and runs the families of the ``world``
suite on cases of the **validation** split (``split="val"``, case indices from
:data:`VAL_START` + 1000 x the entry's block, so never a case of the test tables and never a
validation case the trainer used, which start at 0). Prints one row per horizon (success /
collision / timeout per family and the mean success) and writes them as JSON::

    python tools/safety_horizon.py --model cd-lstm-rl --json results/benchmark/safety_horizon.json
    python tools/safety_horizon.py --model NET.onnx --horizons 1,1.5 --q-tolerances 0,0.01

``--model`` is a planner without a layer (a bundled name, or a path); long routes are left out
unless ``--entries`` names them (they cost more than all other families together). Needs the
``[train]`` and ``[sim]`` extras.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

VAL_START = 50_000
DEFAULT_ENTRIES = (
    "circle 1-10",
    "crowd 11-20",
    "open 1-10",
    "pillars 1-10",
    "corridor 1-10",
    "doorway 1-10",
)


def run_entry(model: Any, label: str, cases: int, seed: int) -> dict:
    """Outcome counts and mean nav time of ``model`` on ``cases`` validation cases of ``label``.

    ``model``: a planner name or path (loaded with ``Planner.load``), a loaded planner, or a
    policy (a callable ``obs -> velocity``, as ``cdplan.sim.run_episode`` drives;
    tools/route_probe.py)."""
    from cdplan.eval.suites import suite_entries
    from cdplan.runtime import Planner
    from cdplan.sim import CrowdNavEnv, as_policy, make_cases, run_episode

    (entry,) = [e for e in suite_entries("world") if e.label == label]
    start = VAL_START + 1000 * entry.block
    found = make_cases(entry.scenario, cases, entry.obstacles, "val", seed, start=start)
    env = CrowdNavEnv(scenario=entry.scenario, obstacles=entry.obstacles)
    policy = as_policy(Planner.load(model) if isinstance(model, str | Path) else model)
    counts = {"success": 0, "collision": 0, "timeout": 0}
    nav = []
    for i, case in enumerate(found):
        r = run_episode(env, policy, case, case_index=start + i)
        counts[r.outcome] += 1
        if r.outcome == "success":
            nav.append(r.time)
    env.close()
    return {
        "entry": label,
        "cases": cases,
        **{k: v / cases for k, v in counts.items()},
        "nav_time": float(np.mean(nav)) if nav else None,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--model", default="cd-lstm-rl", help="planner without a safety layer")
    ap.add_argument("--horizons", default="0,0.5,1,1.5,2", help="seconds, comma list (0: none)")
    ap.add_argument(
        "--q-tolerances",
        default="0",
        help="goal-progress tie-break tolerances, comma list (0: none; > 0 only with H > 0)",
    )
    ap.add_argument(
        "--q-tolerances-ticks",
        default="0",
        help="the same in ticks of delay, comma list (cdplan export --q-tolerance-ticks); every "
        "pair with --q-tolerances is a setting (the layer takes the larger tolerance)",
    )
    ap.add_argument("--cases", type=int, default=100, help="validation cases per family")
    ap.add_argument("--seed", type=int, default=0, help="case seed (split val)")
    ap.add_argument("--entries", default=",".join(DEFAULT_ENTRIES), help="world-suite labels")
    ap.add_argument("--jobs", type=int, default=1, help="worker processes")
    ap.add_argument("--json", default=None, help="write the rows here")
    args = ap.parse_args(argv)
    from cdplan.eval.suites import suite_entries
    from cdplan.runtime import Planner
    from exporters import add_safety

    horizons = [float(x) for x in args.horizons.split(",")]
    tolerances = [
        (float(t), float(k))
        for t in args.q_tolerances.split(",")
        for k in args.q_tolerances_ticks.split(",")
    ]
    labels = [s.strip() for s in args.entries.split(",")]
    known = [e.label for e in suite_entries("world")]
    bad = [x for x in labels if x not in known]
    if bad or args.cases < 1 or any(h < 0 for h in horizons) or any(min(t) < 0 for t in tolerances):
        msg = f"error: entries {bad} not in {known}, or cases < 1, or a horizon or tolerance < 0"
        print(msg, file=sys.stderr)
        return 2
    # (H, tolerance in q, in ticks) settings; a tolerance needs the layer, so H = 0 runs once
    settings = [(h, t, k) for h in horizons for t, k in tolerances if h > 0 or t == k == 0]
    source = str(Planner.load(args.model).source)
    with tempfile.TemporaryDirectory() as tmp:
        models = {}
        for h, t, k in settings:
            models[(h, t, k)] = source
            if h > 0:
                models[(h, t, k)] = str(Path(tmp) / f"h{h:g}-t{t:g}-k{k:g}.onnx")
                add_safety(
                    source, models[(h, t, k)], horizon_s=h, q_tolerance=t, q_tolerance_ticks=k
                )
        jobs = [(setting, label) for setting in settings for label in labels]
        t0 = time.perf_counter()
        if args.jobs <= 1:
            results = {
                job: run_entry(models[job[0]], job[1], args.cases, args.seed) for job in jobs
            }
        else:
            with ProcessPoolExecutor(max_workers=args.jobs) as pool:
                futures = {
                    job: pool.submit(run_entry, models[job[0]], job[1], args.cases, args.seed)
                    for job in jobs
                }
                results = {job: f.result() for job, f in futures.items()}
    rows = []
    for h, t, k in settings:
        fam = [results[((h, t, k), label)] for label in labels]
        rows.append(
            {
                "horizon_s": h,
                "q_tolerance": t,
                "q_tolerance_ticks": k,
                "mean_success": float(np.mean([r["success"] for r in fam])),
                "families": fam,
            }
        )
        mean = rows[-1]["mean_success"]
        setting = f"H={h:<4g} tol={t:<6g} ticks={k:<4g}"
        print(f"{setting} mean success {mean:.3f}  {cells(fam)}", flush=True)
    finish(args, labels, rows, t0, source=source)
    return 0


def cells(families: list[dict]) -> str:
    """One ``success/collision/timeout nav-time`` cell per family of a row."""
    return "  ".join(
        f"{r['success']:.2f}/{r['collision']:.2f}/{r['timeout']:.2f} "
        + (f"{r['nav_time']:.1f}s" if r.get("nav_time") is not None else "-")
        for r in families
    )


def finish(
    args: argparse.Namespace, labels: list[str], rows: list[dict], t0: float, **meta
) -> None:
    """Print the column legend and write ``rows`` with the run's settings to ``args.json``."""
    from cdplan.files import atomic_write

    print("columns (success/collision/timeout nav time):", ", ".join(labels))
    if args.json:
        out = {
            "model": args.model,
            **meta,
            "split": "val",
            "seed": args.seed,
            "case_start": f"{VAL_START} + 1000 x block",
            "cases": args.cases,
            "wall_time_s": time.perf_counter() - t0,
            "rows": rows,
        }
        atomic_write(args.json, json.dumps(out, indent=2) + "\n")


if __name__ == "__main__":
    sys.exit(main())
