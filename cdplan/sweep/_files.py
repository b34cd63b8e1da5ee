"""The sweep's file writes (result.json, error.txt, the tables): all atomic, all through here.

JSON is written with sorted keys, two-space indents and no NaN, so equal content gives equal
bytes. The atomic writer is :func:`cdplan.files.atomic_write` (temp file + ``os.replace``).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any


def write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically, creating its folder; returns the path."""
    from cdplan.files import atomic_write

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write(path, text)
    return path


def write_json(path: str | Path, obj: Any) -> Path:
    """``obj`` as JSON (sorted keys, indent 2, NaN refused) plus a newline, atomically."""
    return write_text(path, json.dumps(obj, indent=2, sort_keys=True, allow_nan=False) + "\n")
