"""The causal question, part (c): fit the learned one-step obstacle model
(:mod:`cdplan.train.predictor`) on ORCA crowds and report its error against constant velocity.

    python tools/obstacle_predictor.py [--scenario circle-crossing] [--obstacles 1-10]
        [--cases 2000] [--val-cases 300] [--steps 60] [--epochs 20] [--seed 0]
        [--torch-threads 1] --out results/causal/predictor.npz [--json OUT]

Training samples are the crowds of the scenario's ``train`` cases, the reported errors those of
its ``val`` cases (both seed ``--seed``; the ``test`` cases that ``cdplan eval`` plays stay
unseen). Errors are mean squared errors of the next velocity, (m/s)^2 per obstacle and tick,
overall and by tick band; tick 0 (obstacles at rest, about to start toward goals nobody sees)
is unpredictable for every model and dominates the overall number, so the bands say more.

Then put the model into a planner graph and compare (docs/reproduction.md):

    cdplan export RUN --predictor results/causal/predictor.npz -o RUN/model-learned.onnx
    cdplan eval cv=RUN/model.onnx learned=RUN/model-learned.onnx --obstacles 6-10
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

#: Tick bands of the error report: [start, stop) of the ticks of a case.
BANDS = ((0, 1), (1, 5), (5, 30), (30, None))


def _band(data: dict[str, np.ndarray], steps: int, lo: int, stop: int) -> dict[str, Any]:
    """The samples of ticks ``[lo, stop)`` of every crowd (``steps`` ticks each)."""
    tick = np.arange(data["mask"].shape[0]) % steps
    keep = (tick >= lo) & (tick < stop)
    return {k: v[keep] for k, v in data.items()}


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenario", default="circle-crossing")
    parser.add_argument("--obstacles", default="1-10", help="obstacle count or range (1-10)")
    parser.add_argument("--cases", type=int, default=2000, help="training crowds (2000)")
    parser.add_argument("--val-cases", type=int, default=300, help="validation crowds (300)")
    parser.add_argument("--steps", type=int, default=60, help="ticks per crowd (60 = 15 s)")
    parser.add_argument("--epochs", type=int, default=20)
    parser.add_argument("--seed", type=int, default=0, help="case seed and fitting seed (0)")
    parser.add_argument("--torch-threads", type=int, default=1)
    parser.add_argument("--out", required=True, help="the .npz to write")
    parser.add_argument("--json", help="also write the errors to this JSON file")
    args = parser.parse_args(argv)

    import torch

    from cdplan.files import atomic_write_json
    from cdplan.sim import make_cases
    from cdplan.sim.cases import parse_obstacle_count
    from cdplan.train.predictor import (
        crowd_transitions,
        fit_predictor,
        prediction_errors,
        save_predictor,
    )

    torch.set_num_threads(args.torch_threads)
    obstacles = parse_obstacle_count(args.obstacles)
    rows = obstacles[1] if isinstance(obstacles, tuple) else int(obstacles)
    t0 = time.perf_counter()
    train_cases = make_cases(args.scenario, args.cases, obstacles, "train", args.seed)
    val_cases = make_cases(args.scenario, args.val_cases, obstacles, "val", args.seed)
    train = crowd_transitions(train_cases, steps=args.steps, rows=rows)
    val = crowd_transitions(val_cases, steps=args.steps, rows=rows)
    print(f"samples: {len(train['mask'])} train, {len(val['mask'])} val", flush=True)
    model = fit_predictor(train, epochs=args.epochs, seed=args.seed, log=print)
    save_predictor(model, args.out)
    errors = {"all": prediction_errors(model, val)}
    for lo, hi in BANDS:
        stop = args.steps if hi is None else min(hi, args.steps)
        if lo >= stop:
            continue  # a band past the crowds' last tick
        band = _band(val, args.steps, lo, stop)
        errors[f"ticks {lo}-{stop - 1}"] = prediction_errors(model, band)
    print("| val ticks | constant velocity | linear | learned | learned / cv |")
    print("|---|---:|---:|---:|---:|")
    for name, e in errors.items():
        cv = e["constant_velocity"]
        ratio = f"{e['learned'] / cv:.3f}" if cv > 0 else "-"
        print(f"| {name} | {cv:.5f} | {e['linear']:.5f} | {e['learned']:.5f} | {ratio} |")
    secs = time.perf_counter() - t0
    print(f"wrote {args.out} ({secs:.0f} s)")
    if args.json:
        atomic_write_json(
            args.json,
            {
                "settings": vars(args),
                "config": model.config(),
                "samples": {"train": len(train["mask"]), "val": len(val["mask"])},
                "mse": errors,
                "seconds": secs,
            },
            sort_keys=True,
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
