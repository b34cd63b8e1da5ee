"""The fast preset's acceptance table (docs/training.md, "The fast preset").

Reads the cells of ``examples/sweeps/fast.toml`` (``runs/sweeps/fast/runs/*/``: ``summary.json``
from training, ``result.json`` from the sweep's evaluation on Table 1's 1500 test cases) and
prints one markdown row per run: wall time (total and imitation), final validation success on
500 cases with collision / timeout, and test success with its 95 % bootstrap interval. Writes
the same rows to ``--out`` (JSON) for the record.

    python tools/fast_table.py [--runs runs/sweeps/fast/runs] [--out results/fast/acceptance.json]
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def phases(run: Path) -> dict[str, float]:
    """Where a run's wall time went (s), from ``log.csv``'s wall-time stamps: each row's time
    since the previous row goes to its phase (imitation epochs incl. the demonstrations,
    validations, RL groups; a group in which the target net was updated also holds the
    refresh of every cached target, estimated as its median excess over plain groups);
    ``first_validation_done``: the wall time at the first validation's end (demonstrations,
    imitation and that validation)."""
    import statistics

    with open(run / "log.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    out = {"imitation": 0.0, "validation": 0.0, "rl_groups": 0.0}
    plain: list[float] = []
    updated: list[float] = []
    prev_wall, prev_updates = 0.0, "0"
    out["first_validation_done"] = next(float(r["wall_time"]) for r in rows if r["phase"] == "val")
    for r in rows:
        dt = float(r["wall_time"]) - prev_wall
        prev_wall = float(r["wall_time"])
        if r["phase"] == "il":
            out["imitation"] += dt
        elif r["phase"] == "val":
            out["validation"] += dt
        else:
            out["rl_groups"] += dt
            (updated if r["target_updates"] != prev_updates else plain).append(dt)
            prev_updates = r["target_updates"]
    excess = statistics.median(updated) - statistics.median(plain) if updated and plain else 0.0
    out["target_refresh"] = max(0.0, excess) * len(updated)
    out["rl_groups"] -= out["target_refresh"]
    out["total_logged"] = prev_wall
    return {k: round(v, 1) for k, v in out.items()}


def row(run: Path) -> dict:
    s = json.loads((run / "summary.json").read_text())
    r = json.loads((run / "result.json").read_text())
    m, ci = r["metrics"], r["ci95"]
    out = {
        "run": run.name,
        "state": s["config"]["state"],
        "seed": s["config"]["seed"],
        "torch_threads": s["config"]["torch_threads"],
        "wall_time_s": round(s["wall_time_s"], 1),
        "val_cases": s["validation"]["cases"],
        "val_success": s["validation"]["success_rate"],
        "val_collision": s["validation"]["collision_rate"],
        "val_timeout": s["validation"]["timeout_rate"],
        "test_cases": m["cases"],
        "test_success": m["success_rate"],
        "test_success_ci95": ci["success_rate"],
        "test_collision": m["collision_rate"],
        "test_timeout": m["timeout_rate"],
        "test_nav_time": m["nav_time"],
        "phases_s": phases(run),
    }
    out["imitation_s"] = out["phases_s"]["first_validation_done"]
    return out


def main(argv: list[str] | None = None) -> int:
    sys.path.insert(0, str(ROOT))
    from cdplan.files import atomic_write_json

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=Path, default=ROOT / "runs" / "sweeps" / "fast" / "runs")
    ap.add_argument("--out", type=Path, default=ROOT / "results" / "fast" / "acceptance.json")
    args = ap.parse_args(argv)
    runs = sorted(p for p in args.runs.iterdir() if (p / "result.json").is_file())
    rows = sorted((row(p) for p in runs), key=lambda r: (r["state"] != "noncausal", r["seed"]))
    print(
        "| state | seed | wall time | imitation + first validation | final val success (500) "
        "| collision / timeout | Table 1 test success (1500) [95 % CI] | nav time |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        lo, hi = r["test_success_ci95"]
        print(
            f"| {r['state']} | {r['seed']} | {r['wall_time_s']:.0f} s "
            f"({r['wall_time_s'] / 60:.1f} min) | {r['imitation_s']:.0f} s | "
            f"**{r['val_success']:.3f}** | {r['val_collision']:.3f} / {r['val_timeout']:.3f} | "
            f"**{r['test_success']:.3f}** [{lo:.3f}, {hi:.3f}] | {r['test_nav_time']:.2f} s |"
        )
    print(
        "\n| state | seed | imitation | RL groups (SGD + episodes) | target refreshes | "
        "validations |"
    )
    print("|---|---|---|---|---|---|")
    for r in rows:
        p, w = r["phases_s"], r["phases_s"]["total_logged"]
        cells = [
            f"{p[k]:.0f} s ({100 * p[k] / w:.0f} %)"
            for k in ("imitation", "rl_groups", "target_refresh", "validation")
        ]
        print(f"| {r['state']} | {r['seed']} | " + " | ".join(cells) + " |")
    atomic_write_json(args.out, {"protocol": "examples/sweeps/fast.toml", "runs": rows}, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
