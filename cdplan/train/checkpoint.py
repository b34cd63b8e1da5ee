"""Checkpoints and trained models on disk: tensors and plain config only, written atomically.

``checkpoint.pt`` (the whole training state, for ``--resume``) and ``model.pt`` (the decision
module alone, what the exporter loads) are dicts of tensors, numbers, strings, lists and dicts:
``torch.load(path, weights_only=True)`` reads them, no pickled object is ever needed.
"""

from __future__ import annotations

import os
import pickle
from pathlib import Path
from typing import Any

import torch

from cdplan.files import atomic_writer

from .decision import DecisionModule

CHECKPOINT_NAME = "checkpoint.pt"
MODEL_NAME = "model.pt"
#: Version of the on-disk layout; bump when keys change incompatibly.
FORMAT_VERSION = 1


def save_torch_atomic(path: str | os.PathLike[str], obj: Any) -> Path:
    """``torch.save(obj)`` to ``path`` atomically (:func:`cdplan.files.atomic_writer`)."""
    with atomic_writer(path) as f:
        torch.save(obj, f)
    return Path(path)


def _tensors(module: torch.nn.Module) -> dict[str, torch.Tensor]:
    return {k: v.detach().clone() for k, v in module.state_dict().items()}


def model_payload(
    module: DecisionModule,
    train_config: dict[str, Any] | None,
    *,
    predictor_sha256: str = "",
) -> dict[str, Any]:
    """What ``model.pt`` holds: format, module config, value-network weights, training config;
    and, for a module whose look-ahead has a learned obstacle model (``module.predictor``,
    ``TrainConfig.lookahead_predictor``), that model's config, weights and the sha256 of the
    file it came from under ``predictor`` (absent otherwise, so earlier files read as before).
    """
    payload: dict[str, Any] = {
        "format": FORMAT_VERSION,
        "kind": "cdplan.decision_module",
        "module": module.config(),
        "value_state": _tensors(module.value),
        "train_config": dict(train_config or {}),
    }
    predictor = module.predictor
    if predictor is not None:
        payload["predictor"] = {
            "config": predictor.config(),
            "state": _tensors(predictor),
            "sha256": predictor_sha256,
        }
    return payload


def load_payload(path: str | os.PathLike[str], *, what: str = "path") -> dict[str, Any]:
    """The dict a cdplan ``checkpoint.pt`` or ``model.pt`` holds, its format checked.

    A truncated file or one of another format is a ``ValueError`` starting with ``what`` (the
    field or option the path came from), not torch's ``KeyError`` / zip ``RuntimeError``.
    """
    p = Path(path)
    try:
        d = torch.load(p, map_location="cpu", weights_only=True)
    # What torch.load raises on garbage depends on the bytes: truncated zip (RuntimeError),
    # empty (EOFError), text (KeyError of an opcode), other pickles (UnpicklingError).
    except (RuntimeError, EOFError, KeyError, IndexError, ValueError, pickle.UnpicklingError) as e:
        raise ValueError(
            f"{what}: {str(p)!r} is not a cdplan checkpoint or model file (truncated, or "
            f"another format; torch.load failed with {type(e).__name__})"
        ) from None
    if not isinstance(d, dict) or d.get("format") != FORMAT_VERSION:
        got = d.get("format") if isinstance(d, dict) else type(d).__name__
        raise ValueError(
            f"{what}: {str(p)!r} is not a cdplan model/checkpoint of format {FORMAT_VERSION} "
            f"(got format {got})"
        )
    return d


def load_decision_module(path: str | os.PathLike) -> DecisionModule:
    """Rebuild the trained :class:`DecisionModule` (eval mode) from a run dir or a file, with
    its learned look-ahead model when it was trained with one.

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
    d = load_payload(p)
    if "module" not in d:
        raise ValueError(f"path: {str(p)!r} holds no decision module (no 'module' entry)")
    return module_from_payload(d)


def module_from_payload(d: dict[str, Any]) -> DecisionModule:
    """The :class:`DecisionModule` (eval mode) of a :func:`model_payload` dict (or a checkpoint's,
    which holds the same entries), with its learned look-ahead model when it has one."""
    m = d["module"]
    module = DecisionModule(
        backbone=m["backbone"],
        state=m["state"],
        dt=float(m["dt"]),
        gamma=float(m["gamma"]),
        reward=m.get("reward"),  # absent in checkpoints written before the reward constants
        wall_rows=m.get("wall_rows"),  # absent: one nearest-point row per wall
    )
    module.value.load_state_dict(d["value_state"])
    if "predictor" in d:  # trained with a learned look-ahead (model_payload)
        from .predictor import ObstaclePredictor

        predictor = ObstaclePredictor(**d["predictor"]["config"])
        predictor.load_state_dict(d["predictor"]["state"])
        module.set_predictor(predictor)
    module.eval()
    return module
