"""Benchmark ``Planner.step`` against torch eager and a CrowdNav-style per-action loop.

Measures, in one run and on one thread each:

* ``Planner.step`` latency (median, p99) for n = 0, 1, 5, 10, 20, 50 obstacles (the ONNX graph
  plus the runtime's validation and packing: what a robot pays per tick);
* the same decision by the torch ``DecisionModule`` in eager mode (batch of one robot);
* a CrowdNav-style ``predict``: for each of the 81 actions, propagate in Python, compute the
  reward in Python and run one batch-of-1 forward of the value network (81 forwards);
* ``step_batch`` throughput (decisions per second) for several robot counts at n = 10;
* with ``--baseline OLD.onnx``: the same ``Planner.step`` through another graph (e.g. an
  earlier export of the same run), timed interleaved call by call with the main graph so both
  see the same machine load, and the speed-up ratio;
* with ``--baseline-rev REV`` (and nothing else): the same graph through the runtime package
  ``cdplan/runtime`` of git revision REV (``git archive`` into a temp dir, imported under
  another module name) against the working tree's runtime, interleaved call by call, for
  ``--n`` obstacle counts (default 10), in ``--rounds`` rounds: the median of both and of their
  per-round ratio (old / new: > 1 = the new runtime is faster).

Usage::

    python tools/bench_planner.py                       # bundled cd-lstm-rl + its trained run
    python tools/bench_planner.py --run runs/NAME --model model.onnx --json bench.json
    python tools/bench_planner.py --baseline old.onnx     # new graph vs old, side by side
    python tools/bench_planner.py --baseline-rev 8a23b93 # this runtime vs that revision's

The torch module comes from ``--run`` (a run dir or .pt; default: the causal paper run when it
exists, else an untrained module: speed does not depend on the weights). The ONNX graph is
``--model`` (default: the bundled ``cd-lstm-rl`` when installed, else an export of the module).
Numbers are wall-clock on a shared machine: read medians, and ratios from the same run.
"""

from __future__ import annotations

import argparse
import importlib.util
import io
import json
import math
import re
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

import numpy as np

N_OBSTACLES = (0, 1, 5, 10, 20, 50)
BATCHES = (1, 8, 32, 128)
DEFAULT_RUN = Path("runs/paper-lstm-rl-causal-s0")


def _times(fn, repeats: int, warmup: int = 20) -> np.ndarray:
    for _ in range(warmup):
        fn()
    out = np.empty(repeats)
    for i in range(repeats):
        t0 = time.perf_counter()
        fn()
        out[i] = time.perf_counter() - t0
    return out * 1e3  # ms


def _times_pair(fa, fb, repeats: int, warmup: int = 20) -> tuple[np.ndarray, np.ndarray]:
    """Times of ``fa`` and ``fb`` called alternately (the same load for both), ms."""
    for _ in range(warmup):
        fa()
        fb()
    out = np.empty((2, repeats))
    for i in range(repeats):
        t0 = time.perf_counter()
        fa()
        t1 = time.perf_counter()
        fb()
        out[:, i] = (t1 - t0, time.perf_counter() - t1)
    return out[0] * 1e3, out[1] * 1e3


def _stats(t: np.ndarray) -> dict[str, float]:
    return {"median": float(np.median(t)), "p99": float(np.percentile(t, 99))}


def crowdnav_style_predict(module, robot, obstacles, mask):
    """CrowdNav ``MultiHumanRL.predict`` structure: a Python loop over the 81 actions, each with
    Python-side propagation and reward and one batch-of-1 value-network forward."""
    import torch

    from cdplan.runtime import ROBOT_RADIUS, ROBOT_V_PREF, action_set, discount

    r = robot[0].numpy().astype(np.float64)
    obs = obstacles[0].numpy().astype(np.float64)
    dt, v_pref, radius = module.dt, float(r[ROBOT_V_PREF]), float(r[ROBOT_RADIUS])
    gamma = discount(module.gamma, dt, v_pref)
    rc = module.reward
    obs_next = obs.copy()
    obs_next[:, 0:2] += obs[:, 2:4] * dt
    pad = torch.zeros(1, 1, 5)
    cur = (robot, torch.cat([obstacles, pad], dim=1), torch.cat([mask, torch.zeros(1, 1)], dim=1))
    nxt_obst = torch.cat([torch.as_tensor(obs_next, dtype=torch.float32)[None], pad], dim=1)
    best, best_q = 0, -math.inf
    for i, v in enumerate(action_set(v_pref)):
        p = r[0:2] + v * dt
        reward = 0.0  # CrowdNav's compute_reward: loop over humans
        d_min = math.inf
        for o in obs_next:
            d = math.hypot(p[0] - o[0], p[1] - o[1]) - radius - o[4]
            d_min = min(d_min, d)
        if d_min < 0:
            reward = rc.collision_penalty
        elif math.hypot(p[0] - r[4], p[1] - r[5]) < radius:
            reward = rc.success_reward
        elif d_min < rc.discomfort_dist:
            reward = (d_min - rc.discomfort_dist) * rc.discomfort_factor * dt
        robot_next = torch.tensor(
            [[p[0], p[1], v[0], v[1], r[4], r[5], v_pref, radius]], dtype=torch.float32
        )
        states, actions = [], []
        for k in module.spec.state_lags:
            states.append((robot_next, nxt_obst, cur[2]) if k == 0 else cur)
        for _ in module.spec.action_lags:
            actions.append(torch.tensor([list(v)], dtype=torch.float32))
        with torch.no_grad():
            value = float(module.value(states, actions, [list(range(len(states)))]))
        q = reward + gamma * value
        if q > best_q:
            best, best_q = i, q
    return best


def lstm_floor_ms(n: int, repeats: int, *, hidden: int = 50, features: int = 14) -> float:
    """Median ms of onnxruntime's LSTM op alone at the decision graph's shape for n obstacles:
    81 candidate next states + the current state = 82 sequences of max(n, 1) rows (the
    always-masked pad row is dropped before the LSTM unless it is the only row)."""
    import onnxruntime as ort
    from onnx import TensorProto, helper

    rng = np.random.default_rng(0)
    w = helper.make_tensor(
        "W",
        TensorProto.FLOAT,
        [1, 4 * hidden, features],
        rng.normal(0, 0.1, 4 * hidden * features).astype(np.float32),
    )
    r = helper.make_tensor(
        "R",
        TensorProto.FLOAT,
        [1, 4 * hidden, hidden],
        rng.normal(0, 0.1, 4 * hidden * hidden).astype(np.float32),
    )
    b = helper.make_tensor(
        "B", TensorProto.FLOAT, [1, 8 * hidden], np.zeros(8 * hidden, np.float32)
    )
    node = helper.make_node("LSTM", ["x", "W", "R", "B"], ["", "h"], hidden_size=hidden)
    graph = helper.make_graph(
        [node],
        "lstm",
        [helper.make_tensor_value_info("x", TensorProto.FLOAT, ["seq", "batch", features])],
        [helper.make_tensor_value_info("h", TensorProto.FLOAT, [1, "batch", hidden])],
        initializer=[w, r, b],
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    so = ort.SessionOptions()
    so.intra_op_num_threads = 1
    so.inter_op_num_threads = 1
    sess = ort.InferenceSession(model.SerializeToString(), so, providers=["CPUExecutionProvider"])
    x = rng.normal(0, 1, (max(n, 1), 82, features)).astype(np.float32)
    return float(np.median(_times(lambda: sess.run(None, {"x": x}), repeats)))


def runtime_at_revision(rev: str, into: Path):
    """Import ``cdplan/runtime`` of git revision ``rev`` as a separate package (its own module
    name, so it lives beside the working tree's ``cdplan.runtime``). The runtime imports only
    its own modules relatively, numpy and onnxruntime, so the archived package runs as is."""
    tar = subprocess.run(
        ["git", "archive", rev, "cdplan/runtime"], capture_output=True, check=True
    ).stdout
    with tarfile.open(fileobj=io.BytesIO(tar)) as t:
        t.extractall(into, filter="data")
    name = "cdplan_runtime_at_" + re.sub(r"\W", "_", rev)
    root = into / "cdplan" / "runtime"
    spec = importlib.util.spec_from_file_location(
        name, root / "__init__.py", submodule_search_locations=[str(root)]
    )
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


#: The Observation fields of a wall-free scene (what every revision's runtime accepts).
_OBSERVATION_FIELDS = ("robot_pos", "robot_vel", "goal", "v_pref", "radius", "obstacles")


def compare_runtimes(
    rev: str, model: Path, n_values: list[int], repeats: int, rounds: int
) -> list[dict]:
    """``Planner.step`` of this runtime vs revision ``rev``'s on the same graph (see --help)."""
    from cdplan.runtime import Planner
    from exporters import latency_scene

    with tempfile.TemporaryDirectory() as tmp:
        old_rt = runtime_at_revision(rev, Path(tmp))
        new, old = Planner.load(model, threads=1), old_rt.Planner.load(model, threads=1)
        out = []
        for n in n_values:
            o = latency_scene(n, seed=n)
            # each runtime gets its own validated Observation (the classes differ), built from
            # the fields every revision's Observation.create takes
            o_old = old_rt.Observation.create(**{k: getattr(o, k) for k in _OBSERVATION_FIELDS})
            assert new.step(o).action == old.step(o_old).action
            t_new, t_old, ratios = [], [], []
            for _ in range(rounds):
                a, b = _times_pair(lambda o=o: new.step(o), lambda o=o_old: old.step(o), repeats)
                t_new.append(np.median(a))
                t_old.append(np.median(b))
                ratios.append(t_old[-1] / t_new[-1])
            row = {
                "n": n,
                "new_ms": float(np.median(t_new)),
                "old_ms": float(np.median(t_old)),
                "x_old": float(np.median(ratios)),
                "x_old_range": [float(min(ratios)), float(max(ratios))],
            }
            out.append(row)
            print(
                f"n = {n:>2}: this runtime {row['new_ms']:.3f} ms, {rev} {row['old_ms']:.3f} ms, "
                f"old / new {row['x_old']:.3f} (rounds {min(ratios):.3f}..{max(ratios):.3f})"
            )
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--run", default=None, help="run dir or .pt of the torch module")
    ap.add_argument("--model", default=None, help=".onnx graph for Planner (default: bundled)")
    ap.add_argument("--repeats", type=int, default=400, help="timed calls per point (default 400)")
    ap.add_argument(
        "--crowdnav-repeats", type=int, default=15, help="CrowdNav-loop calls per point"
    )
    ap.add_argument(
        "--baseline",
        default=None,
        help="another .onnx graph to time beside --model, interleaved call by call "
        "(e.g. an earlier export); adds its median and the speed-up per n",
    )
    ap.add_argument(
        "--baseline-rev",
        default=None,
        help="git revision whose cdplan/runtime to time against this one on the same graph "
        "(only that comparison runs)",
    )
    ap.add_argument("--n", type=int, nargs="+", default=[10], help="with --baseline-rev")
    ap.add_argument("--rounds", type=int, default=5, help="with --baseline-rev (default 5)")
    ap.add_argument("--json", default=None, help="write the results as JSON here")
    args = ap.parse_args(argv)
    if args.baseline_rev is not None:
        from cdplan.files import atomic_write_json
        from cdplan.runtime import bundled_model_path

        model = Path(args.model) if args.model else bundled_model_path("cd-lstm-rl")
        print(f"graph {model}; {args.rounds} rounds x {args.repeats} interleaved calls; 1 thread")
        rows = compare_runtimes(args.baseline_rev, model, args.n, args.repeats, args.rounds)
        if args.json:
            result = {"model": str(model), "baseline_rev": args.baseline_rev, "runtime": rows}
            atomic_write_json(args.json, result)
        return 0

    import torch

    from cdplan.runtime import Planner, bundled_model_path
    from cdplan.train import DecisionModule, load_decision_module
    from exporters import export_onnx, latency_scene

    torch.set_num_threads(1)
    torch.set_num_interop_threads(1)
    run = args.run or (DEFAULT_RUN if DEFAULT_RUN.exists() else None)
    if run is not None:
        module, module_src = load_decision_module(run), str(run)
    else:
        torch.manual_seed(0)
        module, module_src = DecisionModule(backbone="lstm-rl", state="causal"), "untrained"
    module.eval()
    tmp = tempfile.TemporaryDirectory()
    if args.model:
        model = Path(args.model)
    elif bundled_model_path("cd-lstm-rl").is_file():
        model = bundled_model_path("cd-lstm-rl")
    else:
        model = Path(tmp.name) / "bench.onnx"
        export_onnx(module, model)
    planner = Planner.load(model, threads=1)
    baseline = Planner.load(args.baseline, threads=1) if args.baseline else None
    if baseline is not None:
        print(f"baseline graph: {args.baseline} (timed interleaved with the planner graph)")
    print(f"planner graph: {model}\ntorch module: {module_src} ({module.backbone}, {module.state})")
    print(f"repeats {args.repeats} (CrowdNav loop {args.crowdnav_repeats}); one thread each\n")

    rows = []
    header = (
        f"{'n':>3} | {'Planner.step ms':>18} | {'torch eager ms':>16} | "
        f"{'CrowdNav loop ms':>16} | {'x eager':>7} | {'x CrowdNav':>10}"
        + (f" | {'baseline ms':>11} | {'x baseline':>10}" if baseline else "")
    )
    print(header)
    print("-" * len(header))
    for n in N_OBSTACLES:
        obs = latency_scene(n, seed=n)
        t_base = None
        if baseline is None:
            t_plan = _times(lambda obs=obs: planner.step(obs), args.repeats)
        else:
            t_plan, t_base = _times_pair(
                lambda obs=obs: planner.step(obs), lambda obs=obs: baseline.step(obs), args.repeats
            )
        robot = torch.as_tensor(obs.robot_vector()[None], dtype=torch.float32)
        obst = torch.as_tensor(obs.obstacles[None], dtype=torch.float32).reshape(1, n, 5)
        mask = torch.ones(1, n)
        with torch.no_grad():
            t_torch = _times(
                lambda r=robot, o=obst, m=mask: module(r, o, m),
                max(50, args.repeats // 4),
                warmup=5,
            )
        t_crowd = _times(
            lambda r=robot, o=obst, m=mask: crowdnav_style_predict(module, r, o, m),
            args.crowdnav_repeats,
            warmup=2,
        )
        p, e, c = _stats(t_plan), _stats(t_torch), _stats(t_crowd)
        rows.append(
            {
                "n": n,
                "planner": p,
                "torch_eager": e,
                "crowdnav_loop": c,
                "x_eager": e["median"] / p["median"],
                "x_crowdnav": c["median"] / p["median"],
            }
        )
        line = (
            f"{n:>3} | {p['median']:7.3f} (p99 {p['p99']:6.3f}) | {e['median']:16.3f} | "
            f"{c['median']:16.2f} | {rows[-1]['x_eager']:7.1f} | {rows[-1]['x_crowdnav']:10.0f}"
        )
        if t_base is not None:
            b = _stats(t_base)
            rows[-1]["baseline"] = b
            rows[-1]["x_baseline"] = b["median"] / p["median"]
            line += f" | {b['median']:11.3f} | {rows[-1]['x_baseline']:10.2f}"
        print(line)

    print("\nstep_batch throughput at n = 10 (one session.run per call)")
    batch_rows = []
    for b in BATCHES:
        obs = [latency_scene(10, seed=100 + i) for i in range(b)]
        planner.reset()
        t = _times(
            lambda obs=obs: planner.step_batch(obs),
            max(20, args.repeats // max(1, b // 4)),
            warmup=5,
        )
        med = float(np.median(t))
        batch_rows.append({"robots": b, "median_ms": med, "decisions_per_s": b / med * 1e3})
        print(f"  {b:>4} robots: {med:8.3f} ms per call, {b / med * 1e3:9.0f} decisions/s")

    print("\nwhat limits it: onnxruntime's LSTM op alone at the graph's shape (82 x max(n, 1))")
    floor_rows = []
    for n in N_OBSTACLES:
        f = lstm_floor_ms(n, args.repeats)
        p = next(r for r in rows if r["n"] == n)["planner"]["median"]
        floor_rows.append({"n": n, "lstm_ms": f, "rest_ms": p - f})
        print(f"  n = {n:>2}: LSTM op {f:6.3f} ms, rest of the graph + runtime {p - f:6.3f} ms")

    ten = next(r for r in rows if r["n"] == 10)
    print(
        f"\nn = 10: Planner.step median {ten['planner']['median']:.3f} ms (target <= 0.35), "
        f"{ten['x_crowdnav']:.0f}x the CrowdNav-style loop (target >= 30x), "
        f"{ten['x_eager']:.1f}x torch eager"
    )
    if args.json:
        from cdplan.files import atomic_write

        result = {
            "model": str(model),
            "baseline": args.baseline,
            "module": module_src,
            "latency": rows,
            "step_batch": batch_rows,
            "lstm_floor": floor_rows,
        }
        atomic_write(args.json, json.dumps(result, indent=2) + "\n")
    tmp.cleanup()
    return 0


if __name__ == "__main__":
    sys.exit(main())
