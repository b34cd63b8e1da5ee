"""Text of metrics in the commands' and reports' tables: names, formats, values (stdlib only)."""

from __future__ import annotations

from typing import Any

#: Display name and default number format of each metric, for every table that prints one
#: (``cdplan demo``, ``cdplan eval``, the benchmark-suite tables): one place, so that a metric
#: reads the same everywhere. The paper tables use the paper's own headings.
METRIC_LABELS: dict[str, tuple[str, str]] = {
    "success_rate": ("success rate", ".3f"),
    "collision_rate": ("collision rate", ".3f"),
    "timeout_rate": ("timeout rate", ".3f"),
    "nav_time": ("nav time (s)", ".2f"),
    "reward": ("reward", ".3f"),
    "path_efficiency": ("path efficiency", ".3f"),
    "min_separation": ("min separation (m)", ".3f"),
    "min_separation_p5": ("min separation p5 (m)", ".3f"),
    "decisions": ("decisions", "d"),
    "wall_time_s": ("wall time (s)", ".1f"),
}
#: The metrics of ``cdplan.sim.summarize`` besides ``cases`` (the paper's columns), in order.
SUMMARY_METRICS = ("success_rate", "collision_rate", "timeout_rate", "nav_time", "reward")


def metric_rows(*keys: str, **formats: str) -> tuple[tuple[str, str, str], ...]:
    """``(label, key, format)`` table rows of ``keys`` from :data:`METRIC_LABELS`; a keyword
    overrides its key's format (``metric_rows("nav_time", nav_time=".3f")``)."""
    unknown = sorted(set(keys).union(formats) - set(METRIC_LABELS))
    if unknown:
        raise ValueError(f"metrics: unknown {unknown}; known: {sorted(METRIC_LABELS)}")
    return tuple((METRIC_LABELS[k][0], k, formats.get(k, METRIC_LABELS[k][1])) for k in keys)


def value_text(x: Any, spec: str = ".3f") -> str:
    """``x`` formatted with ``spec``; ``"-"`` for ``None`` (a metric with no value, such as the
    nav time of a set without a success)."""
    return "-" if x is None else format(x, spec)
