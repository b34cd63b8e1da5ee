"""The sweep's table: one row per (backbone, state, scenario, preset) over seeds, plus seed rows.

A group row holds, per metric, the mean over the finished seeds and the 95% t-interval of the
per-seed values (:func:`cdplan.eval.stats.seed_interval`; none with fewer than two seeds); a
seed row holds the cell's value and its 95% percentile bootstrap interval over test cases (from
``result.json``). Rows follow the spec's grid order (backbone, state, scenario, preset, then
seed). The table holds no paths, wall times or file hashes, so equal results give byte-identical
``table.md``, ``table.csv`` and ``table.json`` (a killed and restarted sweep gives the same
files as an unbroken one).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from .._text import value_text
from ._files import write_json, write_text
from .spec import Cell, SweepSpec

TABLE_NAMES = {"markdown": "table.md", "csv": "table.csv", "json": "table.json"}
_KEY_COLUMNS = ("kind", "backbone", "state", "scenario", "preset", "seeds", "cases")
#: Markdown number format per metric.
_FORMATS = {"nav_time": ".2f"}


def _mean(values: Sequence[float | None]) -> float | None:
    x = [float(v) for v in values if v is not None]
    return None if not x else sum(x) / len(x)


def _order(spec: SweepSpec, cell: Cell) -> tuple[int, ...]:
    g = spec.grid
    return tuple(
        g[axis].index(getattr(cell, axis))
        for axis in ("backbone", "state", "scenario", "preset", "seed")
    )


def build_table(spec: SweepSpec, results: Mapping[str, Mapping[str, Any]]) -> dict[str, Any]:
    """The table of ``results`` (cell id -> result.json content) over ``spec``'s cells.

    Cells without a result (failed or not run) are left out of the seed rows and counted in
    their group's ``missing``; a group without any result has no row.
    """
    from cdplan.eval.stats import seed_interval

    metrics = list(spec.eval.metrics)
    cells = sorted(spec.cells, key=lambda c: _order(spec, c))
    seed_rows: list[dict[str, Any]] = []
    groups: dict[tuple[str, ...], list[Cell]] = {}
    for cell in cells:
        groups.setdefault(cell.group, []).append(cell)
        res = results.get(cell.id)
        if res is None:
            continue
        seed_rows.append(
            {
                **{k: getattr(cell, k) for k in ("backbone", "state", "scenario", "preset")},
                "seed": cell.seed,
                "cases": res["metrics"]["cases"],
                "values": {m: res["metrics"][m] for m in metrics},
                "ci95": {m: (res.get("ci95") or {}).get(m) for m in metrics},
            }
        )
    rows = []
    for (backbone, state, scenario, preset), members in groups.items():
        done = [c for c in members if c.id in results]
        if not done:
            continue
        per_seed = {m: [results[c.id]["metrics"][m] for c in done] for m in metrics}
        rows.append(
            {
                "backbone": backbone,
                "state": state,
                "scenario": scenario,
                "preset": preset,
                "seeds": [c.seed for c in done],
                "missing": [c.seed for c in members if c.id not in results],
                "cases": results[done[0].id]["metrics"]["cases"],
                "mean": {m: _mean(v) for m, v in per_seed.items()},
                "ci95": {
                    m: None if (ci := seed_interval(v)) is None else list(ci)
                    for m, v in per_seed.items()
                },
            }
        )
    return {
        "sweep": spec.name,
        "eval": spec.eval.to_dict(),
        "metrics": metrics,
        "intervals": {
            "rows": "95% t-interval over training seeds (cdplan.eval.stats.seed_interval)",
            "seeds": "95% percentile bootstrap over test cases",
        },
        "rows": rows,
        "seed_rows": seed_rows,
    }


def _cell_text(value: Any, ci: Any, metric: str) -> str:
    f = _FORMATS.get(metric, ".3f")
    text = value_text(value, f)
    return text if ci is None else f"{text} [{value_text(ci[0], f)}, {value_text(ci[1], f)}]"


def render_markdown(table: Mapping[str, Any]) -> str:
    """Two markdown tables: the groups (mean [t-interval]) and the seeds (value [bootstrap])."""
    metrics = table["metrics"]
    ev = table["eval"]
    head = ["backbone", "state", "scenario", "preset"]
    lines = [
        f"# Sweep {table['sweep']}",
        "",
        f"Test set: {ev['scenario']}, {ev['cases']} cases per set, obstacles {ev['obstacles']}, "
        f"split test, seed {ev['seed']}"
        + ("" if ev["attack"] is None else f", attack {ev['attack']}")
        + ".",
    ]
    group_rows = []
    for r in table["rows"]:
        seeds = ",".join(str(s) for s in r["seeds"])
        if r["missing"]:
            seeds += " (missing " + ",".join(str(s) for s in r["missing"]) + ")"
        vals = [_cell_text(r["mean"][m], r["ci95"][m], m) for m in metrics]
        group_rows.append([*(r[k] for k in head), seeds, *vals])
    seed_rows = [
        [*(r[k] for k in head), str(r["seed"])]
        + [_cell_text(r["values"][m], r["ci95"][m], m) for m in metrics]
        for r in table["seed_rows"]
    ]
    for title, column, rows in (
        (f"Mean over seeds [{table['intervals']['rows']}]:", "seeds", group_rows),
        (f"Per seed [{table['intervals']['seeds']}]:", "seed", seed_rows),
    ):
        lines += [
            "",
            title,
            "",
            "| " + " | ".join([*head, column, *metrics]) + " |",
            "|" + "---|" * (len(head) + 1 + len(metrics)),
            *("| " + " | ".join(row) + " |" for row in rows),
        ]
    return "\n".join(lines) + "\n"


def csv_rows(table: Mapping[str, Any]) -> tuple[list[str], list[list[Any]]]:
    """Header and rows: ``kind`` ``mean`` (group rows; ``seeds`` = the seeds averaged, as
    ``0;1;2``) then ``seed`` rows; per metric its value, ``_ci_low`` and ``_ci_high``."""
    metrics = table["metrics"]
    header = [*_KEY_COLUMNS]
    for m in metrics:
        header += [m, f"{m}_ci_low", f"{m}_ci_high"]

    def values(vals: Mapping[str, Any], cis: Mapping[str, Any]) -> list[Any]:
        out: list[Any] = []
        for m in metrics:
            ci = cis.get(m)
            out += [vals[m], *(ci if ci is not None else (None, None))]
        return out

    keys = ("backbone", "state", "scenario", "preset")
    rows = [
        [
            "mean",
            *(r[k] for k in keys),
            ";".join(str(s) for s in r["seeds"]),
            r["cases"],
            *values(r["mean"], r["ci95"]),
        ]
        for r in table["rows"]
    ]
    rows += [
        ["seed", *(r[k] for k in keys), str(r["seed"]), r["cases"], *values(r["values"], r["ci95"])]
        for r in table["seed_rows"]
    ]
    return header, rows


def write_table(table: Mapping[str, Any], out_dir: str | Path) -> dict[str, Path]:
    """``table.md``, ``table.csv`` and ``table.json`` into ``out_dir`` (atomic); their paths."""
    from cdplan.eval.io import csv_text

    paths = {k: Path(out_dir) / name for k, name in TABLE_NAMES.items()}
    write_text(paths["markdown"], render_markdown(table))
    write_text(paths["csv"], csv_text(*csv_rows(table)))
    write_json(paths["json"], table)
    return paths
