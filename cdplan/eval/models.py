"""What ``cdplan eval`` evaluates: a planner graph (through ``cdplan.runtime``) or a baseline.

A model is named by text: a bundled planner name (``cd-lstm-rl``, ``lstm-rl``), a path to an
``.onnx`` planner graph, a training run directory holding ``model.onnx`` (the reproduction
convention, docs/reproduction.md), or a baseline robot policy (``orca``, ``straight``).
``LABEL=MODEL`` gives it a display label. Planners are always driven through
:class:`cdplan.runtime.Planner`, exactly as a robot embeds them.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from cdplan.files import sha256_file

#: Baseline robot policies of :func:`cdplan.sim.make_policy`.
BASELINES = ("orca", "straight")
#: File name of the exported planner inside a training run directory.
RUN_ONNX_NAME = "model.onnx"
#: State variants counted as the paper's non-causal model (V4 is the non-causal model).
NONCAUSAL_STATES = ("noncausal", "v4")


@dataclass(frozen=True)
class ModelRef:
    """A resolved model: ``kind`` is ``"planner"`` (``source`` = .onnx path) or ``"baseline"``
    (``source`` = baseline name). Picklable: worker processes load their own copy."""

    label: str
    kind: str
    source: str
    sha256: str | None = None

    def load(self) -> Any:
        """A fresh :class:`~cdplan.sim.Policy` (a new ``Planner`` for planner graphs)."""
        from cdplan.sim import PlannerPolicy, make_policy

        if self.kind == "baseline":
            return make_policy(self.source)
        from cdplan.runtime import Planner

        return PlannerPolicy(Planner.load(self.source, threads=1), name=self.label)

    def info(self) -> dict[str, Any]:
        """JSON-ready description: kind, source, sha256 and, for planners, the model spec from
        the ONNX metadata (``ModelSpec.to_dict()``)."""
        out: dict[str, Any] = {"label": self.label, "kind": self.kind, "source": self.source}
        if self.kind == "planner":
            from cdplan.runtime import Planner

            out["sha256"] = self.sha256
            out["spec"] = Planner.load(self.source).spec.to_dict()
        return out

    @property
    def cache_key(self) -> str:
        """Identity of the decision maker for the episode cache (file hash or baseline name)."""
        return f"planner-{self.sha256}" if self.kind == "planner" else f"baseline-{self.source}"


def state_of(ref: ModelRef) -> str | None:
    """The state variant of a planner (``"causal"``, ``"noncausal"``, ...), None for baselines."""
    if ref.kind != "planner":
        return None
    return str(ref.info()["spec"]["state"]["name"])


def resolve_model(text: str) -> ModelRef:
    """Resolve a model argument (see the module docstring); ``ValueError`` when unknown."""
    from cdplan.runtime import BUNDLED_MODELS, bundled_model_path

    raw = str(text).strip()
    label, sep, name = raw.partition("=")
    if not sep:
        label, name = raw, raw
    if not label or not name:
        raise ValueError(f"model: expected MODEL or LABEL=MODEL, got {text!r}")
    if name in BASELINES:
        return ModelRef(label=label, kind="baseline", source=name)
    if name in BUNDLED_MODELS:
        path = bundled_model_path(name)
        if not path.is_file():
            raise ValueError(f"model: bundled planner {name!r} is not installed (expected {path})")
    else:
        path = Path(name)
        if path.is_dir():
            if not (path / RUN_ONNX_NAME).is_file():
                raise ValueError(
                    f"model: run directory {name!r} has no {RUN_ONNX_NAME} (export it with "
                    f"`cdplan export {name} -o {path / RUN_ONNX_NAME}`)"
                )
            path = path / RUN_ONNX_NAME
        elif not path.is_file():
            raise ValueError(
                f"model: expected a bundled name {sorted(BUNDLED_MODELS)}, a baseline "
                f"{list(BASELINES)}, an .onnx file or a run directory, got {name!r}"
            )
    return ModelRef(label=label, kind="planner", source=str(path), sha256=sha256_file(path))


def resolve_models(texts: list[str]) -> list[ModelRef]:
    """Resolve several models; labels must be unique."""
    refs = [resolve_model(t) for t in texts]
    labels = [r.label for r in refs]
    dup = sorted({x for x in labels if labels.count(x) > 1})
    if dup:
        raise ValueError(f"models: labels must be unique, got {dup} more than once")
    return refs
