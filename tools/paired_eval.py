"""Paired comparison of two planner families in `cdplan eval --json` results, per test set and
over seeds (the causal question, part (c): docs/reproduction.md).

    python tools/paired_eval.py EVAL.json [EVAL.json ...] --base cv --other learned
        [--markdown OUT] [--json OUT]

Each file holds models labelled ``BASE-sK`` and ``OTHER-sK`` (K: a training seed) that played the
same cases. Per file and seed: success and collision rates of both and the paired change
OTHER - BASE per case with a 95 % bootstrap interval over cases
(:func:`cdplan.eval.stats.paired_difference`); then the change over all (seed, case) pairs.
"""

from __future__ import annotations

import argparse
import json
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from cdplan.eval.stats import paired_cells, paired_difference

OUTCOMES = ("success", "collision")


def _flags(episodes: list[dict[str, Any]], outcome: str) -> list[bool]:
    return [e["outcome"] == outcome for e in sorted(episodes, key=lambda e: e["case_index"])]


def _set_label(doc: dict[str, Any], path: str) -> str:
    """``6-10 obstacles`` / ``1-10 obstacles, attack 20%/0.5 m`` from the file's one test set."""
    sets = doc.get("settings", {}).get("sets") or []
    if len(sets) != 1:
        return Path(path).stem
    s = sets[0]
    label = f"{s['label']} obstacles"
    if s.get("attack"):
        a = s["attack"]
        label += f", attack {100 * a['p_d']:g}%/{a['delta']:g} m"
    return label


def compare(path: str, base: str, other: str) -> dict[str, Any]:
    """One eval file: ``{"file", "set", "seeds": {K: row}, "pooled": row}``."""
    doc = json.loads(Path(path).read_text())
    models = doc["models"]
    seeds = sorted(
        int(m.group(1)) for k in models if (m := re.fullmatch(rf"{re.escape(base)}-s(\d+)", k))
    )
    if not seeds:
        raise ValueError(f"{path}: no models labelled {base}-sK")
    out: dict[str, Any] = {"file": path, "set": _set_label(doc, path), "seeds": {}}
    pooled: dict[str, list[list[bool]]] = {o: [[], []] for o in OUTCOMES}
    for k in seeds:
        a, b = models[f"{base}-s{k}"], models[f"{other}-s{k}"]
        row: dict[str, Any] = {}
        for o in OUTCOMES:
            fa, fb = _flags(a["episodes"], o), _flags(b["episodes"], o)
            row[o] = {
                base: float(np.mean(fa)),
                other: float(np.mean(fb)),
                "change": paired_difference(fa, fb),
            }
            pooled[o][0] += fa
            pooled[o][1] += fb
        out["seeds"][k] = row
    out["pooled"] = {
        o: {
            base: float(np.mean(pooled[o][0])),
            other: float(np.mean(pooled[o][1])),
            "change": paired_difference(*pooled[o]),
        }
        for o in OUTCOMES
    }
    return out


def _cell(d: dict[str, Any], base: str, other: str) -> str:
    return paired_cells(d[base], d[other], d["change"])


def table(results: Sequence[dict[str, Any]], base: str, other: str) -> str:
    """Markdown: a row per set and seed, then the pooled row of each set in bold."""
    lines = [
        f"| test set | seed | success {base} | success {other} | change | collision {base} "
        f"| collision {other} | change |",
        "|---|---|---:|---:|---|---:|---:|---|",
    ]
    for r in results:
        for k, row in r["seeds"].items():
            lines.append(
                f"| {r['set']} | {k} | {_cell(row['success'], base, other)} "
                f"| {_cell(row['collision'], base, other)} |"
            )
        p = r["pooled"]
        lines.append(
            f"| **{r['set']}** | **all** | {_cell(p['success'], base, other)} "
            f"| {_cell(p['collision'], base, other)} |"
        )
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("files", nargs="+", help="cdplan eval --json results")
    parser.add_argument("--base", required=True, help="label prefix of the reference models")
    parser.add_argument("--other", required=True, help="label prefix of the compared models")
    parser.add_argument("--markdown", help="also write the table to this file")
    parser.add_argument("--json", help="also write the comparison to this JSON file")
    args = parser.parse_args(argv)
    results = [compare(f, args.base, args.other) for f in args.files]
    md = table(results, args.base, args.other)
    print(md)
    from cdplan.files import write_report

    write_report(markdown=args.markdown, text=md, json_path=args.json, doc={"results": results})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
