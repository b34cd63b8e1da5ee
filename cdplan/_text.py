"""Text of a metric value in the command's and reports' tables (stdlib only)."""

from __future__ import annotations

from typing import Any


def value_text(x: Any, spec: str = ".3f") -> str:
    """``x`` formatted with ``spec``; ``"-"`` for ``None`` (a metric with no value, such as the
    nav time of a set without a success)."""
    return "-" if x is None else format(x, spec)
