"""Evaluation speed: ``cdplan eval``'s runner on a test set, one process versus ``--jobs``.

    python tools/bench_eval.py [MODEL] [--cases 500] [--jobs 2] [--repeats 1] [--json PATH]

MODEL (default ``cd-lstm-rl``) as for ``cdplan eval``. For each repeat the same 500 test cases
(1-10 obstacles, circle-crossing, test seed 0) run once with one process and once with
``--jobs`` worker processes (spawned per run, so start-up is included, as a user sees it).
Prints the median wall time of each, ms per decision and the speed-up ratio. The machine here
has 2 cores shared with other work: quote medians and the load.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time

from cdplan.eval.evaluate import evaluate
from cdplan.eval.testsets import TestSet
from cdplan.sim import resolve_model


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("model", nargs="?", default="cd-lstm-rl")
    p.add_argument("--cases", type=int, default=500)
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--repeats", type=int, default=1)
    p.add_argument("--json", default=None)
    args = p.parse_args()
    model = resolve_model(args.model)
    tset = TestSet(label="bench", obstacles=(1, 10), cases=args.cases, seed=0)
    walls: dict[int, list[float]] = {1: [], args.jobs: []}
    decisions = 0
    for _ in range(args.repeats):
        for jobs in walls:
            t0 = time.perf_counter()
            res = evaluate([model], [tset], jobs=jobs, progress=False, n_resamples=200)
            walls[jobs].append(time.perf_counter() - t0)
            decisions = res["models"][model.label]["decisions"]
    out = {
        "model": model.source,
        "cases": args.cases,
        "decisions": decisions,
        "load_avg_1min": os.getloadavg()[0],
        "wall_s_median": {str(j): statistics.median(w) for j, w in walls.items()},
        "ms_per_decision": {
            str(j): 1e3 * statistics.median(w) / max(decisions, 1) for j, w in walls.items()
        },
    }
    out["speedup"] = out["wall_s_median"]["1"] / out["wall_s_median"][str(args.jobs)]
    print(json.dumps(out, indent=2))
    if args.json:
        from cdplan.files import atomic_write_json

        atomic_write_json(args.json, out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
