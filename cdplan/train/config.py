"""Training configuration: one dataclass with documented fields, and the named presets.

Every field's ``metadata["help"]`` is its documentation (units included) and
``metadata["choices"]`` its allowed values where it has a fixed set; ``cdplan train`` generates
its options from them (:mod:`cdplan.cli._dataclass_args`). Torch-free (standard library and
:mod:`cdplan.runtime` only), so ``cdplan train --help`` and argument errors never import torch.
Presets: ``fast`` (the default, minutes: 4500 episodes with Adam, 12 SGD batches per episode,
stored timeouts, a learning rate annealed over 2500 episodes and held for the last 2000, and
per-episode exploration streams), ``paper`` (N_e = 2000, section 6.1 values), ``long``
(``paper`` continued to 4000 episodes, same exploration schedule), ``crowdnav`` (CrowdNav's
10000-episode schedule and 3000-episode imitation), ``smoke`` (seconds, for tests and CI);
``mix`` (``fast``'s settings with 8000 episodes on the scenario mix :data:`DEFAULT_MIX`) and
``mix-smoke`` (``smoke`` on :data:`SMOKE_MIX`).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

from cdplan._scenarios import SCENARIOS
from cdplan.runtime import STATE_VARIANTS, WallRows

#: The value-network backbones of :mod:`cdplan.train.backbones` (kept here, torch-free).
BACKBONES = ("lstm-rl", "sarl", "crit-lstm")
DEMO_TARGETS = ("mc", "td", "none")
TIMEOUT_EPISODES = ("drop", "store")
OPTIMIZERS = ("sgd", "adam")
EXPLORATION_SEEDINGS = ("run", "episode")
ICARL_PENALTIES = ("none", "rex")
#: iCaRL's environments: obstacle-count groups of a batch (upper bounds, inclusive; counts are
#: those of the valued state's first lag, so 0 falls in the first group and > 6 in the last).
ICARL_GROUPS = (3, 6)

#: ``scenario`` value that draws each episode's family and obstacle count from ``scenario_mix``.
MIX = "mix"
#: Config fields that change only how fast a run goes, never the function it trains (within
#: float summation order): a sweep accepts a finished cell made without them (cdplan.sweep).
SPEED_ONLY_FIELDS = ("lstm_packing", "onnx_rollouts", "episode_workers")
#: One mix entry: (scenario family, weight, fewest obstacles, most obstacles), counts inclusive.
MixEntry = tuple[str, float, int, int]
#: The ``mix`` preset's distribution (docs/training.md, "Training on the mix"; weights are
#: relative, 1.1 in all): the arena keeps half of the episodes (the paper's circle-crossing 1-10
#: alone 27 %) so it must not get worse; open, pillars, corridor and doorway teach the static
#: geometry; circle-crossing 11-20 the denser crowds; ``open`` with 0 pedestrians (9 % on its
#: own, 10 % with the 0 of ``open 0-10``) the value of empty space, without which the planners
#: drove crooked in open space (docs/training.md, "Longer mix runs"). Long routes stay out
#: (episodes too long; the far-goal carrot of docs/runtime.md serves them).
DEFAULT_MIX: tuple[MixEntry, ...] = (
    ("circle-crossing", 0.30, 1, 10),
    ("square-crossing", 0.15, 1, 10),
    ("open", 0.15, 0, 10),
    ("pillars", 0.10, 1, 10),
    ("corridor", 0.10, 1, 10),
    ("doorway", 0.10, 1, 10),
    ("circle-crossing", 0.10, 11, 20),
    ("open", 0.10, 0, 0),
)
#: :data:`DEFAULT_MIX` with small counts (the ``mix-smoke`` preset, tests).
SMOKE_MIX: tuple[MixEntry, ...] = tuple(
    (name, w, min(lo, 3), min(hi, 3)) if hi <= 10 else (name, w, 4, 5)
    for name, w, lo, hi in DEFAULT_MIX
)


def parse_mix(text: str) -> tuple[MixEntry, ...]:
    """``"circle-crossing:0.3:1-10,open:0.15:0-10"`` -> the :data:`MixEntry` tuple (each entry
    ``family:weight:low-high``; a single count ``family:weight:5`` means ``5-5``).

    Raises ``ValueError`` saying what was expected on malformed text (``cdplan train`` puts
    ``argument --scenario-mix:`` in front; the values themselves are checked by
    :class:`TrainConfig`).
    """
    out: list[MixEntry] = []
    for part in (p.strip() for p in str(text).split(",")):
        try:
            name, weight, counts = part.split(":")
            low, _, high = counts.partition("-")
            out.append((name.strip(), float(weight), int(low), int(high or low)))
        except ValueError:
            raise ValueError(
                f"expected entries like circle-crossing:0.3:1-10 separated by commas, got {part!r}"
            ) from None
    return tuple(out)


def check_mix(mix: Any) -> tuple[MixEntry, ...]:
    """Normalise ``mix`` (entries as tuples or lists, e.g. from JSON) to a tuple of
    :data:`MixEntry`; ``ValueError`` naming ``scenario_mix`` when an entry is malformed, names
    an unknown scenario, has a weight that is not finite and > 0 or counts not 0 <= low <=
    high."""
    if isinstance(mix, (str, bytes)) or not isinstance(mix, (tuple, list)):
        raise ValueError(f"scenario_mix: expected a sequence of entries, got {mix!r}")
    out: list[MixEntry] = []
    for entry in mix:
        bad = ValueError(
            f"scenario_mix: expected entries (family, weight, low, high), got {entry!r}"
        )
        if not (isinstance(entry, (tuple, list)) and len(entry) == 4):
            raise bad
        name, weight, low, high = entry
        if not (
            isinstance(name, str)
            and isinstance(weight, (int, float))
            and not isinstance(weight, bool)
            and all(isinstance(x, int) and not isinstance(x, bool) for x in (low, high))
        ):
            raise bad
        if name not in SCENARIOS:
            raise ValueError(f"scenario_mix: expected families of {list(SCENARIOS)}, got {name!r}")
        if not (math.isfinite(weight) and weight > 0):
            raise ValueError(f"scenario_mix: expected weights finite and > 0, got {weight!r}")
        if not 0 <= low <= high:
            raise ValueError(
                f"scenario_mix: expected counts 0 <= low <= high, got {low}..{high} ({name})"
            )
        out.append((name, float(weight), int(low), int(high)))
    return tuple(out)


def _f(
    default: Any,
    doc: str,
    choices: tuple[str, ...] | None = None,
    **extra: Any,
) -> Any:
    meta: dict[str, Any] = {"help": doc, **extra}
    if choices is not None:
        meta["choices"] = choices
    return field(default=default, metadata=meta)


@dataclass(frozen=True)
class TrainConfig:
    """Everything a training run depends on (stored verbatim in checkpoints and summary.json)."""

    backbone: str = _f("lstm-rl", "value-network backbone", BACKBONES)
    state: str = _f(
        "causal",
        "state variant: noncausal {S_t}; causal {S_t, S_t-1, v_t-1}; v1..v6 as paper Table 7",
        tuple(STATE_VARIANTS),
    )
    scenario: str = _f(
        "circle-crossing",
        "training scenario: circle-crossing or square-crossing, or mix (each episode's family "
        "and obstacle count drawn from --scenario-mix; the obstacle range options are ignored)",
    )
    obstacles_low: int = _f(1, "fewest obstacles in a training episode (drawn per episode)")
    obstacles_high: int = _f(10, "most obstacles in a training episode (drawn per episode)")
    seed: int = _f(0, "seed of network init, exploration, replay sampling and training cases")
    time_step: float = _f(0.25, "control period dt (s); also the look-ahead step")
    time_limit: float = _f(
        25.0,
        "episode time limit (s); CrowdNav times out at limit - 1. With scenario mix the "
        "arena families get it, the route families it plus 1.5 * route / v_pref",
    )
    gamma: float = _f(0.9, "discount per second at v_pref (q uses gamma^(dt * v_pref))")
    il_episodes: int = _f(1000, "ORCA demonstration episodes for the imitation warm start")
    il_epochs: int = _f(20, "passes over the demonstration set")
    il_lr: float = _f(0.01, "imitation learning rate (SGD)")
    il_safety_space: float = _f(0.15, "ORCA demonstrator's safety space (m), robot invisible")
    demo_targets: str = _f(
        "mc",
        "demonstration transitions in the replay memory: mc (kept, their Monte-Carlo returns "
        "as targets, as CrowdNav), td (kept, bootstrapped like RL transitions) or none (not "
        "kept: the RL memory starts empty)",
        DEMO_TARGETS,
    )
    timeout_episodes: str = _f(
        "drop",
        "timed-out RL episodes: drop (Algorithm 1 line 19 stores only collided or reached "
        "episodes) or store (kept, their last transition bootstrapped, not terminal)",
        TIMEOUT_EPISODES,
    )
    rl_episodes: int = _f(2000, "RL episodes N_e")
    rl_lr: float = _f(0.001, "RL learning rate (SGD or Adam; its start with --rl-lr-final)")
    momentum: float = _f(0.9, "SGD momentum (imitation and RL)")
    batch_size: int = _f(100, "transitions per SGD batch")
    batches_per_episode: int = _f(100, "SGD batches after each episode (run per group of episodes)")
    replay_capacity: int = _f(100_000, "replay memory capacity (transitions)")
    target_update: int = _f(50, "copy the online net to the target net every this many episodes")
    epsilon_start: float = _f(0.5, "exploration probability at the first RL episode")
    epsilon_end: float = _f(0.1, "exploration probability after the decay")
    epsilon_decay: float = _f(0.4, "fraction of rl_episodes over which epsilon decays linearly")
    exploration_seeding: str = _f(
        "run",
        "where the epsilon-greedy draws of an RL episode come from: run (the run's one "
        "generator, shared with the replay sampling, ticks of a lockstep group drawn together) "
        "or episode (each RL episode its own stream, numpy SeedSequence of the seed and the "
        "episode's case index: the same episodes however a group is spread, so with "
        "--episode-workers > 1 each group's episodes run over the workers too)",
        EXPLORATION_SEEDINGS,
    )
    parallel_envs: int = _f(8, "episodes stepped together in lockstep (batched decisions)")
    val_every: int = _f(500, "validate every this many RL episodes (and always at the end)")
    val_cases: int = _f(200, "periodic validation cases (split 'val', disjoint from test cases)")
    final_val_cases: int = _f(500, "validation cases of the final validation (summary.json)")
    episode_workers: int = _f(
        1,
        "processes that run the ORCA demonstrations and the validations, and with "
        "--exploration-seeding episode each group of RL episodes, the trainer's own included "
        "(2: one worker beside it on a 2-core machine); the same episodes either way",
    )
    checkpoint_every: int = _f(200, "write a checkpoint every this many RL episodes")
    weight_average_episodes: int = _f(
        0,
        "deliver an exponential moving average of the online network's weights, time constant "
        "this many RL episodes (after each group's SGD batches: w_avg += min(1, n / T) * "
        "(w - w_avg), n the group's episodes; started from the weights at the first RL "
        "episode): the validations run it and model.pt holds it, model-last.pt the last "
        "weights. Training itself is unchanged (the online and target nets learn as without "
        "it); 0 = the last weights (the paper)",
    )
    torch_threads: int = _f(
        1, "torch intra-op threads (1 under load, 2 on an idle 2-core machine: docs/training.md)"
    )
    # Experiments towards a faster preset (docs/training.md, "Experiments towards the fast
    # preset"); each default is Algorithm 1 / the paper, so the presets above are unchanged.
    n_step: int = _f(
        1,
        "TD target horizon n: sum_{k<n} gamma^(k dt v_pref) r_{t+k} + gamma^(n dt v_pref) "
        "V_target(C_{t+n}), cut at the episode's end (1 = Algorithm 1's one-step target)",
    )
    optimizer: str = _f(
        "sgd",
        "RL optimizer: sgd (with --momentum, the paper) or adam (lr --rl-lr, default betas); "
        "the imitation warm start always uses SGD",
        OPTIMIZERS,
    )
    rl_lr_final: float = _f(
        1.0,
        "RL learning rate at the last RL episode as a fraction of --rl-lr, annealed linearly "
        "from --rl-lr over the RL episodes (set per group of episodes); 1 = constant (the paper)",
    )
    rl_lr_anneal_episodes: int = _f(
        0,
        "RL episodes the learning-rate anneal spans, after which it stays at --rl-lr-final; "
        "0 = all of them (an extended run keeps its source's span: `cdplan train --extend-from`)",
    )
    wall_points: int = _f(
        1,
        "obstacle rows per wall segment the planner sees: its nearest point and (k - 1) / 2 "
        "points on each side along it, --wall-spacing apart (odd; 1 = the nearest point alone, "
        "every model before spec format 4; recorded in the model spec)",
    )
    wall_spacing: float = _f(0.25, "spacing (m) of a wall's rows along it, with --wall-points > 1")
    progress_kappa: float = _f(
        0.0,
        "progress term (per m, not in the paper): potential-based shaping "
        "gamma^(dt v_pref) Phi(s') - Phi(s), Phi = -kappa * d_goal, added to the TD rewards and "
        "to the look-ahead reward (recorded in the model spec); 0 = the paper's reward",
    )
    autocast_bf16: bool = _f(
        False, "run the SGD forward passes under torch.autocast('cpu', dtype=torch.bfloat16)"
    )
    lstm_packing: bool = _f(
        False,
        "LSTM backbones: skip the padding steps of every training-time LSTM pass (the same "
        "function and gradients with the work of the real rows only; the float summation order "
        "differs, so a run is not bit-identical to one without it); the exported graph is the "
        "same either way",
    )
    onnx_rollouts: bool = _f(
        False,
        "decide the episodes' actions (RL and validation) with the module's graph in "
        "onnxruntime, which reads the live weights, instead of torch eager: the same function, "
        "about 1.5x as fast per decision; the float summation order differs, so a run is not "
        "bit-identical to one without it",
    )
    oracle_lookahead: bool = _f(
        False,
        "RL episodes only: the look-ahead propagates the obstacles with their true next "
        "velocities from the simulator instead of constant velocity (validation and the "
        "exported graph keep constant velocity)",
    )
    lookahead_predictor: str = _f(
        "",
        "a learned one-step obstacle model (.npz of tools/obstacle_predictor.py) that moves the "
        "obstacles in the look-ahead of every RL episode and validation instead of constant "
        "velocity; model.pt keeps its weights, so `cdplan export` puts it in the graph. States "
        "with S_t-1 only (e.g. v6); empty = constant velocity",
    )
    # Training on the mix (docs/training.md, "Training on the mix").
    scenario_mix: tuple[MixEntry, ...] = _f(
        (),
        "with --scenario mix: entries family:weight:low-high, comma-separated (weights "
        "relative); empty = the mix preset's distribution. Must be empty for other scenarios",
        parse=parse_mix,
        metavar="FAMILY:W:LO-HI,...",
    )

    # Paper Table 8's other causal methods on the same trainer (docs/training.md, "Table 8
    # baselines: OREA and iCaRL"); each default is off, so the presets above are unchanged.
    orea_drop: float = _f(
        0.0,
        "OREA (after OREO): in each RL SGD batch every real obstacle of every sampled state is "
        "dropped from the online network's input with this probability, one independent mask "
        "per sample per batch, the same obstacle in every state lag (targets keep the full "
        "state); 0 = off",
    )
    icarl_penalty: str = _f(
        "none",
        "iCaRL invariance penalty on the RL TD loss: none, or rex (V-REx: the variance of the "
        "mean squared TD error over the batch's obstacle-count groups 0-3, 4-6, 7+)",
        ICARL_PENALTIES,
    )
    icarl_weight: float = _f(1.0, "weight of the iCaRL penalty once fully ramped in")
    icarl_warmup_episodes: int = _f(
        0, "RL episodes before the iCaRL penalty starts (weight 0 until then)"
    )
    icarl_ramp_episodes: int = _f(
        0,
        "RL episodes over which the iCaRL weight then rises linearly from 0 to --icarl-weight "
        "(0 = the full weight at once)",
    )

    def __post_init__(self) -> None:
        if self.scenario == MIX:
            object.__setattr__(self, "scenario_mix", check_mix(self.scenario_mix) or DEFAULT_MIX)
        elif self.scenario_mix:
            raise ValueError(
                f"scenario_mix: expected none unless scenario is {MIX!r}, got "
                f"{len(self.scenario_mix)} entries with scenario {self.scenario!r}"
            )
        else:
            object.__setattr__(self, "scenario_mix", ())
        if self.backbone not in BACKBONES:
            raise ValueError(f"backbone: expected one of {list(BACKBONES)}, got {self.backbone!r}")
        if self.state not in STATE_VARIANTS:
            raise ValueError(f"state: expected one of {sorted(STATE_VARIANTS)}, got {self.state!r}")
        if self.demo_targets not in DEMO_TARGETS:
            raise ValueError(
                f"demo_targets: expected 'mc', 'td' or 'none', got {self.demo_targets!r}"
            )
        if self.timeout_episodes not in TIMEOUT_EPISODES:
            raise ValueError(
                f"timeout_episodes: expected 'drop' or 'store', got {self.timeout_episodes!r}"
            )
        if not (math.isfinite(self.orea_drop) and 0 <= self.orea_drop < 1):
            raise ValueError(f"orea_drop: expected a value in [0, 1), got {self.orea_drop}")
        if self.icarl_penalty not in ICARL_PENALTIES:
            raise ValueError(f"icarl_penalty: expected 'none' or 'rex', got {self.icarl_penalty!r}")
        if not (math.isfinite(self.icarl_weight) and self.icarl_weight >= 0):
            raise ValueError(f"icarl_weight: expected a finite value >= 0, got {self.icarl_weight}")
        if self.exploration_seeding not in EXPLORATION_SEEDINGS:
            raise ValueError(
                f"exploration_seeding: expected 'run' or 'episode', got "
                f"{self.exploration_seeding!r}"
            )
        if self.optimizer not in OPTIMIZERS:
            raise ValueError(f"optimizer: expected 'sgd' or 'adam', got {self.optimizer!r}")
        if not (math.isfinite(self.rl_lr_final) and 0 <= self.rl_lr_final <= 1):
            raise ValueError(f"rl_lr_final: expected a value in [0, 1], got {self.rl_lr_final}")
        self.wall_rows  # noqa: B018 - WallRows checks wall_points and wall_spacing
        if self.lookahead_predictor:
            if self.oracle_lookahead:
                raise ValueError(
                    "lookahead_predictor: expected none with oracle_lookahead (the oracle gives "
                    "the true next velocities), got "
                    f"{self.lookahead_predictor!r}"
                )
            if 1 not in STATE_VARIANTS[self.state].history_obs_lags:
                raise ValueError(
                    f"lookahead_predictor: state {self.state!r} has no S_t-1 to predict from; "
                    "use a state with an observation lag 1, e.g. 'v6'"
                )
        if not (math.isfinite(self.progress_kappa) and self.progress_kappa >= 0):
            raise ValueError(
                f"progress_kappa: expected a finite value >= 0, got {self.progress_kappa}"
            )
        if not 0 <= self.obstacles_low <= self.obstacles_high:
            raise ValueError(
                "obstacles: expected 0 <= obstacles_low <= obstacles_high, got "
                f"{self.obstacles_low}..{self.obstacles_high}"
            )
        positive = (
            "time_step",
            "time_limit",
            "batch_size",
            "replay_capacity",
            "target_update",
            "parallel_envs",
            "episode_workers",
            "val_every",
            "checkpoint_every",
            "torch_threads",
            "n_step",
        )
        for name in positive:
            if not getattr(self, name) > 0:
                raise ValueError(f"{name}: expected > 0, got {getattr(self, name)}")
        counts = (
            "il_episodes",
            "il_epochs",
            "rl_episodes",
            "batches_per_episode",
            "val_cases",
            "final_val_cases",
            "icarl_warmup_episodes",
            "icarl_ramp_episodes",
            "rl_lr_anneal_episodes",
            "weight_average_episodes",
        )
        for name in counts:
            if getattr(self, name) < 0:
                raise ValueError(f"{name}: expected >= 0, got {getattr(self, name)}")
        for name in ("epsilon_start", "epsilon_end", "epsilon_decay"):
            if not 0 <= getattr(self, name) <= 1:
                raise ValueError(f"{name}: expected a value in [0, 1], got {getattr(self, name)}")
        if self.seed < 0:
            raise ValueError(f"seed: expected >= 0, got {self.seed}")

    @property
    def max_obstacles(self) -> int:
        """Obstacle rows of stored causal states and decision inputs (>= 1 so every obstacle
        axis is non-empty): ``obstacles_high``; with scenario mix, the most rows any entry of
        the mix fills, pedestrians + pillars + wall rows (:func:`cdplan.train.mix.mix_rows`,
        imports the simulator)."""
        if self.scenario == MIX:
            from .mix import mix_rows

            return mix_rows(self.scenario_mix, wall_points=self.wall_points)
        return max(self.obstacles_high, 1)

    @property
    def wall_rows(self) -> WallRows:
        """How the planner sees each wall (``wall_points``, ``wall_spacing``; radius 0)."""
        return WallRows(points=self.wall_points, spacing=self.wall_spacing)

    def epsilon(self, episode: int) -> float:
        """Exploration probability of RL episode ``episode`` (0-based), linear decay."""
        span = self.epsilon_decay * self.rl_episodes
        frac = 1.0 if span <= 0 else min(1.0, episode / span)
        return self.epsilon_start + (self.epsilon_end - self.epsilon_start) * frac

    def rl_lr_at(self, episode: int) -> float:
        """The RL learning rate of the SGD batches after RL episode ``episode`` (0-based, the
        group's first): ``rl_lr`` annealed linearly to ``rl_lr_final * rl_lr`` at the last
        episode of the anneal's span (``rl_lr_anneal_episodes``, or all RL episodes when 0),
        then held; exactly ``rl_lr`` throughout when ``rl_lr_final`` is 1."""
        if self.rl_lr_final == 1.0:
            return self.rl_lr
        span = self.rl_lr_anneal_episodes or self.rl_episodes
        frac = min(1.0, episode / max(1, span - 1))
        return self.rl_lr * (1.0 - (1.0 - self.rl_lr_final) * frac)

    def icarl_weight_at(self, episode: int) -> float:
        """The iCaRL penalty weight for the SGD batches after RL episode ``episode`` (episodes
        done): 0 before ``icarl_warmup_episodes``, then a linear ramp over
        ``icarl_ramp_episodes`` to ``icarl_weight``; 0 throughout when the penalty is off."""
        if self.icarl_penalty == "none" or episode < self.icarl_warmup_episodes:
            return 0.0
        if self.icarl_ramp_episodes == 0:
            return self.icarl_weight
        frac = min(1.0, (episode - self.icarl_warmup_episodes) / self.icarl_ramp_episodes)
        return self.icarl_weight * frac

    def extended(self, rl_episodes: int) -> TrainConfig:
        """This config with more RL episodes and the same exploration and learning-rate schedules.

        ``epsilon_decay`` is rescaled so that :meth:`epsilon` is unchanged for every episode
        (the decay still ends at episode ``epsilon_decay * self.rl_episodes``), and an annealed
        learning rate keeps its span (``rl_lr_anneal_episodes``), so :meth:`rl_lr_at` is
        unchanged too and then stays at the final rate: a run of the extended config equals
        this one over this one's episodes, then goes on.
        """
        if rl_episodes <= self.rl_episodes:
            raise ValueError(
                f"rl_episodes: expected more than the run's {self.rl_episodes}, got {rl_episodes}"
            )
        span = self.epsilon_decay * self.rl_episodes
        changes: dict[str, Any] = {"rl_episodes": rl_episodes, "epsilon_decay": span / rl_episodes}
        if self.rl_lr_final != 1.0 and self.rl_lr_anneal_episodes == 0:
            changes["rl_lr_anneal_episodes"] = self.rl_episodes
        return self.replace(**changes)

    def to_dict(self) -> dict[str, Any]:
        """Every field by name (JSON-ready; tuples stay tuples until serialized), except
        ``scenario_mix`` when the scenario is not mix (it is empty then), so every config
        without a mix reads exactly as before the field existed."""
        d = dataclasses.asdict(self)
        if self.scenario != MIX:
            del d["scenario_mix"]
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> TrainConfig:
        """The config :meth:`to_dict` wrote; unknown fields raise ``ValueError``, missing ones take
        the defaults.
        """
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(d) - names)
        if unknown:
            raise ValueError(f"config: unknown fields {unknown}")
        return cls(**d)

    def replace(self, **changes: Any) -> TrainConfig:
        """A copy with ``changes`` applied (validated again)."""
        return dataclasses.replace(self, **changes)


PRESETS: dict[str, dict[str, Any]] = {
    # Minutes, the default of `cdplan train` (docs/training.md, "The fast preset"): Adam, 12
    # SGD batches per episode instead of 100 (4500 x 12 = 54 000 SGD steps, paper 200 000),
    # epsilon over the same first 800 episodes, timed-out episodes stored, the learning rate
    # annealed to a tenth over 2500 episodes and held there for the last 2000 (sessions
    # 21-22: the 2500-episode fast extended to 3500 and 4500, screened on seeds 3-8), and the
    # LSTM's padding steps skipped (speed only); each RL episode explores from its own stream,
    # so each group's episodes run over the two processes, and one validation mid-run (every
    # 1250 episodes) instead of four. Every deviation from Algorithm 1 is in
    # docs/design-decisions.md, "The fast preset".
    "fast": {
        "optimizer": "adam",
        "rl_episodes": 4500,
        "epsilon_decay": 800 / 4500,
        "batches_per_episode": 12,
        "timeout_episodes": "store",
        "rl_lr_final": 0.1,
        "rl_lr_anneal_episodes": 2500,
        "checkpoint_every": 500,
        "lstm_packing": True,
        "onnx_rollouts": True,
        "episode_workers": 2,
        "exploration_seeding": "episode",
        "val_every": 1250,
    },
    # Paper section 6.1: N_e = 2000, target update 50, gamma 0.9, lr 0.001, batch 100 x 100.
    # The imitation set is smaller than CrowdNav's 3000 x 50 (see docs/training.md).
    "paper": {},
    # The paper preset continued to N_e = 4000 with the same epsilon schedule (0.5 -> 0.1 over
    # the first 800 episodes): where our paper runs reach the paper's success (docs/training.md).
    "long": {"rl_episodes": 4000, "epsilon_decay": 0.2},
    # CrowdNav's train.config: 10000 RL episodes, epsilon over 4000, 3000 x 50 imitation.
    "crowdnav": {
        "rl_episodes": 10_000,
        "il_episodes": 3000,
        "il_epochs": 50,
        "val_every": 1000,
        "val_cases": 500,
        "final_val_cases": 1000,
        "checkpoint_every": 1000,
    },
    # Seconds: a CI-sized run of the whole pipeline.
    "smoke": {
        "obstacles_low": 1,
        "obstacles_high": 3,
        "il_episodes": 8,
        "il_epochs": 2,
        "rl_episodes": 16,
        "batches_per_episode": 4,
        "batch_size": 32,
        "target_update": 8,
        "parallel_envs": 4,
        "val_every": 8,
        "val_cases": 8,
        "final_val_cases": 8,
        "checkpoint_every": 8,
        "time_limit": 12.0,
    },
}
# The scenario mix on the fast preset's settings, with 8000 episodes (epsilon still over the
# first 800): the arena families get half of them, so the arena keeps ~4000 episodes.
PRESETS["mix"] = {
    **PRESETS["fast"],
    # as the mix runs were made (before fast's per-episode exploration): the run's generator,
    # a validation every 500 episodes
    "exploration_seeding": "run",
    "val_every": 500,
    "rl_episodes": 8000,
    "epsilon_decay": 800 / 8000,
    # the anneal of 4000-episode runs, then held (as those runs extended to 8000)
    "rl_lr_anneal_episodes": 4000,
    "scenario": MIX,
    "scenario_mix": DEFAULT_MIX,
}
# Seconds, as smoke: the mix pipeline end to end (every family, small counts).
PRESETS["mix-smoke"] = {**PRESETS["smoke"], "scenario": MIX, "scenario_mix": SMOKE_MIX}


def preset(name: str, **overrides: Any) -> TrainConfig:
    """The named preset with ``overrides`` applied."""
    if name not in PRESETS:
        raise ValueError(f"preset: expected one of {sorted(PRESETS)}, got {name!r}")
    return TrainConfig(**{**PRESETS[name], **overrides})
