"""The whole export of a training run: load, export, check, verify parity, time, quantize.

:func:`export_run` is what ``cdplan export`` runs; it returns a JSON-able report.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from cdplan.files import sha256_file

from ._onnx import export_onnx
from ._parity import compare, onnx_runner, verify_parity
from ._quantize import quantize_int8
from ._safety import add_safety, check_horizon, check_q_tolerances
from ._samples import Sample, random_samples, sim_samples
from ._speed import step_latency_ms

#: Keys of a run's summary.json copied into the graph's ``training`` metadata.
_SUMMARY_KEYS = ("seed", "seeds", "wall_time", "wall_time_s", "episodes", "validation", "preset")


def resolve_checkpoint(source: str | os.PathLike[str]) -> Path:
    """The file a run directory's trained module is loaded from (``model.pt``, else
    ``checkpoint.pt``), or ``source`` itself when it is a file."""
    p = Path(source)
    if p.is_dir():
        for name in ("model.pt", "checkpoint.pt"):
            if (p / name).is_file():
                return p / name
        raise ValueError(f"source: no model.pt or checkpoint.pt in run directory {str(p)!r}")
    if not p.is_file():
        raise ValueError(f"source: expected a run directory or a .pt file, got {str(p)!r}")
    return p


def training_metadata(checkpoint: Path) -> dict[str, Any]:
    """Scenario and config of the run that produced ``checkpoint`` (its train config plus the
    run directory's summary.json fields, when present)."""
    import json

    import torch

    payload = torch.load(checkpoint, map_location="cpu", weights_only=True)
    cfg = payload.get("train_config") or payload.get("config") or {}
    out: dict[str, Any] = {"config": cfg, "checkpoint_kind": checkpoint.name}
    if isinstance(cfg, dict):
        for key in ("scenario", "obstacles", "preset", "seed", "backbone", "state"):
            if key in cfg:
                out[key] = cfg[key]
        if "obstacles_low" in cfg and "obstacles_high" in cfg:
            out["obstacles"] = [cfg["obstacles_low"], cfg["obstacles_high"]]
    summary = checkpoint.parent / "summary.json"
    if summary.is_file():
        s = json.loads(summary.read_text())
        out["summary"] = {k: s[k] for k in _SUMMARY_KEYS if k in s}
    return out


def _training_entries(training: dict[str, Any]) -> list[tuple[str, int, int]] | None:
    """``(scenario, low, high)`` of each family the run trained on (None: no recorded scenario)."""
    scenario = training.get("scenario")
    if not isinstance(scenario, str):
        return None
    if scenario == "mix":
        from cdplan.train.config import check_mix

        return [(n, lo, hi) for n, _w, lo, hi in check_mix(training["config"]["scenario_mix"])]
    obstacles = training.get("obstacles") or [1, 1]
    return [(scenario, int(obstacles[0]), int(obstacles[1]))]


def training_goal_range(training: dict[str, Any]) -> float:
    """The farthest start-to-goal distance (m) of the robot in the run's training scenario.

    Measured on the first 64 training cases of its scenario (the robot's start and goal do not
    depend on the obstacle draw in the arena scenarios; long routes vary and take the maximum);
    with scenario ``mix``, the maximum over its families, 64 cases of each entry of the config's
    ``scenario_mix``. A run without a recorded scenario gets the arena's 8 m.
    """
    from cdplan.runtime import ARENA_GOAL_DISTANCE_M
    from cdplan.sim import make_cases

    entries = _training_entries(training)
    if entries is None:
        return ARENA_GOAL_DISTANCE_M
    return max(
        float(np.hypot(*(np.subtract(c.robot_goal, c.robot_start))))
        for name, low, high in entries
        for c in make_cases(name, 64, (low, high), "train", 0)
    )


#: Training cases per family, and the percentile of the robot-obstacle distances in them, that
#: give a run's obstacle range (:func:`training_obstacle_range`).
#: ``export_run(predictor=...)`` value that exports constant velocity whatever the run trained with.
CONSTANT_VELOCITY = "constant-velocity"
OBSTACLE_RANGE_CASES = 16
OBSTACLE_RANGE_PERCENTILE = 95.0


def training_obstacle_range(training: dict[str, Any]) -> float | None:
    """The robot-obstacle distance (m) that :data:`OBSTACLE_RANGE_PERCENTILE` % of the obstacles
    seen in the run's training scenario are within: the obstacle range of its graph.

    Measured on the first :data:`OBSTACLE_RANGE_CASES` training cases of each family, the robot
    driven by ORCA (a planner-independent stand-in for the learner's paths), every tick's centre
    distances pooled; rounded up to 0.1 m. None (no range) for a run without a recorded scenario
    or without obstacles. Why a range: docs/runtime.md, "Far obstacles".
    """
    from cdplan.sim import ORCAPolicy, make_cases, run_episode
    from cdplan.sim.env import CrowdNavEnv

    entries = _training_entries(training)
    if entries is None:
        return None
    dist: list[np.ndarray] = []

    def on_step(obs: Any, *_: Any) -> None:
        rows = np.asarray(obs["obstacles"])[np.asarray(obs["obstacle_mask"]) > 0]
        dist.append(np.hypot(*(rows[:, 0:2] - np.asarray(obs["robot_pos"])).T))

    policy = ORCAPolicy()
    for name, low, high in entries:
        for i, case in enumerate(make_cases(name, OBSTACLE_RANGE_CASES, (low, high), "train", 0)):
            env = CrowdNavEnv(scenario=name, obstacles=case.n_obstacles)
            run_episode(env, policy, case, case_index=i, on_step=on_step)
            env.close()
    pooled = np.concatenate(dist) if dist else np.zeros(0)
    if pooled.size == 0:
        return None
    return math.ceil(float(np.percentile(pooled, OBSTACLE_RANGE_PERCENTILE)) * 10) / 10


def parity_samples(spec: Any, count: int, *, seed: int = 0) -> list[Sample]:
    """Half simulator rollouts (random actions, 0..20 obstacles), half random states."""
    n_sim = count // 2
    return sim_samples(spec, n_sim, seed=seed) + random_samples(spec, count - n_sim, seed=seed + 1)


def safety_report(
    src: str | os.PathLike[str],
    dst: str | os.PathLike[str],
    samples: list[Sample],
    *,
    horizon_s: float,
    q_tolerance: float = 0.0,
    q_tolerance_ticks: float = 0.0,
) -> dict[str, Any]:
    """Write ``src`` with the safety layer to ``dst`` and compare the two on ``samples``:
    ``max_q_diff`` (must be 0: the layer leaves q alone) and the share of samples whose action
    the layer changed."""
    spec = add_safety(
        src, dst, horizon_s=horizon_s, q_tolerance=q_tolerance, q_tolerance_ticks=q_tolerance_ticks
    )
    rows = spec.fixed_obstacles
    diff = compare(onnx_runner(src), onnx_runner(dst), samples, spec.state, rows=rows)
    return {
        "horizon_s": float(horizon_s),
        "q_tolerance": float(q_tolerance),
        "q_tolerance_ticks": float(q_tolerance_ticks),
        "samples": diff.samples,
        "max_q_diff": diff.max_q_diff,
        "changed_actions": 1.0 - diff.identical_actions,
    }


def export_safety(
    source: str | os.PathLike[str],
    output: str | os.PathLike[str],
    *,
    horizon_s: float,
    q_tolerance: float = 0.0,
    q_tolerance_ticks: float = 0.0,
    samples: int = 1000,
    seed: int = 0,
    log: Callable[[str], None] = lambda msg: None,
) -> dict[str, Any]:
    """Add the safety layer to an exported planner file ``source`` (no checkpoint needed: how
    the bundled planners got theirs); the report of :func:`safety_report` plus the file's
    sha256, size and ``Planner.step`` latency."""
    from cdplan.runtime import Planner

    check_horizon(horizon_s)
    check_q_tolerances(q_tolerance, q_tolerance_ticks)
    if samples < 1:
        raise ValueError(f"samples: expected >= 1, got {samples}")
    spec = Planner.load(source).spec
    log(f"drawing {samples} observations (simulator + random)")
    obs = parity_samples(spec.state, samples, seed=seed)
    if spec.fixed_obstacles is not None:
        obs = [s for s in obs if _fits(s, spec.fixed_obstacles)]
    log(f"adding the safety layer ({horizon_s:g} s) to {source}")
    report = safety_report(
        source,
        output,
        obs,
        horizon_s=horizon_s,
        q_tolerance=q_tolerance,
        q_tolerance_ticks=q_tolerance_ticks,
    )
    median, p99 = step_latency_ms(output, n_obstacles=min(10, spec.fixed_obstacles or 10))
    return {
        "output": str(output),
        "source": str(source),
        "sha256": sha256_file(output),
        "bytes": Path(output).stat().st_size,
        "safety": report,
        "step_ms_n10": {"median": median, "p99": p99},
        "ok": report["max_q_diff"] == 0.0,
    }


def _fits(sample: Sample, rows: int) -> bool:
    return sample.obs.n_obstacles <= rows and all(p.n_obstacles <= rows for p in sample.past_obs)


def export_run(
    source: str | os.PathLike[str],
    output: str | os.PathLike[str],
    *,
    quantize: str | None = None,
    fixed_obstacles: int | None = None,
    samples: int = 1000,
    seed: int = 0,
    opset: int = 17,
    obstacle_range: str | float | None = None,
    predictor: str | os.PathLike[str] | None = None,
    safety_horizon_s: float | None = None,
    safety_q_tolerance: float = 0.0,
    safety_q_tolerance_ticks: float = 0.0,
    log: Callable[[str], None] = lambda msg: None,
) -> dict[str, Any]:
    """Export the trained module of ``source`` (run dir or .pt) to ``output`` and verify it.

    ``safety_horizon_s``: add the safety layer (``exporters/_safety.py``) with this horizon
    (s) after the parity check against torch (which checks the network's graph; the layer
    only re-picks ``action`` / ``velocity`` from its ``q``, see :func:`safety_report`), and
    with the goal-progress tie-break's tolerances ``safety_q_tolerance`` (in q) and
    ``safety_q_tolerance_ticks`` (in ticks of delay; 0: none; either needs the layer).

    ``obstacle_range``: the graph's obstacle range (spec ``ranges.obstacle_distance_m``): None
    (default) for none, a distance in m, or ``"auto"`` for :func:`training_obstacle_range` of
    the run's training scenario (how the bundled planners are exported).

    ``predictor``: an ``.npz`` of :func:`cdplan.train.predictor.save_predictor`; the graph's
    look-ahead then moves the obstacles with that learned model instead of at constant
    velocity (states with an observation lag 1 only). Recorded in the spec's provenance
    (``lookahead``: kind, the file's sha256 and the model's config). None (default): the
    look-ahead the run was trained with (``TrainConfig.lookahead_predictor``: the model kept in
    ``model.pt``; otherwise constant velocity); ``"constant-velocity"`` forces constant velocity.

    With ``quantize="int8"`` the int8 graph is written beside ``output`` as ``<stem>.int8.onnx``
    and compared with the float graph. Returns the report (also what ``cdplan export`` prints).
    """
    from cdplan.train import load_decision_module

    if quantize not in (None, "int8"):
        raise ValueError(f"quantize: expected None or 'int8', got {quantize!r}")
    if samples < 1:
        raise ValueError(f"samples: expected >= 1, got {samples}")
    if (
        obstacle_range is not None
        and obstacle_range != "auto"
        and not (
            isinstance(obstacle_range, (int, float))
            and not isinstance(obstacle_range, bool)
            and math.isfinite(obstacle_range)
            and obstacle_range > 0
        )
    ):
        raise ValueError(
            f"obstacle_range: expected None, 'auto' or a distance > 0 m, got {obstacle_range!r}"
        )
    if safety_horizon_s is not None:
        check_horizon(safety_horizon_s)
    tolerances = check_q_tolerances(safety_q_tolerance, safety_q_tolerance_ticks)
    for name, tol in zip(
        ("safety_q_tolerance", "safety_q_tolerance_ticks"), tolerances, strict=True
    ):
        if tol > 0 and safety_horizon_s is None:
            raise ValueError(f"{name}: the tie-break is part of the safety layer; give a horizon")
    checkpoint = resolve_checkpoint(source)
    log(f"loading {checkpoint}")
    module = load_decision_module(checkpoint)
    lookahead: dict[str, Any] = {"kind": "constant-velocity"}
    if predictor is None and module.predictor is not None:  # trained with a learned look-ahead
        from cdplan.train.checkpoint import load_payload

        lookahead = {
            "kind": "learned",
            "predictor": "as trained (model.pt)",
            "predictor_sha256": load_payload(checkpoint)["predictor"]["sha256"],
            "config": module.predictor.config(),
        }
    elif predictor == CONSTANT_VELOCITY:
        module.set_predictor(None)
    elif predictor is not None:
        from cdplan.train.predictor import load_predictor

        model = load_predictor(predictor)
        module.set_predictor(model)
        lookahead = {
            "kind": "learned",
            "predictor": str(predictor),
            "predictor_sha256": sha256_file(predictor),
            "config": model.config(),
        }
    output = Path(output)
    log(f"exporting to {output}")
    training = training_metadata(checkpoint)
    spec = export_onnx(
        module,
        output,
        metadata={
            "training": training,
            "checkpoint": str(checkpoint),
            # recorded when asked for, or when the run was trained with a learned look-ahead
            **(
                {"provenance": {"lookahead": lookahead}}
                if predictor is not None or lookahead["kind"] == "learned"
                else {}
            ),
            "goal_range_m": training_goal_range(training),
            "obstacle_range_m": (
                training_obstacle_range(training) if obstacle_range == "auto" else obstacle_range
            ),
        },
        opset=opset,
        fixed_obstacles=fixed_obstacles,
    )
    report: dict[str, Any] = {
        "output": str(output),
        "sha256": sha256_file(output),
        "bytes": output.stat().st_size,
        "backbone": spec.backbone,
        "state": spec.state_name,
        "inputs": list(spec.input_names),
        "fixed_obstacles": fixed_obstacles,
        "goal_range_m": spec.goal_range_m,
        "obstacle_range_m": spec.obstacle_range_m,
        "lookahead": lookahead,
        "source_checkpoint": str(checkpoint),
        "source_checkpoint_sha256": spec.provenance["source_checkpoint_sha256"],
    }
    log(f"drawing {samples} parity observations (simulator + random)")
    obs = parity_samples(module.spec, samples, seed=seed)
    if fixed_obstacles is not None:
        obs = [s for s in obs if _fits(s, fixed_obstacles)]
    log("checking parity against torch")
    parity = verify_parity(module, output, obs, rows=fixed_obstacles)
    report["parity"] = parity.to_dict()
    if safety_horizon_s is not None:
        log(f"adding the safety layer ({safety_horizon_s:g} s)")
        plain = output.with_name(output.name + ".plain.tmp")
        output.replace(plain)
        try:
            report["safety"] = safety_report(
                plain,
                output,
                obs,
                horizon_s=safety_horizon_s,
                q_tolerance=safety_q_tolerance,
                q_tolerance_ticks=safety_q_tolerance_ticks,
            )
        finally:
            plain.unlink(missing_ok=True)
        report["sha256"], report["bytes"] = sha256_file(output), output.stat().st_size
    median, p99 = step_latency_ms(output, n_obstacles=min(10, fixed_obstacles or 10))
    report["step_ms_n10"] = {"median": median, "p99": p99}
    if quantize == "int8":
        qpath = output.with_name(output.stem + ".int8.onnx")
        log(f"quantizing to {qpath}")
        quantize_int8(output, qpath)
        agree = compare(
            onnx_runner(output), onnx_runner(qpath), obs, module.spec, rows=fixed_obstacles
        )
        q_median, q_p99 = step_latency_ms(qpath, n_obstacles=min(10, fixed_obstacles or 10))
        report["int8"] = {
            "output": str(qpath),
            "sha256": sha256_file(qpath),
            "bytes": qpath.stat().st_size,
            "against_float": agree.to_dict(),
            "step_ms_n10": {"median": q_median, "p99": q_p99},
            "speedup": median / q_median,
        }
    report["ok"] = bool(parity.ok)
    return report
