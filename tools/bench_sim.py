"""Simulator speed: env step latency (10 obstacles) and the 500-case ORCA run's wall time.

    python tools/bench_sim.py [--steps 5000] [--cases 500] [--json PATH]

Step latency is ``CrowdNavEnv.step`` alone (obstacle ORCA, swept collision, reward, observation;
the robot's ORCA action is computed outside the timed region), circle-crossing with 10
obstacles, episodes replayed from the test split until ``--steps`` steps were timed. The policy
call is timed separately. The run is ``cdplan sim --policy orca --scenario circle-crossing
--obstacles 5 --cases 500`` without the progress bar.
"""

from __future__ import annotations

import argparse
import platform
import time

import numpy as np

from cdplan.files import atomic_write_json
from cdplan.sim import CrowdNavEnv, ORCAPolicy, make_cases, run_episodes, summarize


def bench_step(n_steps: int, n_obstacles: int = 10) -> dict[str, float]:
    env = CrowdNavEnv("circle-crossing", n_obstacles)
    policy = ORCAPolicy()
    cases = make_cases("circle-crossing", 10_000, n_obstacles, "val", 0)
    step_t: list[float] = []
    pol_t: list[float] = []
    reset_t: list[float] = []
    i = 0
    perf = time.perf_counter
    while len(step_t) < n_steps:
        t0 = perf()
        obs, _ = env.reset(options={"case": cases[i % len(cases)]})
        reset_t.append(perf() - t0)
        policy.reset()
        i += 1
        done = False
        while not done and len(step_t) < n_steps:
            t0 = perf()
            action = policy(obs)
            t1 = perf()
            obs, _r, term, trunc, _info = env.step(action)
            t2 = perf()
            pol_t.append(t1 - t0)
            step_t.append(t2 - t1)
            done = term or trunc
    s = np.array(step_t) * 1e3
    p = np.array(pol_t) * 1e3
    r = np.array(reset_t) * 1e3
    return {
        "obstacles": n_obstacles,
        "steps": len(s),
        "step_median_ms": float(np.median(s)),
        "step_p95_ms": float(np.percentile(s, 95)),
        "policy_median_ms": float(np.median(p)),
        "policy_p95_ms": float(np.percentile(p, 95)),
        "reset_median_ms": float(np.median(r)),
    }


def bench_run(n_cases: int) -> dict[str, float]:
    cases = make_cases("circle-crossing", n_cases, 5, "test", 0)
    t0 = time.perf_counter()
    records = run_episodes(ORCAPolicy(), cases, progress=False)
    wall = time.perf_counter() - t0
    s = summarize(records)
    return {
        "cases": n_cases,
        "wall_s": wall,
        "steps": int(sum(r.steps for r in records)),
        "success_rate": s["success_rate"],
        "nav_time": s["nav_time"],
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=5000)
    ap.add_argument("--cases", type=int, default=500)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    out = {
        "machine": f"{platform.processor() or platform.machine()}, "
        f"python {platform.python_version()}",
        "step": bench_step(args.steps),
        "run": bench_run(args.cases),
    }
    st, rn = out["step"], out["run"]
    print(
        f"env step, {st['obstacles']} obstacles ({st['steps']} steps): median "
        f"{st['step_median_ms']:.3f} ms, p95 {st['step_p95_ms']:.3f} ms "
        f"(aim <= 1 ms); ORCA policy call median {st['policy_median_ms']:.3f} ms, "
        f"p95 {st['policy_p95_ms']:.3f} ms; reset median {st['reset_median_ms']:.3f} ms"
    )
    print(
        f"{rn['cases']}-case ORCA run (circle-crossing, 5 obstacles): {rn['wall_s']:.2f} s wall "
        f"for {rn['steps']} steps (aim <= 60 s); success {rn['success_rate']:.3f}, "
        f"nav time {rn['nav_time']:.2f} s"
    )
    if args.json:
        atomic_write_json(args.json, out)


if __name__ == "__main__":
    main()
