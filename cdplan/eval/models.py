"""What ``cdplan eval`` evaluates: models resolved by :func:`cdplan.sim.resolve_model` (a
bundled planner, an ``.onnx`` file, a run directory or a baseline, optionally ``LABEL=MODEL``),
plus what eval adds: unique labels and the state variant of a planner.
"""

from __future__ import annotations

from cdplan.sim import ModelRef, resolve_model

#: State variants counted as the paper's non-causal model (V4 is the non-causal model).
NONCAUSAL_STATES = ("noncausal", "v4")


def state_of(ref: ModelRef) -> str | None:
    """The state variant of a planner (``"causal"``, ``"noncausal"``, ...), None for baselines."""
    if ref.kind != "planner":
        return None
    return str(ref.info()["spec"]["state"]["name"])


def resolve_models(texts: list[str]) -> list[ModelRef]:
    """Resolve several models; labels must be unique."""
    refs = [resolve_model(t) for t in texts]
    labels = [r.label for r in refs]
    dup = sorted({x for x in labels if labels.count(x) > 1})
    if dup:
        raise ValueError(f"models: labels must be unique, got {dup} more than once")
    return refs
