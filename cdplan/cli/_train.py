"""``cdplan train``: imitation warm start + RL training of a decision module.

Every :class:`cdplan.train.TrainConfig` field is an option (``--rl-episodes`` for
``rl_episodes``), generated from the field's help and choices by
:mod:`cdplan.cli._dataclass_args`; unset options take the preset's value. The config module is
torch-free, so ``--help``, argument and config errors never import torch.
"""

from __future__ import annotations

import argparse
from typing import Any

from ._checks import check_output_dir
from ._dataclass_args import DataclassOptions, arg_type, format_value

#: The preset of a ``cdplan train`` without ``--preset``.
DEFAULT_PRESET = "fast"


def _options() -> DataclassOptions[Any]:
    import dataclasses

    from cdplan.train.config import PRESETS, TrainConfig, parse_mix

    # the help shows the default preset's values, and the paper's beside those it changes
    paper = {f.name: f.default for f in dataclasses.fields(TrainConfig)}
    shown = {
        name: f"{format_value(value)}; paper: {format_value(paper[name])}"
        for name, value in PRESETS[DEFAULT_PRESET].items()
    }
    # arg_type: argparse would drop parse_mix's message otherwise
    return DataclassOptions(
        TrainConfig,
        options={"scenario_mix": {"type": arg_type(parse_mix)}},
        default_text=shown,
    )


HELP = "train a decision module (ORCA imitation, then RL)"
DESCRIPTION = (
    "Train a planner: ORCA imitation warm start, then value-based RL "
    "(paper Algorithm 1). Writes log.csv, checkpoint.pt, model.pt and summary.json to "
    "--out. See docs/training.md."
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    from cdplan.train.config import PRESETS

    p.add_argument(
        "--preset",
        default=DEFAULT_PRESET,
        choices=list(PRESETS),
        help="fast: minutes, 4500 episodes with Adam, 12 SGD batches per episode, stored "
        "timeouts and a learning rate annealed over 2500 of them (docs/training.md); paper: "
        "N_e 2000 (section 6.1, Algorithm 1); long: paper continued to 4000 episodes; "
        "crowdnav: 10000 episodes; smoke: seconds; mix: fast's settings with 8000 episodes on "
        "the scenario mix; mix-smoke: smoke on a small mix "
        f"(default: {DEFAULT_PRESET})",
    )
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
    _options().add_to(
        p.add_argument_group(
            "config (an option not given takes the --preset's value; the defaults shown are "
            f"the {DEFAULT_PRESET} preset's, with the paper's where they differ)"
        )
    )


def run(args: argparse.Namespace) -> int:
    import json

    from cdplan.train.config import PRESETS

    options = _options()
    check_output_dir(args.out, flag="--out")
    if args.extend_from is not None:
        if args.resume:
            raise ValueError(
                "--extend-from: starts a new run directory; resume a killed extension with "
                "--resume and its options (--rl-episodes N --epsilon-decay D, in its summary)"
            )
        if "rl_episodes" not in options.given(args):
            raise ValueError("--extend-from: expected --rl-episodes (the new total), got none")
        from cdplan.train import extend

        cfg = extend(args.extend_from, args.out, args.rl_episodes)
    else:
        cfg = options.build(args, base=PRESETS[args.preset])
    from cdplan.train import train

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
