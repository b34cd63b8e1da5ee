"""Train a planner, export it to ONNX, and drive simulator episodes with the exported graph.

End to end in well under a minute on a laptop core::

    python examples/02_train_and_export.py [OUT_DIR]

1. ``cdplan.train.train`` runs a small variant of the ``smoke`` preset (100 ORCA
   demonstrations, 16 RL episodes, 1-3 obstacles; use ``preset("fast")`` or plain
   ``cdplan train`` for a real planner, under 10 minutes on two cores);
2. ``exporters.export_onnx`` traces the trained decision module into one ONNX graph;
3. ``cdplan.Planner`` (numpy + onnxruntime only) loads that graph and drives 20 test episodes
   of the simulator; the metrics are printed.

Equivalent command lines: ``cdplan train --preset smoke --out runs/example`` then
``cdplan export runs/example ...`` (see ``cdplan export --help``).
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path


def main(out_dir: str | None = None) -> int:
    """Train, export and test into ``out_dir`` (None: a temporary folder); exit code."""
    from cdplan import Planner
    from cdplan.sim import PlannerPolicy, make_cases, run_episodes, summarize
    from cdplan.train import load_decision_module, preset, train
    from exporters import export_onnx

    out = Path(out_dir or tempfile.mkdtemp(prefix="cdplan-example-"))
    run_dir = out / "run"
    # The smoke preset's pipeline, with enough demonstrations for a planner that already works.
    cfg = preset(
        "smoke",
        state="causal",
        backbone="lstm-rl",
        seed=0,
        il_episodes=100,
        il_epochs=10,
        time_limit=25.0,
        val_cases=16,
        final_val_cases=16,
    )
    summary = train(cfg, run_dir, resume=(run_dir / "checkpoint.pt").exists(), progress=True)
    print(f"trained in {summary['wall_time_s']:.1f} s; validation {summary['validation']}")

    module = load_decision_module(run_dir)  # model.pt: tensors + plain config
    onnx_path = out / "planner.onnx"
    export_onnx(module, onnx_path, metadata={"checkpoint": str(run_dir / "model.pt")})
    print(f"exported {onnx_path} ({onnx_path.stat().st_size} bytes)")

    planner = Planner.load(str(onnx_path))
    cases = make_cases("circle-crossing", 20, (1, 3), split="test", seed=0)
    records = run_episodes(
        PlannerPolicy(planner), cases, env_kwargs={"time_limit": cfg.time_limit}, progress=False
    )
    print("exported planner on 20 test cases:", summarize(records))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1] if len(sys.argv) > 1 else None))
