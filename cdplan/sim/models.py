"""The one model-name resolver: what ``cdplan eval``, ``cdplan view``, ``cdplan mavlink`` and the
library accept as a planner, turned into a :class:`~cdplan.sim.Policy`.

A model is named by text:

* a bundled planner name (``cd-lstm-rl`` causal, ``lstm-rl`` non-causal), or ``bundled`` for
  the runtime's default (:data:`cdplan.runtime.DEFAULT_MODEL`);
* a baseline robot policy of :func:`cdplan.sim.make_policy` (:data:`BASELINES`);
* a path to an ``.onnx`` planner graph exported by ``exporters``;
* a training run directory holding :data:`RUN_ONNX_NAME` (the reproduction convention,
  docs/reproduction.md).

``LABEL=MODEL`` gives it a display label (default: the text as given, so two runs' identically
named ``model.onnx`` files keep distinct labels). Planners are always driven through
:class:`cdplan.runtime.Planner`, exactly as a robot embeds them, adapted to the simulator's
policy interface by :class:`~cdplan.sim.PlannerPolicy` (the one adapter direction: a planner's
``step(obs).velocity`` becomes ``policy(obs)``). It lives in the simulator layer because the
baselines (ORCA) need the simulator; the runtime stays numpy + onnxruntime only.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from cdplan.files import sha256_file

from .policies import Policy

#: Baseline robot policies of :func:`cdplan.sim.make_policy`.
BASELINES = ("orca", "straight")
#: File name of the exported planner inside a training run directory.
RUN_ONNX_NAME = "model.onnx"
#: Name of the runtime's default planner (``Planner.load()`` with no argument).
DEFAULT_NAME = "bundled"
KINDS = ("planner", "baseline")


@dataclass(frozen=True)
class ModelRef:
    """A resolved model: ``kind`` is ``"planner"`` (``source`` = .onnx path, ``sha256`` its
    hash) or ``"baseline"`` (``source`` = baseline name). Picklable and hashable: worker
    processes load their own copy, and the hash keys caches."""

    label: str
    kind: str
    source: str
    sha256: str | None = None

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"kind: expected one of {list(KINDS)}, got {self.kind!r}")

    def load(self, *, time_step: float = 0.25, threads: int = 1) -> Policy:
        """A fresh policy: the baseline (ORCA plans with ``time_step`` s, which must be the
        env's) or a new ``Planner`` with ``threads`` onnxruntime threads behind
        :class:`~cdplan.sim.PlannerPolicy`."""
        from .policies import PlannerPolicy, make_policy

        if self.kind == "baseline":
            return make_policy(self.source, time_step=time_step)
        from cdplan.runtime import Planner

        return PlannerPolicy(Planner.load(self.source, threads=threads), name=self.label)

    def info(self) -> dict[str, Any]:
        """JSON-ready description: label, kind, source and, for planners, sha256 and the model
        spec from the ONNX metadata (``ModelSpec.to_dict()``)."""
        out: dict[str, Any] = {"label": self.label, "kind": self.kind, "source": self.source}
        if self.kind == "planner":
            from cdplan.runtime import Planner

            out["sha256"] = self.sha256
            out["spec"] = Planner.load(self.source).spec.to_dict()
        return out

    @property
    def cache_key(self) -> str:
        """Identity of the decision maker (file hash or baseline name), for episode caches."""
        return f"planner-{self.sha256}" if self.kind == "planner" else f"baseline-{self.source}"


def installed_planners() -> list[str]:
    """Bundled planner names whose model file is installed (causal first)."""
    from cdplan.runtime import BUNDLED_MODELS, bundled_model_path

    order = sorted(BUNDLED_MODELS, key=lambda n: (not n.startswith("cd-"), n))
    return [n for n in order if bundled_model_path(n).is_file()]


def available_models() -> list[str]:
    """Every model name that resolves right now: the installed bundled planners, then the
    baselines (paths and run directories come on top)."""
    return [*installed_planners(), *BASELINES]


def _choices() -> str:
    from cdplan.runtime import BUNDLED_MODELS, DEFAULT_MODEL

    return (
        f"a bundled planner {sorted(BUNDLED_MODELS)} ({DEFAULT_NAME!r} = {DEFAULT_MODEL!r}), "
        f"a baseline {list(BASELINES)}, an .onnx file or a run directory holding {RUN_ONNX_NAME}"
    )


def resolve_model(text: str | os.PathLike[str], *, option: str = "model") -> ModelRef:
    """Resolve a model argument (see the module docstring) without loading it.

    ``option`` names the argument in error messages (``--planner``, ``model``). ``ValueError``
    for an unknown name or missing path (the message lists the choices), a bundled planner that
    is not installed, or a run directory without :data:`RUN_ONNX_NAME`.
    """
    from cdplan.runtime import BUNDLED_MODELS, DEFAULT_MODEL, bundled_model_path

    raw = os.fspath(text).strip() if isinstance(text, (str, os.PathLike)) else None
    if raw is None:
        raise ValueError(f"{option}: expected {_choices()}, got {text!r}")
    label, sep, name = raw.partition("=")
    if not sep:
        label, name = raw, raw
    if not label or not name:
        raise ValueError(f"{option}: expected MODEL or LABEL=MODEL, got {raw!r}")
    if name in BASELINES:
        return ModelRef(label=label, kind="baseline", source=name)
    bundled = DEFAULT_MODEL if name == DEFAULT_NAME else name
    if bundled in BUNDLED_MODELS:
        path = bundled_model_path(bundled)
        if not path.is_file():
            raise ValueError(
                f"{option}: bundled planner {bundled!r} is not installed (expected {path})"
            )
    else:
        path = Path(name)
        if path.is_dir():
            if not (path / RUN_ONNX_NAME).is_file():
                raise ValueError(
                    f"{option}: run directory {name!r} has no {RUN_ONNX_NAME} (export it with "
                    f"`cdplan export {name} -o {path / RUN_ONNX_NAME}`)"
                )
            path = path / RUN_ONNX_NAME
        elif path.suffix == ".onnx" and not path.exists():
            raise ValueError(f"{option}: no such file {name!r}")
        elif not path.is_file():
            looks_like_path = name.endswith(".onnx") or os.sep in name or "/" in name
            why = " (no such file or directory)" if looks_like_path else ""
            raise ValueError(f"{option}: expected {_choices()}, got {name!r}{why}")
    return ModelRef(label=label, kind="planner", source=str(path), sha256=sha256_file(path))
