"""Benchmark suites: named lists of scenario families that ``cdplan eval --suite NAME`` runs.

A suite is a tuple of :class:`SuiteEntry` (one family: scenario, obstacle count, cases) in
:data:`SUITES`. Each entry becomes one :class:`~cdplan.eval.testsets.TestSet` of split
``"test"`` (disjoint from the training and validation splits by construction,
``cdplan.sim.cases``) under the suite seed (``--seed``, default 0). Entry ``e`` draws its cases
from its own index block, ``[e.block * BLOCK_CASES, e.block * BLOCK_CASES + cases)``: entries
never share a case stream (two entries with the same index would otherwise share their first
draws), and an entry's case ``i`` is the same whatever ``--cases`` is, so a run of 100 cases is
the first 100 cases of a run of 500. Blocks are fixed per entry, not by position, so adding an
entry leaves the others' cases unchanged.

An entry whose scenario is not in the scenario registry (``cdplan/_scenarios.py``) is skipped
with a note (:func:`suite_sets` returns the notes; the CLI prints them): the ``world`` suite
lists the families that are still being added, so it grows when they land.

Per entry and model the suite reports (:func:`suite_result`): success / collision / timeout
rates, nav time (mean over successes), path efficiency and minimum separation (mean and 5th
percentile), each with a 95% percentile bootstrap interval over cases
(:func:`cdplan.eval.summary.suite_metrics`). Docs: docs/benchmark.md.

Dependency-free at import (the CLI parser lists the suite names in ``--help``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from .._scenarios import SCENARIOS
from .._text import metric_rows, value_text

if TYPE_CHECKING:
    from cdplan.sim import ModelRef

    from .testsets import TestSet

#: Case indices per entry block (the most cases an entry may run).
BLOCK_CASES = 100_000
#: Cases per entry unless an entry or ``--cases`` says otherwise.
DEFAULT_CASES = 500


@dataclass(frozen=True, kw_only=True)
class SuiteEntry:
    """One family of a suite.

    ``label``: unique within the suite (table rows, JSON keys); ``scenario``: a registry name;
    ``obstacles``: a count or an inclusive ``(low, high)`` range (per patch in long-route);
    ``block``: the entry's case index block (module docstring), unique within the suite;
    ``cases``: cases to run (``--cases`` overrides); ``note``: one line on what it tests.
    """

    label: str
    scenario: str
    obstacles: int | tuple[int, int]
    block: int
    cases: int = DEFAULT_CASES
    note: str = ""

    def __post_init__(self) -> None:
        if not self.label.strip():
            raise ValueError(f"label: expected a non-empty label, got {self.label!r}")
        if not 0 <= self.block:
            raise ValueError(f"block: expected >= 0, got {self.block}")
        if not 1 <= self.cases <= BLOCK_CASES:
            raise ValueError(f"cases: expected 1 to {BLOCK_CASES}, got {self.cases}")


#: The families of "Train for the world". Circle- and square-crossing 1-10 are the paper's
#: training distribution; the rest are outside it.
WORLD: tuple[SuiteEntry, ...] = (
    SuiteEntry(
        label="circle 1-10",
        scenario="circle-crossing",
        obstacles=(1, 10),
        block=0,
        note="the paper's test distribution (the arena planners' training range)",
    ),
    SuiteEntry(
        label="circle 5",
        scenario="circle-crossing",
        obstacles=5,
        block=1,
        note="a fixed mid-sized crowd",
    ),
    SuiteEntry(
        label="square 1-10",
        scenario="square-crossing",
        obstacles=(1, 10),
        block=2,
        note="CrowdNav's square crossing: obstacles cross in all directions",
    ),
    SuiteEntry(
        label="crowd 11-20",
        scenario="circle-crossing",
        obstacles=(11, 20),
        block=3,
        note="crowds up to 20, all beyond the training range (1-10 is the first entry)",
    ),
    SuiteEntry(
        label="long-route 5/patch",
        scenario="long-route",
        obstacles=5,
        block=4,
        note="40 m route, three patches of 5 (goal beyond the 8 m arena)",
    ),
    SuiteEntry(
        label="long-route 0",
        scenario="long-route",
        obstacles=0,
        block=5,
        note="a 40 m route in open space",
    ),
    SuiteEntry(label="open 0", scenario="open", obstacles=0, block=6, note="open space, 4-20 m"),
    SuiteEntry(label="open 1-10", scenario="open", obstacles=(1, 10), block=10),
    SuiteEntry(label="pillars 1-10", scenario="pillars", obstacles=(1, 10), block=7),
    SuiteEntry(label="corridor 1-10", scenario="corridor", obstacles=(1, 10), block=8),
    SuiteEntry(label="doorway 1-10", scenario="doorway", obstacles=(1, 10), block=9),
)

#: Suite name -> entries, in table order.
SUITES: dict[str, tuple[SuiteEntry, ...]] = {"world": WORLD}


def suite_entries(name: str) -> tuple[SuiteEntry, ...]:
    """The entries of suite ``name``; ValueError naming ``--suite`` for an unknown name."""
    if name not in SUITES:
        raise ValueError(f"--suite: expected one of {sorted(SUITES)}, got {name!r}")
    entries = SUITES[name]
    for what in ("label", "block"):
        values = [getattr(e, what) for e in entries]
        dup = sorted({v for v in values if values.count(v) > 1})
        if dup:
            raise ValueError(f"suite {name!r}: each entry needs its own {what}, got {dup} twice")
    return entries


def suite_sets(
    name: str,
    *,
    cases: int | None = None,
    seed: int = 0,
    scenarios: Sequence[str] = SCENARIOS,
) -> tuple[list[TestSet], list[str]]:
    """``(test sets, skip notes)`` of suite ``name``: one set per entry whose scenario is in
    ``scenarios`` (the registry), labelled as the entry; a note per entry that is not.

    ``cases``: cases per entry (default: each entry's own); ``seed``: the test-set seed.
    """
    from .testsets import TestSet

    if cases is not None and not 1 <= cases <= BLOCK_CASES:
        raise ValueError(f"--cases: expected 1 to {BLOCK_CASES} with --suite, got {cases}")
    if seed < 0:
        raise ValueError(f"--seed: expected >= 0, got {seed}")
    sets, notes = [], []
    for e in suite_entries(name):
        if e.scenario not in scenarios:
            notes.append(
                f"suite {name}: skipping {e.label!r}: scenario {e.scenario!r} is not registered "
                f"(registered: {', '.join(scenarios)})"
            )
            continue
        sets.append(
            TestSet(
                label=e.label,
                obstacles=e.obstacles,
                cases=e.cases if cases is None else cases,
                seed=seed,
                scenario=e.scenario,
                start=e.block * BLOCK_CASES,
            )
        )
    return sets, notes


#: Per-entry table rows: (row name, result key, format).
ROWS = metric_rows(
    "success_rate",
    "collision_rate",
    "timeout_rate",
    "nav_time",
    "path_efficiency",
    "min_separation",
    "min_separation_p5",
)
_SIM_KEYS = ("cases", "success_rate", "collision_rate", "timeout_rate", "nav_time")
#: The keys of one (entry, model) cell of a suite result, besides ``ci95`` and ``episodes``.
ENTRY_KEYS = ("cases", *(key for _, key, _ in ROWS))


def suite_result(
    name: str,
    models: Sequence[ModelRef],
    sets: Sequence[TestSet],
    *,
    notes: Sequence[str] = (),
    jobs: int | None = None,
    progress: bool = True,
    cache: Any = None,
    n_resamples: int | None = None,
) -> dict[str, Any]:
    """Run ``models`` on the suite's ``sets`` (:func:`cdplan.eval.evaluate.evaluate`) and
    arrange the result by entry.

    Layout: ``suite``, ``settings`` (evaluate's: sets, jobs, bootstrap, version; plus ``seeds``,
    the test streams), ``skipped`` (the notes), ``wall_time_s``, ``models`` (per label:
    ``model``, ``state``, ``training_seeds`` (its training / validation streams, None if its
    metadata has none), ``decisions``, ``compute_s``) and
    ``entries[label]``: ``settings`` (the test set) and ``models[model label]``: the
    :data:`ENTRY_KEYS`, ``ci95`` (95% bootstrap interval per key) and ``episodes``.
    """
    from .evaluate import evaluate, seed_streams
    from .stats import N_RESAMPLES
    from .summary import suite_metrics

    n_resamples = N_RESAMPLES if n_resamples is None else int(n_resamples)
    res = evaluate(models, sets, jobs=jobs, progress=progress, cache=cache, n_resamples=n_resamples)
    entries: dict[str, Any] = {}
    for s in sets:
        per_model = {}
        for label, m in res["models"].items():
            base = m["sets"][s.label]
            episodes = [r for r in m["episodes"] if r["set"] == s.label]
            extra = suite_metrics(episodes, n_resamples=n_resamples)
            cell = {k: base[k] for k in _SIM_KEYS}
            cell.update({k: v for k, v in extra.items() if k != "ci95"})
            ci = {k: base["ci95"].get(k) for k in _SIM_KEYS[1:]}
            ci.update(extra["ci95"])
            per_model[label] = {**cell, "ci95": ci, "episodes": episodes}
        entries[s.label] = {"settings": s.to_dict(), "models": per_model}
    # The test streams; each model's training / validation streams are under models[label].
    test_streams = {k: v for k, v in seed_streams(sets, None).items() if k != "training"}
    return {
        "suite": name,
        "settings": {**res["settings"], "seeds": test_streams},
        "skipped": list(notes),
        "wall_time_s": res["wall_time_s"],
        "models": {
            label: {
                "model": m["model"],
                "state": ((m.get("spec") or {}).get("state") or {}).get("name"),
                "training_seeds": m["settings"]["seeds"]["training"],
                "decisions": m["decisions"],
                "compute_s": m["compute_s"],
            }
            for label, m in res["models"].items()
        },
        "entries": entries,
    }


def cell_text(cell: Mapping[str, Any], key: str, spec: str = ".3f") -> str:
    """``"0.930 [0.880, 0.970]"``; ``"-"`` for a value that is None (e.g. no successes)."""
    ci = (cell.get("ci95") or {}).get(key)
    text = value_text(cell.get(key), spec)
    return text if ci is None else f"{text} [{ci[0]:{spec}}, {ci[1]:{spec}}]"


def entry_table(result: Mapping[str, Any], label: str) -> tuple[list[str], list[list[str]]]:
    """``(header, rows)`` of one entry: rows = metrics, columns = models (value [95% CI])."""
    cells = result["entries"][label]["models"]
    header = ["metric", *cells]
    rows = [["cases", *(str(c["cases"]) for c in cells.values())]]
    rows += [[name, *(cell_text(c, key, spec) for c in cells.values())] for name, key, spec in ROWS]
    return header, rows


def summary_table(result: Mapping[str, Any]) -> tuple[list[str], list[list[str]]]:
    """``(header, rows)``: rows = entries, columns = models, cells = success [95% CI]."""
    header = ["entry", *result["models"]]
    rows = [
        [label, *(cell_text(c, "success_rate") for c in e["models"].values())]
        for label, e in result["entries"].items()
    ]
    return header, rows


def _md(header: Sequence[str], rows: Sequence[Sequence[str]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    return lines + ["| " + " | ".join(r) + " |" for r in rows]


def suite_markdown(result: Mapping[str, Any]) -> str:
    """The summary table and one table per entry, as markdown (``--markdown``)."""
    st = result["settings"]
    lines = [
        f"# Suite `{result['suite']}`",
        "",
        f"Test split, seed {st['sets'][0]['seed'] if st['sets'] else '-'}; 95% percentile "
        f"bootstrap over cases ({st['bootstrap']['resamples']} resamples); cdplan "
        f"{st['cdplan']}; wall time {result['wall_time_s']:.0f} s with {st['jobs']} jobs.",
        "",
        "## Success rate",
        "",
        *_md(*summary_table(result)),
    ]
    if result["skipped"]:
        lines += ["", *(f"- {note}" for note in result["skipped"])]
    for label, e in result["entries"].items():
        s = e["settings"]
        obst = s["obstacles"]
        obst = f"{obst[0]}-{obst[1]}" if isinstance(obst, list) else obst
        lo, hi = s["case_indices"]
        lines += ["", f"## {label}", ""]
        lines += [f"`{s['scenario']}`, obstacles {obst}, test cases {lo}..{hi - 1}.", ""]
        lines += _md(*entry_table(result, label))
    return "\n".join(lines) + "\n"
