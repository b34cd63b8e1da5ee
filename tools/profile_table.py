"""Summarise ``py-spy record -f raw`` stacks of a training run into the profile table of
docs/training.md ("Profile of a fast run").

Each raw line is ``frame;frame;...;frame COUNT`` (outermost first). A sample counts towards a
row when any of its frames' function names is the row's function; rows nest as the trainer's
calls do, so percentages of nested rows are parts of their parent's.

    py-spy record -p PID -d 60 -r 50 -f raw -o runs/profile-fast-causal-rl.txt
    python tools/profile_table.py runs/profile-fast-noncausal-rl.txt runs/profile-fast-causal-rl.txt
"""

from __future__ import annotations

import argparse
import re
from pathlib import Path

#: (label, marks): a sample counts when any mark matches its stack. A mark is terms joined by
#: ``&`` (all must hold); a term ``func`` or ``func@part-of-its-file`` matches a frame of that
#: function (py-spy writes ``Class.method``; the method name is enough), ``!term`` its absence.
ROWS = (
    ("SGD steps (`sgd_step`)", ("sgd_step",)),
    ("- backward (`loss.backward`)", ("backward",)),
    ("- forward of V (`evaluate`)", ("evaluate&sgd_step",)),
    ("- optimizer step (Adam)", ("step@torch/optim",)),
    ("RL episodes in lockstep (`run_group`, not in validation)", ("run_group&!validate",)),
    ("- batched decision forward (`_decide`)", ("_decide&!validate",)),
    ("- simulator step + ORCA obstacles (`CrowdNavEnv.step`)", ("step@cdplan/sim&!validate",)),
    ("target refresh (`refresh_targets`)", ("refresh_targets", "refresh_all_targets")),
    ("replay: store episodes (`push_episode`)", ("push_episode",)),
    ("replay sampling (`sample`)", ("sample@cdplan/train",)),
    ("validation episodes (`validate`)", ("validate",)),
    ("checkpoint writes (`checkpoint`)", ("checkpoint@cdplan/train",)),
)
_FRAME = re.compile(r"^(?P<func>[^ (]+) \((?P<file>[^:)]+)")


def _term(frames: list[re.Match[str]], term: str) -> bool:
    func, _, file_part = term.partition("@")
    return any(
        (m["func"] == func or m["func"].endswith("." + func)) and file_part in m["file"]
        for m in frames
    )


def _marks(frames: list[re.Match[str]], mark: str) -> bool:
    return all(
        not _term(frames, t[1:]) if t.startswith("!") else _term(frames, t) for t in mark.split("&")
    )


def shares(path: Path) -> tuple[dict[str, float], int]:
    """Per row label, the fraction of samples whose stack holds one of its functions."""
    counts = dict.fromkeys((label for label, _ in ROWS), 0)
    total = 0
    for line in path.read_text().splitlines():
        stack, _, n = line.rpartition(" ")
        if not stack or not n.isdigit():
            continue
        total += int(n)
        frames = [m for m in map(_FRAME.match, stack.split(";")) if m]
        for label, marks in ROWS:
            if any(_marks(frames, mark) for mark in marks):
                counts[label] += int(n)
    return {k: v / max(1, total) for k, v in counts.items()}, total


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("profiles", nargs="+", type=Path, help="py-spy raw files, one per column")
    args = ap.parse_args(argv)
    cols = [shares(p) for p in args.profiles]
    print("| | " + " | ".join(p.stem for p in args.profiles) + " |")
    print("|---|" + "---|" * len(cols))
    for label, _ in ROWS:
        print(f"| {label} | " + " | ".join(f"{c[0][label] * 100:.1f} %" for c in cols) + " |")
    print("| samples | " + " | ".join(str(c[1]) for c in cols) + " |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
