"""Collect Table 1's headline for the ``long``-preset runs into ``results/long_table1/``.

Reads ``runs/ext4000-lstm-rl-{noncausal,causal}-s{0,1,2}/eval1500.json`` (written by
``cdplan eval RUN --cases 1500 --json RUN/eval1500.json``), writes ``summary.json`` (per-run
metrics with 95 % bootstrap intervals, means over seeds, per-seed paired causal-minus-non-causal
differences with a percentile bootstrap over cases) and ``episodes.csv.gz``.

    python tools/long_table1.py [--runs runs] [--out results/long_table1]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from cdplan.eval.io import write_csv_atomic
from cdplan.eval.stats import paired_difference
from cdplan.files import atomic_write_json

STATES = ("noncausal", "causal")
SEEDS = (0, 1, 2)
COLUMNS = ("state", "training_seed", "case_index", "n_obstacles", "outcome", "time")


def _model(path: Path) -> dict:
    return next(iter(json.loads(path.read_text())["models"].values()))


def paired(c: dict, n: dict, outcome: str) -> list:
    """Causal minus non-causal rate of ``outcome`` over the shared cases, with its 95 % CI."""
    idx = sorted(set(c) & set(n))
    d = paired_difference([n[i] == outcome for i in idx], [c[i] == outcome for i in idx])
    return [round(d["difference"], 3), [round(x, 3) for x in d["ci95"]]]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", default="runs", help="directory holding the ext4000-* runs")
    ap.add_argument("--out", default="results/long_table1", help="output directory")
    args = ap.parse_args()
    out = {
        "protocol": "Table 1 headline, 1500 test cases (split test, seed 0), circle-crossing 1-10",
        "planners": "lstm-rl, preset long, runs/ext4000-lstm-rl-{state}-s{seed}",
        "paper": {"noncausal": 0.904, "causal": 0.948},
        "runs": {},
        "paired_causal_minus_noncausal": {},
    }
    rows = []
    outcomes = {}
    for s in SEEDS:
        for st in STATES:
            m = _model(Path(args.runs) / f"ext4000-lstm-rl-{st}-s{s}" / "eval1500.json")
            keys = ("cases", "success_rate", "collision_rate", "timeout_rate", "nav_time", "ci95")
            out["runs"][f"{st}-s{s}"] = {k: m[k] for k in keys} | {"sha256": m["model"]["sha256"]}
            outcomes[st, s] = {e["case_index"]: e["outcome"] for e in m["episodes"]}
            rows += [[st, s, *(e[k] for k in COLUMNS[2:])] for e in m["episodes"]]
        out["paired_causal_minus_noncausal"][f"s{s}"] = {
            o: paired(outcomes["causal", s], outcomes["noncausal", s], o)
            for o in ("success", "collision", "timeout")
        }
    for st in STATES:
        rates = [out["runs"][f"{st}-s{s}"]["success_rate"] for s in SEEDS]
        out[f"mean_success_{st}"] = round(float(np.mean(rates)), 4)
    atomic_write_json(Path(args.out) / "summary.json", out, indent=1)
    write_csv_atomic(Path(args.out) / "episodes.csv.gz", COLUMNS, rows)
    print(json.dumps({k: v for k, v in out.items() if k.startswith(("mean", "paired"))}))


if __name__ == "__main__":
    main()
