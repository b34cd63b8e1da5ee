"""``cdplan train``: imitation warm start + RL training of a decision module.

Every :class:`cdplan.train.TrainConfig` field is an option (``--rl-episodes`` for
``rl_episodes``); unset options take the preset's value. argparse only at module level: the
fields are listed here as plain data so ``cdplan --help`` never imports torch.
"""

from __future__ import annotations

import argparse

# (field, type, help) of TrainConfig, kept in sync by tests/train/test_train_cli.py.
_FIELDS: list[tuple[str, type, str]] = [
    ("scenario", str, "training scenario: circle-crossing or square-crossing"),
    ("obstacles_low", int, "fewest obstacles in a training episode (drawn per episode)"),
    ("obstacles_high", int, "most obstacles in a training episode (drawn per episode)"),
    ("time_step", float, "control period dt (s); also the look-ahead step"),
    ("time_limit", float, "episode time limit (s); CrowdNav times out at limit - 1"),
    ("gamma", float, "discount per second at v_pref (q uses gamma^(dt * v_pref))"),
    ("il_episodes", int, "ORCA demonstration episodes for the imitation warm start"),
    ("il_epochs", int, "passes over the demonstration set"),
    ("il_lr", float, "imitation learning rate (SGD)"),
    ("il_safety_space", float, "ORCA demonstrator's safety space (m), robot invisible"),
    (
        "demo_targets",
        str,
        "demonstration transitions in the replay memory: mc (kept, their Monte-Carlo returns "
        "as targets, as CrowdNav), td (kept, bootstrapped like RL transitions) or none (not "
        "kept: the RL memory starts empty)",
    ),
    (
        "timeout_episodes",
        str,
        "timed-out RL episodes: drop (Algorithm 1 line 19 stores only collided or reached "
        "episodes) or store (kept, their last transition bootstrapped, not terminal)",
    ),
    ("rl_episodes", int, "RL episodes N_e"),
    ("rl_lr", float, "RL learning rate (SGD)"),
    ("momentum", float, "SGD momentum (imitation and RL)"),
    ("batch_size", int, "transitions per SGD batch"),
    ("batches_per_episode", int, "SGD batches after each episode (run per group of episodes)"),
    ("replay_capacity", int, "replay memory capacity (transitions)"),
    ("target_update", int, "copy the online net to the target net every this many episodes"),
    ("epsilon_start", float, "exploration probability at the first RL episode"),
    ("epsilon_end", float, "exploration probability after the decay"),
    ("epsilon_decay", float, "fraction of rl_episodes over which epsilon decays linearly"),
    ("parallel_envs", int, "episodes stepped together in lockstep (batched decisions)"),
    ("val_every", int, "validate every this many RL episodes (and always at the end)"),
    ("val_cases", int, "periodic validation cases (split 'val', disjoint from test cases)"),
    ("final_val_cases", int, "validation cases of the final validation (summary.json)"),
    ("checkpoint_every", int, "write a checkpoint every this many RL episodes"),
    ("torch_threads", int, "torch intra-op threads (this box has 2 shared cores)"),
]


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "train",
        help="train a decision module (ORCA imitation, then RL)",
        description="Train a planner: ORCA imitation warm start, then value-based RL "
        "(paper Algorithm 1). Writes log.csv, checkpoint.pt, model.pt and summary.json to "
        "--out. See docs/training.md.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument(
        "--backbone",
        default="lstm-rl",
        choices=["lstm-rl", "sarl", "crit-lstm"],
        help="value-network backbone",
    )
    p.add_argument(
        "--state",
        default="causal",
        choices=["noncausal", "causal", "v1", "v2", "v3", "v4", "v5", "v6"],
        help="state variant: noncausal {S_t}; causal {S_t, S_t-1, v_t-1}; v1..v6 as Table 7",
    )
    p.add_argument(
        "--preset",
        default="paper",
        choices=["paper", "long", "crowdnav", "smoke"],
        help="paper: N_e 2000 (section 6.1); long: paper continued to 4000 episodes; "
        "crowdnav: 10000 episodes; smoke: seconds",
    )
    p.add_argument("--seed", type=int, default=0, help="training seed (init, exploration, cases)")
    p.add_argument("--out", required=True, help="run directory (created; e.g. runs/NAME)")
    p.add_argument(
        "--resume",
        action="store_true",
        help="continue the run in --out from its last checkpoint (same options required)",
    )
    p.add_argument(
        "--extend-from",
        metavar="RUN",
        default=None,
        help="start --out from the finished run RUN and continue it to --rl-episodes episodes "
        "with the same exploration schedule (the config is RUN's; other options are ignored)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar (for logs)")
    g = p.add_argument_group("config overrides (default: the preset's value)")
    for name, typ, doc in _FIELDS:
        g.add_argument(f"--{name.replace('_', '-')}", dest=name, type=typ, default=None, help=doc)


def run(args: argparse.Namespace) -> int:
    import json

    from cdplan.train import extend, preset, train

    overrides = {n: getattr(args, n) for n, _, _ in _FIELDS if getattr(args, n) is not None}
    if args.extend_from is not None:
        if args.resume:
            raise ValueError(
                "--extend-from: starts a new run directory; resume a killed extension with "
                "--resume and its options (--rl-episodes N --epsilon-decay D, in its summary)"
            )
        if args.rl_episodes is None:
            raise ValueError("--extend-from: expected --rl-episodes (the new total), got none")
        cfg = extend(args.extend_from, args.out, args.rl_episodes)
    else:
        cfg = preset(
            args.preset, backbone=args.backbone, state=args.state, seed=args.seed, **overrides
        )
    resume = args.resume or args.extend_from is not None
    summary = train(cfg, args.out, resume=resume, progress=not args.no_progress)
    val = summary["validation"]
    print(
        json.dumps(
            {
                "out": str(args.out),
                "wall_time_s": round(summary["wall_time_s"], 1),
                "validation": {
                    k: val[k]
                    for k in (
                        "cases",
                        "success_rate",
                        "collision_rate",
                        "timeout_rate",
                        "nav_time",
                        "reward",
                    )
                },
            },
            indent=2,
        )
    )
    return 0
