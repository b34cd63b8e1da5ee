"""The one progress bar style used by long-running work (simulation, training, evaluation)."""

from __future__ import annotations

from typing import Any


def progress_bar(*, console: Any = None, transient: bool = False, disable: bool = False) -> Any:
    """A ``rich.progress.Progress`` with description, bar, count, elapsed and remaining time.

    ``console``: the ``rich.console.Console`` it draws on (default: rich's, on stdout);
    ``transient``: erase the bar when done; ``disable``: draw nothing. rich is imported here,
    lazily, so the runtime layer never pulls it in.
    """
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    return Progress(
        TextColumn("[progress.description]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
        console=console,
        transient=transient,
        disable=disable,
    )
