"""The causal question (docs/reproduction.md, "The causal question"): how much a planner's
decisions depend on v_{t-1}, the previous action.

    python tools/causal_sensitivity.py [MODEL ...] [--episodes 100] [--obstacles 1-10]
        [--seed 0] [--json OUT]

MODEL: a bundled planner name or an ``.onnx`` path (default: both bundled planners). Each model
runs ``--episodes`` seeded circle-crossing test cases (split ``test``, :func:`cdplan.sim.
make_cases`) with the runtime :class:`~cdplan.runtime.Planner`; at every tick where it decides
(not at the goal) the same tick is also evaluated, on the planner's session directly, with the
*action-lag inputs* perturbed:

* v_{t-1} is the robot's current velocity, the ``robot`` row's velocity columns
  (:data:`~cdplan.runtime.ROBOT_VEL`; in the paper's causal state action lag 1 of the valued
  C_{t+1|a} is the candidate itself, and v_{t-1} enters through S_t's robot row);
* v_{t-m}, m >= 2 (state variant v5) are the ``action_lag{m-1}`` inputs.

``zeroed`` sets all of them to 0, ``reversed`` negates them. Reported per model: the share of
ticks whose action (the argmax of q) changes, with a 95 % percentile-bootstrap interval over
episodes (:func:`cdplan.eval.stats.bootstrap_ci`, the ticks of an episode resampled together).
The unperturbed evaluation is checked against the planner's own action at every tick.
"""

from __future__ import annotations

import argparse
import dataclasses
from collections.abc import Sequence
from typing import Any

import numpy as np

from cdplan.eval.stats import bootstrap_ci
from cdplan.runtime import (
    ROBOT_VEL,
    HistoryBuffer,
    Planner,
    as_observation,
    history_input_names,
    intermediate_goal,
    pack_inputs,
)
from cdplan.sim import CrowdNavEnv, make_cases, resolve_model, run_episode
from cdplan.sim.cases import parse_obstacle_count

PERTURBATIONS = ("zeroed", "reversed")
_SCALE = {"zeroed": 0.0, "reversed": -1.0}


class SensitivityProbe:
    """A policy that drives ``planner`` and, at each deciding tick, counts the perturbations
    of :data:`PERTURBATIONS` that change its action (see the module docstring)."""

    def __init__(self, planner: Planner) -> None:
        self.planner = planner
        spec = planner.spec
        self._history = HistoryBuffer.for_decisions(spec.state)
        self._action_inputs = tuple(n for n in history_input_names(spec.state) if "action" in n)
        self.ticks = 0
        self.changed = dict.fromkeys(PERTURBATIONS, 0)

    def reset(self) -> None:
        """A new episode: the planner's history and this probe's (the counts are kept)."""
        self.planner.reset()
        self._history.reset()

    def _action(self, feed: dict[str, np.ndarray]) -> int:
        return int(self.planner.session.run(["action"], feed)[0][0])

    def __call__(self, obs: Any) -> np.ndarray:
        """The planner's command (m/s, world frame); probes the tick first."""
        o = as_observation(obs)
        cmd = self.planner.step(o)
        # what the graph saw: the planner's far-goal carrot (docs/runtime.md) replaces the goal
        goal = intermediate_goal(
            o.robot_pos,
            o.goal,
            range_m=self.planner.spec.goal_range_m,
            carrot_m=self.planner.carrot_m,
        )
        if goal is not o.goal:
            o = dataclasses.replace(o, goal=goal)
        h = self._history
        h.begin(o)
        if not cmd.reached:
            spec = self.planner.spec
            feed = pack_inputs(
                spec.state,
                (o,),
                histories=(h,),
                rows=spec.fixed_obstacles,
                wall_rows=spec.wall_rows,
            )
            base = self._action(feed)
            if base != cmd.action:
                raise RuntimeError(
                    f"probe: the session's action {base} differs from the planner's {cmd.action}"
                )
            self.ticks += 1
            for name in PERTURBATIONS:
                self.changed[name] += self._action(self._perturbed(feed, _SCALE[name])) != base
        h.push(o, np.asarray(cmd.velocity, dtype=np.float64))
        return np.asarray(cmd.velocity, dtype=np.float64)

    def _perturbed(self, feed: dict[str, np.ndarray], scale: float) -> dict[str, np.ndarray]:
        out = dict(feed)
        robot = feed["robot"].copy()
        robot[:, ROBOT_VEL] *= scale
        out["robot"] = robot
        for name in self._action_inputs:
            out[name] = feed[name] * scale
        return out


def measure(model: str, *, episodes: int, obstacles: str = "1-10", seed: int = 0) -> dict[str, Any]:
    """Shares of changed actions of ``model`` over ``episodes`` test cases (module docstring):
    ``{"model", "episodes", "ticks", "zeroed": {"share", "ci95"}, "reversed": {...}}``."""
    if episodes < 1:
        raise ValueError(f"episodes: expected >= 1, got {episodes}")
    ref = resolve_model(model)
    if ref.kind != "planner":
        raise ValueError(f"model: expected a planner graph, got the baseline {ref.source!r}")
    probe = SensitivityProbe(Planner.load(ref.source, threads=1))
    cases = make_cases("circle-crossing", episodes, parse_obstacle_count(obstacles), "test", seed)
    per_episode: dict[str, list[int]] = {name: [] for name in ("ticks", *PERTURBATIONS)}
    for case in cases:
        before = probe.ticks, dict(probe.changed)
        env = CrowdNavEnv(obstacles=case.n_obstacles, max_obstacles=max(case.n_obstacles, 1))
        run_episode(env, probe, case)
        per_episode["ticks"].append(probe.ticks - before[0])
        for name in PERTURBATIONS:
            per_episode[name].append(probe.changed[name] - before[1][name])
    ticks = np.asarray(per_episode["ticks"], dtype=np.float64)
    out: dict[str, Any] = {"model": model, "episodes": episodes, "ticks": int(ticks.sum())}
    for name in PERTURBATIONS:
        changed = np.asarray(per_episode[name], dtype=np.float64)
        ci = bootstrap_ci((changed, ticks), _ratio, seed=seed)
        out[name] = {"share": float(changed.sum() / max(ticks.sum(), 1.0)), "ci95": ci}
    return out


def _ratio(changed: np.ndarray, ticks: np.ndarray, axis: int = -1) -> np.ndarray:
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.sum(changed, axis=axis) / np.sum(ticks, axis=axis)


def table(results: Sequence[dict[str, Any]]) -> str:
    """A markdown table of :func:`measure` results (shares in %)."""
    lines = [
        "| model | episodes | ticks | zeroed v_{t-1} | reversed v_{t-1} |",
        "|---|---:|---:|---|---|",
    ]
    for r in results:
        cells = []
        for name in PERTURBATIONS:
            share, ci = r[name]["share"], r[name]["ci95"]
            span = "" if ci is None else f" [{100 * ci[0]:.1f}, {100 * ci[1]:.1f}]"
            cells.append(f"{100 * share:.1f} %{span}")
        lines.append(f"| {r['model']} | {r['episodes']} | {r['ticks']} | {' | '.join(cells)} |")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("models", nargs="*", default=["cd-lstm-rl", "lstm-rl"])
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--obstacles", default="1-10")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", help="also write the results to this JSON file")
    args = parser.parse_args(argv)
    results = [
        measure(m, episodes=args.episodes, obstacles=args.obstacles, seed=args.seed)
        for m in args.models
    ]
    print(table(results))
    if args.json:
        from cdplan.files import atomic_write_json

        atomic_write_json(args.json, {"results": results}, sort_keys=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
