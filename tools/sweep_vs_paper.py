"""A sweep's results side by side with the paper's table, plus seed-paired state differences
(docs/reproduction.md, Tables 6-8).

    python tools/sweep_vs_paper.py SPEC.toml [SPEC.toml ...] --paper table6
        [--base-state noncausal | --base-preset PRESET] [--out DIR ...] [--markdown OUT]
        [--json OUT]

Reads the finished cells' ``result.json`` of each spec (run from the folder the specs' relative
``out`` paths start in; unfinished cells are listed as missing seeds). ``--out`` reads a spec's
cells from another sweep folder instead, one per spec: e.g. ``results/sweeps/table6``, where
the finished cells' ``runs/<cell id>/result.json`` are committed. Two markdown tables:

* one row per (scenario, backbone, state, preset): mean success over the finished seeds with
  the 95 % t-interval over seeds (:func:`cdplan.eval.stats.seed_interval`), the per-seed
  success, the mean collision / timeout / nav time / reward, and the paper's row
  (:mod:`cdplan.eval.paper`) where it has one;
* for every row whose state is not ``--base-state``, its difference to the row with the base
  state and otherwise equal axes, paired by training seed (seeds both have), with the
  t-interval over those seeds; and, where the cells' ``result.json`` hold per-case
  ``outcomes``, the difference paired per test case over all (seed, case) pairs with a 95 %
  bootstrap interval over cases (:func:`cdplan.eval.stats.paired_difference`): the
  case-to-case noise removed, the seed-to-seed spread not included. With ``--base-preset``
  the differences are to the row with that preset and otherwise equal axes instead.

``--paper``: ``table6`` matches (backbone, state, scenario); ``table7`` matches LSTM-RL rows
by state; ``table8`` matches ``fast`` causal LSTM-RL (CD) and the non-causal ``orea`` and
``icarl`` presets; ``none`` leaves the column out.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from cdplan.eval import paper
from cdplan.eval.stats import METRICS, paired_difference, seed_interval
from cdplan.sweep import load_spec
from cdplan.sweep.cell import OUTCOME_LETTERS
from cdplan.sweep.runner import check_done

_NAMES = {"lstm-rl": "LSTM-RL", "crit-lstm": "Crit-LSTM", "sarl": "SARL"}
Key = tuple[str, str, str, str]  # scenario, backbone, state, preset


def _table6(key: Key) -> dict[str, float] | None:
    scenario, backbone, state, _ = key
    return paper.TABLE6.get((backbone, state, scenario))


def _table7(key: Key) -> dict[str, float] | None:
    _, backbone, state, _ = key
    return paper.TABLE7.get(state) if backbone == "lstm-rl" else None


def _table8(key: Key) -> dict[str, float] | None:
    _, backbone, state, preset = key
    if backbone != "lstm-rl":
        return None
    if preset == "fast" and state == "causal":
        return paper.TABLE8["cd"]
    return paper.TABLE8.get(preset) if state == "noncausal" else None


PAPER: dict[str, Callable[[Key], dict[str, float] | None]] = {
    "table6": _table6,
    "table7": _table7,
    "table8": _table8,
    "none": lambda key: None,
}


def method_name(backbone: str, state: str, preset: str) -> str:
    """``CD-SARL`` (causal), ``SARL`` (non-causal), ``LSTM-RL v6``; a non-``fast`` preset is
    appended: ``LSTM-RL (orea)``."""
    name = _NAMES.get(backbone, backbone)
    if state == "causal":
        name = f"CD-{name}"
    elif state != "noncausal":
        name = f"{name} {state}"
    return name if preset == "fast" else f"{name} ({preset})"


def gather(
    spec_paths: Sequence[str], outs: Sequence[str] | None = None
) -> dict[Key, dict[int, dict[str, Any]]]:
    """(scenario, backbone, state, preset) -> seed -> the cell's metrics, over all specs (a
    cell in two specs: the later one's); ``outs``: each spec's sweep folder instead of its own."""
    if outs and len(outs) != len(spec_paths):
        raise ValueError(
            f"--out: expected one folder per spec ({len(spec_paths)}), got {len(outs)}"
        )
    out: dict[Key, dict[int, dict[str, Any]]] = {}
    for i, path in enumerate(spec_paths):
        spec = load_spec(path)
        if outs:
            spec = spec.replace(out=Path(outs[i]))
        results = check_done(spec)
        for cell in spec.cells:
            key = (cell.scenario, cell.backbone, cell.state, cell.preset)
            seeds = out.setdefault(key, {})
            res = results.get(cell.id)
            if res is None:
                continue
            seeds[cell.seed] = {m: res["metrics"].get(m) for m in METRICS}
            seeds[cell.seed]["cases"] = res["metrics"]["cases"]
            seeds[cell.seed]["outcomes"] = res.get("outcomes")
    return out


def value_text(x: Any, spec: str = ".3f") -> str:
    """``x`` formatted with ``spec``; ``"-"`` for ``None`` (no value)."""
    return "-" if x is None else format(x, spec)


def _mean(values: Sequence[Any]) -> float | None:
    x = [float(v) for v in values if v is not None]
    return None if not x else sum(x) / len(x)


def _interval(values: Sequence[float | None]) -> list[float] | None:
    ci = seed_interval(values)
    return None if ci is None else [ci[0], ci[1]]


def _case_pairs(
    base: Sequence[dict[str, str] | None], other: Sequence[dict[str, str] | None]
) -> tuple[list[bool], list[bool]] | None:
    """Per-case success of two cells' runs over the seeds both have, aligned case by case
    (``result.json``'s ``outcomes``); None where a cell has no outcomes or the sets differ."""
    success = OUTCOME_LETTERS["success"]
    a: list[bool] = []
    b: list[bool] = []
    for x, y in zip(base, other, strict=True):
        if not x or not y or {k: len(v) for k, v in x.items()} != {k: len(v) for k, v in y.items()}:
            return None
        for label in sorted(x):
            a += [c == success for c in x[label]]
            b += [c == success for c in y[label]]
    return (a, b) if a else None


def summarize(
    cells: dict[Key, dict[int, dict[str, Any]]],
    *,
    paper_table: str,
    base_state: str,
    base_preset: str | None = None,
) -> dict[str, Any]:
    """The rows and the seed-paired differences (see the module docstring), JSON-ready;
    against the ``base_preset`` row of the same state when given, else the ``base_state``
    row of the same preset."""
    lookup = PAPER[paper_table]
    # scenario-major, as the paper's tables; grid order within a scenario (a stable sort)
    scenarios = list(dict.fromkeys(key[0] for key in cells))
    ordered = sorted(cells.items(), key=lambda kv: scenarios.index(kv[0][0]))
    rows = []
    for key, seeds in ordered:
        scenario, backbone, state, preset = key
        done = sorted(seeds)
        rows.append(
            {
                "scenario": scenario,
                "backbone": backbone,
                "state": state,
                "preset": preset,
                "method": method_name(backbone, state, preset),
                "seeds": done,
                "cases": sorted({seeds[s]["cases"] for s in done}),
                "per_seed": {m: [seeds[s][m] for s in done] for m in METRICS},
                "mean": {m: _mean([seeds[s][m] for s in done]) for m in METRICS},
                "success_ci95": _interval([seeds[s]["success_rate"] for s in done]),
                "paper": lookup(key),
            }
        )
    diffs = []
    for key, seeds in ordered:
        scenario, backbone, state, preset = key
        if base_preset is None:
            base_key = (scenario, backbone, base_state, preset)
        else:
            base_key = (scenario, backbone, state, base_preset)
        base = cells.get(base_key)
        if base_key == key or base is None:
            continue
        common = sorted(set(seeds) & set(base))
        if not common:
            continue
        per_seed = [seeds[s]["success_rate"] - base[s]["success_rate"] for s in common]
        pairs = _case_pairs(
            [base[s].get("outcomes") for s in common], [seeds[s].get("outcomes") for s in common]
        )
        diffs.append(
            {
                "scenario": scenario,
                "method": method_name(backbone, state, preset),
                "base": method_name(*base_key[1:]),
                "seeds": common,
                "per_seed": per_seed,
                "mean": _mean(per_seed),
                "ci95": _interval(per_seed),
                "cases": None if pairs is None else paired_difference(*pairs),
            }
        )
    return {
        "paper": paper_table,
        "base_state": base_state,
        **({"base_preset": base_preset} if base_preset is not None else {}),
        "rows": rows,
        "differences": diffs,
    }


def _signed(x: float | None) -> str:
    return "-" if x is None else f"{x:+.3f}"


def _paper_cell(row: dict[str, float] | None) -> str:
    if row is None:
        return ""
    return " / ".join(value_text(row[m], ".3f") for m in METRICS)


def _difference_row(d: dict[str, Any]) -> str:
    ci = "" if d["ci95"] is None else f" [{d['ci95'][0]:+.3f}, {d['ci95'][1]:+.3f}]"
    seeds = ",".join(str(s) for s in d["seeds"])
    per_seed = " / ".join(_signed(v) for v in d["per_seed"])
    cases = d["cases"]
    if cases is None:
        by_case = "-"
    else:
        lo, hi = cases["ci95"] or (None, None)
        by_case = (
            f"{_signed(cases['difference'])} [{_signed(lo)}, {_signed(hi)}] (n = {cases['n']})"
        )
    return (
        f"| {d['scenario']} | {d['method']} - {d['base']} | {seeds} | {per_seed} "
        f"| {_signed(d['mean'])}{ci} | {by_case} |"
    )


def markdown(summary: dict[str, Any]) -> str:
    """The two tables of ``summary`` (:func:`summarize`)."""
    with_paper = summary["paper"] != "none"
    head = ["scenario", "method", "seeds", "success (mean [95% t-CI])", "per seed", "collision"]
    head += ["timeout", "nav time (s)", "reward"]
    if with_paper:
        head.append("paper success / coll / timeout / nav / reward")
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in summary["rows"]:
        if not r["seeds"]:
            cells = [r["scenario"], r["method"], "-", "not run yet", "", "", "", "", ""]
        else:
            mean, ci = r["mean"], r["success_ci95"]
            success = value_text(mean["success_rate"])
            success += " (one seed)" if ci is None else f" [{ci[0]:.3f}, {ci[1]:.3f}]"
            cells = [
                r["scenario"],
                r["method"],
                ",".join(str(s) for s in r["seeds"]),
                success,
                " / ".join(value_text(v) for v in r["per_seed"]["success_rate"]),
                value_text(mean["collision_rate"]),
                value_text(mean["timeout_rate"]),
                value_text(mean["nav_time"], ".2f"),
                value_text(mean["reward"]),
            ]
        if with_paper:
            cells.append(_paper_cell(r["paper"]))
        lines.append("| " + " | ".join(cells) + " |")
    if summary["differences"]:
        lines += [
            "",
            "| scenario | difference in success | seeds | per seed (paired by training seed) "
            "| mean [95% t-CI over seeds] | paired per case [95% bootstrap] |",
            "|---|---|---|---|---|---|",
        ]
        lines += [_difference_row(d) for d in summary["differences"]]
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("specs", nargs="+", help="sweep specs (TOML) whose results to gather")
    parser.add_argument(
        "--paper", choices=sorted(PAPER), default="none", help="the paper's table to set beside"
    )
    parser.add_argument(
        "--base-state",
        default="noncausal",
        help="state the differences are taken against (Table 7's non-causal cells are 'v4')",
    )
    parser.add_argument(
        "--base-preset",
        default=None,
        help="take the differences against this preset's row of the same state instead "
        "(e.g. the constant-velocity cells of a look-ahead comparison)",
    )
    parser.add_argument(
        "--out",
        action="append",
        help="read a spec's cells from this sweep folder (once per spec, in order)",
    )
    parser.add_argument("--markdown", help="also write the tables to this file")
    parser.add_argument("--json", help="also write the summary to this JSON file")
    args = parser.parse_args(argv)
    summary = summarize(
        gather(args.specs, args.out),
        paper_table=args.paper,
        base_state=args.base_state,
        base_preset=args.base_preset,
    )
    md = markdown(summary)
    print(md)
    from cdplan.files import write_report

    write_report(markdown=args.markdown, text=md, json_path=args.json, doc=summary)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
