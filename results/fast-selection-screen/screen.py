"""Snapshot selection, screened on training seeds 3-5 (session 22; docs/training.md,
"Picking a late snapshot: screened, not kept").

Each 3500-episode ``fast`` run of the N_e screen (``results/fast-n3500-screen``) has three
snapshots of one run: episode 2500 (the source run), 3000 and 3500 (its extensions). Each plays
500 *selection* cases, split 'train' case indices 1 000 000 .. 1 000 499 of the run's seed (never
played in training, which uses indices below 4500), and the run's first 500 validation cases.
A selection rule would deliver the snapshot with the best selection success; this measures
what that would give on validation, against the last snapshot.

    python results/fast-selection-screen/screen.py RUNS_DIR   # e.g. runs/screen-n
"""

import importlib.util
import sys
from pathlib import Path

import torch

from cdplan.files import atomic_write_json

SELECTION_START = 1_000_000
CASES = 500
_TOOL = Path(__file__).resolve().parents[2] / "tools" / "val_compare.py"


def _val_compare():
    spec = importlib.util.spec_from_file_location("val_compare", _TOOL)
    tool = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tool)
    return tool


def success(run: Path, split: str, start: int) -> float:
    """Success rate of ``run``'s model.pt on cases ``start .. start + CASES - 1`` of ``split``
    (``tools/val_compare.py``'s greedy episodes)."""
    out = _val_compare().outcomes(run, run / "model.pt", CASES, 2, split=split, start=start)
    return sum(o == "success" for o in out) / CASES


def main() -> None:
    """Both rates of every snapshot of the runs under ``sys.argv[1]``, into rates.json."""
    root = Path(sys.argv[1])
    torch.set_num_threads(2)
    rows = {}
    for state in ("causal", "noncausal"):
        for seed in (3, 4, 5):
            for episodes, suffix in ((2500, ""), (3000, "-3000"), (3500, "-3500")):
                run = root / f"{state}-s{seed}{suffix}"
                rows[f"{state}-s{seed}-{episodes}"] = {
                    "selection": success(run, "train", SELECTION_START),
                    "val": success(run, "val", 0),
                }
                print(f"{state}-s{seed}-{episodes}", rows[f"{state}-s{seed}-{episodes}"])
    atomic_write_json(Path(__file__).with_name("rates.json"), rows, sort_keys=True)


if __name__ == "__main__":
    main()
