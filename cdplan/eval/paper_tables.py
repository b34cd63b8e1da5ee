"""Markdown reports of ``cdplan reproduce``: the paper's numbers beside ours.

Cells read like the paper's: ``non-causal/causal`` (our cells list the methods in the order of
the result's ``models``; with the default runs that is non-causal then causal).
"""

from __future__ import annotations

from typing import Any

from . import paper
from .protocols import attack_label

_COLS = (
    ("Success", "success_rate", ".3f"),
    ("Collision", "collision_rate", ".3f"),
    ("Timeout", "timeout_rate", ".3f"),
    ("NavTime (s)", "nav_time", ".3f"),
    ("Reward", "reward", ".3f"),
)
#: The metrics of the intervals table (the columns of :data:`_COLS` but the timeout rate).
_INTERVAL_KEYS = ("success_rate", "collision_rate", "nav_time", "reward")
_ROW_TITLE = {
    "table1": "# cases",
    "table3": "Obstacles",
    "table4": "P_D/δ (m)",
    "fig5": "P_D/δ (m)",
    "table5": "Obstacles (environment)",
}


def _md_row(cells: list[str]) -> str:
    """One markdown table row."""
    return "| " + " | ".join(cells) + " |"


def _md_head(head: list[str]) -> list[str]:
    """The head row and the separator of a markdown table."""
    return [_md_row(head), "|" + "---|" * len(head)]


def paper_numbers(name: str) -> dict[str, Any] | None:
    """The paper's numbers for protocol ``name`` keyed like our result rows (JSON-ready)."""
    if name == "table1":
        return {**{str(k): v for k, v in paper.TABLE1.items()}, "Average": paper.TABLE1_AVERAGE}
    if name == "table2":
        return {k: {**v, "mean": list(v["mean"])} for k, v in paper.TABLE2.items()}
    if name == "table3":
        return {str(k): v for k, v in paper.TABLE3.items()}
    if name in ("table4", "fig5"):
        return {attack_label(*k): v for k, v in paper.TABLE4.items()}
    if name == "table5":
        return {"5": paper.TABLE5["seen"], "unseen": paper.TABLE5["unseen"]}
    return None


def _f(x: Any, spec: str = ".3f") -> str:
    return "–" if x is None else format(x, spec)


def _ci(ci: Any, spec: str = ".3f") -> str:
    return "–" if ci is None else f"[{ci[0]:{spec}}, {ci[1]:{spec}}]"


def _header(result: dict[str, Any]) -> list[str]:
    s = result["settings"]
    src = s["source"]
    if "runs" in src:
        who = f"training runs of family `{src['family']}`, training seeds {src['training_seeds']}"
    else:
        who = f"models {', '.join(f'`{m}`' for m in src['models'])}"
    if src.get("baselines"):
        who += f", plus baselines {', '.join(src['baselines'])}"
    methods = " / ".join(result["models"])
    wall = result["wall_time_s"]
    lines = [
        f"# {result['paper']}: {result['summary']}",
        "",
        f"Methods (cell order): **{methods}**, from {who}. Test seed {s['test_seed']} (split "
        f"'test'). cdplan {s['cdplan']}, {s['jobs']} worker processes; wall time "
        f"{wall['total']:.0f} s (evaluation {wall['evaluate']:.0f} s)"
        + (
            "; episodes computed in this run, s of CPU per method: "
            + ", ".join(f"{k} {v:.0f}" for k, v in result["compute_s"].items())
            + " (0 = all reused from the episode cache)."
            if "compute_s" in result
            else "."
        ),
        "",
    ]
    return lines


def _label(name: str, row: str) -> str:
    if name == "table5":
        return {"5": "5 (seen)", "unseen": "unseen (mean of 1-4, 6-13)"}.get(row, f"{row} (unseen)")
    return row


def _comparison(result: dict[str, Any]) -> list[str]:
    name = result["protocol"]
    res = result["results"]
    groups = list(res)
    pn = paper_numbers(name) or {}
    head = [_ROW_TITLE.get(name, "set")]
    for title, _, _ in _COLS:
        head += [f"{title} ours", f"{title} paper"]
    lines = _md_head(head)
    for row in result["rows"]:
        cells = [_label(name, row)]
        prow = pn.get(row)
        for _, key, spec in _COLS:
            cells.append("/".join(_f(res[g][row]["mean"][key], spec) for g in groups))
            cells.append(
                "–"
                if prow is None
                else f"{_f(prow['noncausal'][key], spec)}/{_f(prow['causal'][key], spec)}"
            )
        lines.append(_md_row(cells))
    return lines


def _intervals(result: dict[str, Any]) -> list[str]:
    name = result["protocol"]
    res = result["results"]
    title_of = {key: title for title, key, _ in _COLS}
    titles = [title_of[key] for key in _INTERVAL_KEYS]
    lines = _md_head(["method", _ROW_TITLE.get(name, "set"), "cases", *titles, "interval"])
    for g, rows in res.items():
        for row in result["rows"]:
            r = rows[row]
            m, ci = r["mean"], r["ci95"]
            lines.append(
                _md_row(
                    [
                        g,
                        _label(name, row),
                        "mean of sets" if r["cases"] is None else str(r["cases"]),
                        *(f"{_f(m[key])} {_ci(ci[key])}" for key in _INTERVAL_KEYS),
                        "seeds (t)" if len(r["seeds"]) > 1 else "cases (bootstrap)",
                    ]
                )
            )
    return lines


def _paired(result: dict[str, Any]) -> list[str]:
    paired = result.get("paired")
    if not paired:
        return []
    name = result["protocol"]
    lines = [
        "",
        "Causal minus non-causal on the same cases (paired bootstrap 95% interval over cases):",
        "",
        f"| {_ROW_TITLE.get(name, 'set')} | training seed | Δ success | Δ collision | Δ timeout |",
        "|---|---|---|---|---|",
    ]
    for row, seeds in paired.items():
        for seed, d in seeds.items():
            cells = [
                f"{d[o]['difference']:+.3f} {_ci(d[o]['ci95'], '+.3f')}"
                for o in ("success", "collision", "timeout")
            ]
            lines.append(f"| {_label(name, row)} | {seed} | " + " | ".join(cells) + " |")
    return lines


def _table2(result: dict[str, Any]) -> list[str]:
    st = result.get("stats") or {}
    if "note" in st:
        return [f"Not computed: {st['note']}."]
    pn = paper_numbers("table2") or {}
    names = {
        "success_rate": "Success",
        "failure_rate": "Failure",
        "nav_time": "NavTime",
        "reward": "Reward",
    }
    head = [
        "Metric",
        "Mean ours (nc/c)",
        "Levene p ours",
        "t-test p ours",
        "Mean paper (nc/c)",
        "Levene p paper",
        "t-test p paper",
    ]
    lines = _md_head(head)
    for key, title in names.items():
        s = st.get(key)
        p = pn[key]
        if s is None:
            ours = ["–", "–", "–"]
        else:
            ours = [
                f"{s['mean'][0]:.3f}/{s['mean'][1]:.3f}",
                _f(s["levene"]["p"], ".3g"),
                f"{_f(s['p'], '.3g')} ({s['t_test']})",
            ]
        lines.append(
            _md_row(
                [
                    title,
                    *ours,
                    f"{p['mean'][0]:.3f}/{p['mean'][1]:.3f}",
                    f"{p['levene_p']:.3g}",
                    f"{p['t_p']:.4g}",
                ]
            )
        )
    lines += [
        "",
        f"Samples: {st.get('sample', '')}; Levene's test centred on the mean; "
        "Student's t when Levene's p >= 0.05, else Welch's (both p-values in the JSON).",
    ]
    return lines


def _fig4(result: dict[str, Any]) -> list[str]:
    lines = [f"![Fig. 4]({result['figure']})", "", result.get("note", ""), ""]
    lines += ["| method | obstacles | outcome | time (s) |", "|---|---|---|---|"]
    for g, sets in result["trajectories"].items():
        for label, t in sets.items():
            lines.append(f"| {g} | {label} | {t['outcome']} | {t['time']:.2f} |")
    return lines


def render_markdown(result: dict[str, Any]) -> str:
    """The protocol's report: header, the comparison table(s), intervals, figure links."""
    name = result["protocol"]
    lines = _header(result)
    if name == "fig4":
        lines += _fig4(result)
    else:
        if name == "fig5":
            lines += [f"![Fig. 5]({result['figure']})", ""]
        if name == "table2":
            lines += [*_table2(result), "", "Per-set values (Table 1's sets):", ""]
        lines += _comparison(result)
        lines += _paired(result)
        lines += ["", "Means with 95% intervals:", "", *_intervals(result)]
    return "\n".join(lines) + "\n"
