"""CSV output of ``cdplan eval`` and ``cdplan reproduce``, written by :mod:`cdplan.files`."""

from __future__ import annotations

import csv
import gzip
import io
import os
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from cdplan.files import atomic_write


def csv_text(header: Sequence[str], rows: Iterable[Sequence[Any]]) -> str:
    """``header`` and ``rows`` as CSV text (Unix line ends); None cells are written empty."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    for row in rows:
        w.writerow(["" if v is None else v for v in row])
    return buf.getvalue()


def write_csv_atomic(
    path: str | os.PathLike[str], header: Sequence[str], rows: Iterable[Sequence[Any]]
) -> Path:
    """CSV; a ``.gz`` suffix writes it gzip-compressed (reproducible: no timestamp)."""
    text = csv_text(header, rows).encode("utf-8")
    if str(path).endswith(".gz"):
        text = gzip.compress(text, mtime=0)
    return atomic_write(path, text)
