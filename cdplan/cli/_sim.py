"""``cdplan sim``: run a baseline robot policy over a seeded case set and report the metrics."""

from __future__ import annotations

import argparse
import time

from cdplan.files import atomic_write_json

from ._checks import check_options, check_output_file
from ._options import add_run_report_options


def parse_obstacles(text: str) -> int | tuple[int, int]:
    """``"5"`` -> 5, ``"1-10"`` -> (1, 10); raises ValueError otherwise."""
    from cdplan.sim.cases import parse_obstacle_count

    return parse_obstacle_count(text)


HELP = "run a baseline policy (ORCA, straight-to-goal) over seeded test cases"
DESCRIPTION = (
    "Run a baseline robot policy in the CrowdNav-compatible simulator over a "
    "seeded case set and print success / collision / timeout rates, nav time and reward."
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--policy", choices=["orca", "straight"], default="orca")
    from cdplan._scenarios import SCENARIOS  # the registry; dependency-free

    p.add_argument("--scenario", choices=SCENARIOS, default=SCENARIOS[0])
    p.add_argument(
        "--obstacles", default="5", help="obstacle count (5) or inclusive range (1-10); default 5"
    )
    p.add_argument("--cases", type=int, default=500, help="number of cases (default 500)")
    p.add_argument("--split", choices=["train", "val", "test"], default="test")
    p.add_argument("--seed", type=int, default=0, help="case-set seed (default 0)")
    p.add_argument(
        "--safety-space", type=float, default=0.0, help="ORCA robot safety space in m (default 0)"
    )
    p.add_argument("--robot-visible", action="store_true", help="obstacles see and avoid the robot")
    p.add_argument(
        "--attack-prob",
        type=float,
        default=0.0,
        help="position attack: probability P_D per tick (default 0: no attack)",
    )
    p.add_argument(
        "--attack-delta", type=float, default=0.0, help="position attack: delta in m (default 0)"
    )
    add_run_report_options(p, json_help="write results (and episodes) here")


def run(args: argparse.Namespace) -> int:
    check_output_file(args.json, flag="--json")
    obstacles = parse_obstacles(args.obstacles)
    check_options(args, minimums={"--cases": 1, "--seed": 0})

    from rich.console import Console
    from rich.table import Table

    from cdplan.sim import Attack, make_cases, make_policy, run_episodes, summarize

    attack = None
    if args.attack_prob > 0.0:
        attack = Attack(args.attack_prob, args.attack_delta)
    policy = make_policy(args.policy, safety_space=args.safety_space)
    cases = make_cases(args.scenario, args.cases, obstacles, args.split, args.seed)
    env_kwargs = {
        "scenario": args.scenario,
        "obstacles": obstacles,
        "robot_visible": bool(args.robot_visible),
    }
    t0 = time.perf_counter()
    records = run_episodes(
        policy,
        cases,
        env_kwargs=env_kwargs,
        attack=attack,
        attack_seed=args.seed,
        progress=not args.no_progress,
        description=f"{args.policy} {args.scenario} {args.obstacles}",
    )
    wall = time.perf_counter() - t0
    summary = summarize(records)
    settings = {
        "policy": args.policy,
        "scenario": args.scenario,
        "obstacles": list(obstacles) if isinstance(obstacles, tuple) else obstacles,
        "cases": args.cases,
        "split": args.split,
        "seed": args.seed,
        "safety_space": args.safety_space,
        "robot_visible": bool(args.robot_visible),
        "attack": None if attack is None else {"p_d": attack.p_d, "delta": attack.delta},
    }

    console = Console()
    table = Table(
        title=f"cdplan sim: {args.policy}, {args.scenario}, {args.obstacles} obstacles",
        min_width=56,
    )
    table.add_column("metric")
    table.add_column("value", justify="right")
    table.add_row("cases", str(summary["cases"]))
    table.add_row("success rate", f"{summary['success_rate']:.3f}")
    table.add_row("collision rate", f"{summary['collision_rate']:.3f}")
    table.add_row("timeout rate", f"{summary['timeout_rate']:.3f}")
    nav = summary["nav_time"]
    table.add_row("nav time (s)", "-" if nav is None else f"{nav:.2f}")
    table.add_row("reward", f"{summary['reward']:.4f}")
    table.add_row("wall time (s)", f"{wall:.1f}")
    console.print(table)

    if args.json is not None:
        out = dict(summary)
        out["settings"] = settings
        out["wall_time_s"] = wall
        out["episodes"] = [r.to_dict() for r in records]
        atomic_write_json(args.json, out)
        console.print(f"wrote {args.json}")
    return 0
