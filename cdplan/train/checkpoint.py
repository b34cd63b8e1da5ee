"""Checkpoints and trained models on disk: tensors and plain config only, written atomically.

``checkpoint.pt`` (the whole training state, for ``--resume``) and ``model.pt`` (the decision
module alone, what the exporter loads) are dicts of tensors, numbers, strings, lists and dicts:
``torch.load(path, weights_only=True)`` reads them, no pickled object is ever needed.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any

import torch

from .decision import DecisionModule

CHECKPOINT_NAME = "checkpoint.pt"
MODEL_NAME = "model.pt"
#: Version of the on-disk layout; bump when keys change incompatibly.
FORMAT_VERSION = 1


def atomic_torch_save(obj: Any, path: Path) -> None:
    """``torch.save`` to a temp file in the same directory, then ``os.replace`` (atomic)."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=path.name + ".", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        os.chmod(tmp, 0o644)  # mkstemp creates 0600; run artifacts are meant to be shared
        torch.save(obj, tmp)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def atomic_write_text(text: str, path: Path) -> None:
    """Write text to a temp file next to ``path``, then ``os.replace`` (atomic)."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=path.name + ".", suffix=".tmp", dir=path.parent)
    try:
        os.chmod(tmp, 0o644)
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def atomic_write_json(obj: Any, path: Path) -> None:
    atomic_write_text(json.dumps(obj, indent=2, sort_keys=True) + "\n", path)


def model_payload(module: DecisionModule, train_config: dict[str, Any] | None) -> dict[str, Any]:
    """What ``model.pt`` holds: format, module config, value-network weights, training config."""
    return {
        "format": FORMAT_VERSION,
        "kind": "cdplan.decision_module",
        "module": module.config(),
        "value_state": {k: v.detach().clone() for k, v in module.value.state_dict().items()},
        "train_config": dict(train_config or {}),
    }


def load_decision_module(path: str | os.PathLike) -> DecisionModule:
    """Rebuild the trained :class:`DecisionModule` (eval mode) from a run dir or a file.

    ``path``: a run directory (uses ``model.pt``, else ``checkpoint.pt``), or either file.
    """
    p = Path(path)
    if p.is_dir():
        for name in (MODEL_NAME, CHECKPOINT_NAME):
            if (p / name).is_file():
                p = p / name
                break
        else:
            raise ValueError(f"path: no {MODEL_NAME} or {CHECKPOINT_NAME} in run directory {p}")
    if not p.is_file():
        raise ValueError(f"path: expected a run directory or a .pt file, got {str(path)!r}")
    d = torch.load(p, map_location="cpu", weights_only=True)
    if not isinstance(d, dict) or d.get("format") != FORMAT_VERSION or "module" not in d:
        raise ValueError(
            f"{p}: not a cdplan model/checkpoint of format {FORMAT_VERSION} "
            f"(got format {d.get('format') if isinstance(d, dict) else type(d).__name__})"
        )
    m = d["module"]
    module = DecisionModule(
        backbone=m["backbone"],
        state=m["state"],
        dt=float(m["dt"]),
        gamma=float(m["gamma"]),
        reward=m.get("reward"),  # absent in checkpoints written before the reward constants
    )
    module.value.load_state_dict(d["value_state"])
    module.eval()
    return module
