"""Atomic file writes and file hashes: the one place cdplan writes an output file.

Every output (reports, JSON results, CSVs, checkpoints, ONNX models, episode logs, recordings)
goes through :func:`atomic_writer`: the bytes go to a temporary file in the target's folder, are
flushed to disk (``fsync``) and then renamed over the target with ``os.replace``. So a reader
sees either the old file or the complete new one, never a truncated file, and a crash or an
exception while writing leaves the old file as it was and no temporary file behind.

The new file gets the permissions a plain ``open(path, "w")`` would give it
(``0o666 & ~umask``, default ACLs applied by the kernel), not ``tempfile.mkstemp``'s 0600:
results, models and flight reports are meant to be shared. Stdlib only (importable from every
layer, the runtime included). Docs: ``docs/design-decisions.md`` ("One atomic writer").
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import secrets
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

__all__ = ["atomic_write", "atomic_write_json", "atomic_writer", "sha256_file"]

#: Attempts at a fresh temporary name before giving up (a clash needs 64 random bits to repeat).
_NAME_TRIES = 16


def _open_temp(path: Path) -> tuple[int, Path]:
    """``(fd, temp path)`` of a new, empty file next to ``path``, created with mode 0o666 so the
    kernel applies the umask exactly as for ``open()``; ``O_EXCL`` never reuses a file."""
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0)
    for _ in range(_NAME_TRIES):
        tmp = path.with_name(f".{path.name}.{secrets.token_hex(8)}.tmp")
        try:
            return os.open(tmp, flags, 0o666), tmp
        except FileExistsError:
            continue
    raise FileExistsError(f"path: no free temporary name next to {str(path)!r}")


def _fsync_dir(folder: Path) -> None:
    """Make the rename itself durable; not every platform / filesystem can open a folder."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


@contextlib.contextmanager
def atomic_writer(path: str | os.PathLike[str]) -> Iterator[IO[bytes]]:
    """Context manager yielding a binary file whose content replaces ``path`` on a clean exit.

    For writers that stream (``torch.save(obj, f)``, ``np.savez(f, ...)``). Parent folders are
    created. On an exception inside the block the temporary file is removed, ``path`` keeps its
    old content (or stays absent) and the exception propagates.
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = _open_temp(target)
    try:
        with os.fdopen(fd, "wb") as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, target)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    _fsync_dir(target.parent)


def atomic_write(path: str | os.PathLike[str], data: bytes | str) -> Path:
    """Write ``data`` (bytes, or text encoded as UTF-8 with newlines as given) to ``path``
    atomically (see :func:`atomic_writer`); returns ``path`` as a ``Path``."""
    if isinstance(data, str):
        data = data.encode("utf-8")
    elif not isinstance(data, (bytes, bytearray, memoryview)):
        raise ValueError(f"data: expected bytes or str, got {type(data).__name__}")
    with atomic_writer(path) as f:
        f.write(data)
    return Path(path)


def atomic_write_json(
    path: str | os.PathLike[str], obj: Any, *, indent: int | None = 2, sort_keys: bool = False
) -> Path:
    """Write ``obj`` as strict JSON plus a final newline to ``path`` atomically.

    ``indent=None`` writes the most compact form (no spaces). NaN and infinities are refused
    (``ValueError``): JSON has none, so undefined values must already be ``None``.
    """
    separators = (",", ":") if indent is None else None
    text = json.dumps(
        obj, indent=indent, sort_keys=sort_keys, separators=separators, allow_nan=False
    )
    return atomic_write(path, text + "\n")


def write_report(
    *,
    markdown: str | os.PathLike[str] | None,
    text: str,
    json_path: str | os.PathLike[str] | None,
    doc: Any,
) -> None:
    """A report's two optional files, each atomically: ``text`` plus a newline to ``markdown``
    and ``doc`` as sorted-key JSON to ``json_path`` (``None`` skips a file)."""
    if markdown:
        atomic_write(markdown, text + "\n")
    if json_path:
        atomic_write_json(json_path, doc, sort_keys=True)


def sha256_file(path: str | os.PathLike[str]) -> str:
    """Hex sha256 of a file's bytes (model identity, checkpoint provenance, episode cache keys)."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()
