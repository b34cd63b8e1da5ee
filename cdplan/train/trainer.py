"""Algorithm 1: ORCA imitation warm start, then value-based RL with replay and a target net.

:func:`train` runs (or resumes) one training run into ``out_dir``:

* ``log.csv``: one row per imitation epoch, per group of RL episodes and per validation
  (columns: :data:`CSV_COLUMNS`, documented in docs/training.md);
* ``checkpoint.pt``: the whole state every ``checkpoint_every`` episodes (atomic);
* ``model.pt``: the trained decision module (what the exporter loads), at the end; with
  ``weight_average_episodes`` its averaged weights, and ``model-last.pt`` the last ones;
* ``summary.json``: config, seeds, wall time, validation metrics, at the end.

Choices where the paper is silent (see docs/design-decisions.md, "Trainer"): actions come from
the *online* network (CrowdNav's explorer; the paper's line 12 names the target net);
episodes run in lockstep groups of ``parallel_envs`` and the group's
``len(group) * batches_per_episode`` SGD batches run after the group ends; the target net is
refreshed at the end of the group in which a multiple of ``target_update`` episodes is reached;
demonstration transitions stay in the replay memory with their Monte-Carlo returns as fixed
targets (as in CrowdNav, whose imitation samples keep their values in memory during RL;
``demo_targets="td"`` bootstraps them like RL transitions instead, ``"none"`` leaves them out
of the memory).
"""

from __future__ import annotations

import contextlib
import copy
import csv
import functools
import io
import math
import time
from collections import deque
from pathlib import Path
from typing import Any

import numpy as np
import torch

from cdplan.files import atomic_write, atomic_write_json, sha256_file
from cdplan.runtime import DEFAULT_REWARD, RewardConstants, discount

from .backbones import LSTMEncoder
from .causal import CausalArrays
from .checkpoint import (
    CHECKPOINT_NAME,
    FORMAT_VERSION,
    MODEL_NAME,
    load_payload,
    model_payload,
    save_torch_atomic,
)
from .config import ICARL_GROUPS, SPEED_ONLY_FIELDS, TrainConfig
from .decision import DecisionModule
from .features import ROW_FEATURE_DIM, RPART_V_PREF
from .mix import training_cases
from .replay import ReplayMemory, prepare_raw, prepared_value_input, stack_raw
from .rollout import EpisodeResult, make_envs, run_group
from .session import episode_setup
from .workers import EpisodeWorkers, episode_blocks, run_block

CSV_COLUMNS: tuple[str, ...] = (
    "phase",
    "episode",
    "wall_time",
    "epsilon",
    "episodes",
    "success_rate",
    "collision_rate",
    "timeout_rate",
    "nav_time",
    "reward",
    "recent_success",
    "recent_collision",
    "loss",
    "memory",
    "target_updates",
)
_OUTCOME_CODES = {"success": 0, "collision": 1, "timeout": 2}
_RECENT = 100
#: Demonstrations are stepped in rounds of this many lockstep groups (the progress bar's steps;
#: each round is spread over the episode workers).
_DEMO_ROUND = 25
SUMMARY_NAME = "summary.json"
LOG_NAME = "log.csv"
#: The last online weights beside an averaged ``model.pt`` (``weight_average_episodes``).
LAST_MODEL_NAME = "model-last.pt"


def discounted_returns(rewards: list[float], dt: float, v_pref: float, gamma: float) -> np.ndarray:
    """Monte-Carlo targets: value_t = sum_{j >= t} gamma^((j - t) * dt * v_pref) * r_j."""
    g = discount(gamma, dt, v_pref)
    out = np.zeros(len(rewards), dtype=np.float64)
    acc = 0.0
    for t in range(len(rewards) - 1, -1, -1):
        acc = rewards[t] + g * acc
        out[t] = acc
    return out


def episode_metrics(results: list[EpisodeResult], dt: float, gamma: float) -> dict[str, Any]:
    """Rates, nav time (mean over successes) and mean discounted reward (docs/simulator.md)."""
    from cdplan.sim import discounted_return, summarize

    records = [
        {
            "outcome": r.outcome,
            "time": r.time,
            "reward": discounted_return(r.rewards, dt, r.v_pref, gamma),
        }
        for r in results
    ]
    return summarize(records)


class _Run:
    """State of one training run (everything a checkpoint holds)."""

    def __init__(self, cfg: TrainConfig, out_dir: Path, progress: bool) -> None:
        check_autocast_supported(cfg)
        self.cfg = cfg
        self.out = out_dir
        self.progress = progress
        torch.manual_seed(cfg.seed)
        self.module = DecisionModule(
            backbone=cfg.backbone,
            state=cfg.state,
            dt=cfg.time_step,
            gamma=cfg.gamma,
            reward=reward_constants(cfg),
            wall_rows=cfg.wall_rows,
        )
        #: sha256 of cfg.lookahead_predictor's file ("" for constant velocity); a resumed run
        #: must find the same file
        self.predictor_sha256 = ""
        if cfg.lookahead_predictor:
            from .predictor import load_predictor

            self.module.set_predictor(load_predictor(cfg.lookahead_predictor))
            self.predictor_sha256 = sha256_file(cfg.lookahead_predictor)
        self.module.eval()
        self.value = self.module.value
        #: the module's decision in onnxruntime for the episodes (``onnx_rollouts``), or None;
        #: the LSTM packed (``lstm_packing``) before the target net is copied from it
        self.session = episode_setup(self.module, cfg, threads=torch.get_num_threads())
        #: worker processes of demonstrations and validations (``episode_workers`` > 1),
        #: started by the first use
        self.workers: EpisodeWorkers | None = None
        self.target = copy.deepcopy(self.value)
        self.gen = torch.Generator().manual_seed(cfg.seed)
        spec = self.module.spec
        self.memory = ReplayMemory(
            capacity=cfg.replay_capacity,
            n_state_lags=len(spec.state_lags),
            n_action_lags=len(spec.action_lags),
            max_obstacles=cfg.max_obstacles,
            track_order=cfg.orea_drop > 0,
        )
        #: prepared encoder inputs put padding rows first with is_pad = 1 (the LSTMs) or keep
        #: the input order with the mask as column 14 (SARL): how OREA and iCaRL read them
        self.pad_first = isinstance(self.value.encoder, LSTMEncoder)
        if cfg.optimizer == "adam":
            # the fused CPU kernel: Adam's update in one pass over each tensor, ~11 % less per
            # SGD step here (docs/training.md, "Training faster on AVX2"); same algorithm
            self.optimizer = torch.optim.Adam(self.value.parameters(), lr=cfg.rl_lr, fused=True)
        else:
            self.optimizer = torch.optim.SGD(
                self.value.parameters(), lr=cfg.rl_lr, momentum=cfg.momentum
            )
        #: the running average of the online weights (``weight_average_episodes``), one tensor
        #: per value-network parameter; None until the RL phase starts, or without averaging
        self.average: list[torch.Tensor] | None = None
        self.phase = "il"
        self.episode = 0  # RL episodes done
        self.target_updates = 0
        self.recent: deque[int] = deque(maxlen=_RECENT)
        self.elapsed = 0.0  # wall time of earlier sessions (s)
        self.il_demos = {"episodes": 0, "stored": 0, "success": 0, "collision": 0, "timeout": 0}
        self.val_history: list[dict[str, Any]] = []
        self.rows: list[dict[str, Any]] = []
        self._t0 = time.perf_counter()
        self.envs = make_envs(cfg, cfg.parallel_envs)

    # -- bookkeeping ---------------------------------------------------------------------------
    def wall(self) -> float:
        return self.elapsed + (time.perf_counter() - self._t0)

    def log(self, row: dict[str, Any]) -> None:
        full = {c: row.get(c, "") for c in CSV_COLUMNS}
        full["wall_time"] = round(self.wall(), 3)
        self.rows.append(full)
        buf = io.StringIO()
        w = csv.DictWriter(buf, fieldnames=CSV_COLUMNS, lineterminator="\n")
        w.writeheader()
        w.writerows(self.rows)
        atomic_write(self.out / LOG_NAME, buf.getvalue())

    def cases(self, start: int, n: int) -> list:
        return training_cases(self.cfg, "train", start, n)

    def state_dict(self) -> dict[str, Any]:
        return {
            "format": FORMAT_VERSION,
            "kind": "cdplan.checkpoint",
            "module": self.module.config(),
            "config": self.cfg.to_dict(),
            "phase": self.phase,
            "episode": self.episode,
            "target_updates": self.target_updates,
            "value_state": self.value.state_dict(),
            "target_state": self.target.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "replay": self.memory.state_dict(),
            "rng": {"generator": self.gen.get_state(), "torch": torch.get_rng_state()},
            "recent": torch.tensor(list(self.recent), dtype=torch.int64),
            "elapsed": self.wall(),
            "il_demos": dict(self.il_demos),
            "val_history": list(self.val_history),
            "rows": [dict(r) for r in self.rows],
            "predictor_sha256": self.predictor_sha256,
            "average": None if self.average is None else [a.clone() for a in self.average],
        }

    def load_state_dict(self, d: dict[str, Any]) -> None:
        saved_sha = d.get("predictor_sha256", "")  # absent in checkpoints before the option
        if saved_sha != self.predictor_sha256:
            raise ValueError(
                f"resume: lookahead_predictor {self.cfg.lookahead_predictor!r} is not the file "
                f"the run was trained with (sha256 {self.predictor_sha256[:12] or 'none'}, "
                f"checkpoint {saved_sha[:12] or 'none'})"
            )
        self.phase = d["phase"]
        self.episode = int(d["episode"])
        self.target_updates = int(d["target_updates"])
        self.value.load_state_dict(d["value_state"])
        self.target.load_state_dict(d["target_state"])
        self.optimizer.load_state_dict(d["optimizer"])
        self.memory.load_state_dict(d["replay"])
        self.gen.set_state(d["rng"]["generator"])
        torch.set_rng_state(d["rng"]["torch"])
        self.recent = deque((int(x) for x in d["recent"]), maxlen=_RECENT)
        self.elapsed = float(d["elapsed"])
        self._t0 = time.perf_counter()
        self.il_demos = dict(d["il_demos"])
        self.val_history = list(d["val_history"])
        self.rows = [dict(r) for r in d["rows"]]
        average = d.get("average")  # absent in checkpoints before the option
        self.average = None if average is None else [a.clone() for a in average]

    def checkpoint(self) -> None:
        save_torch_atomic(self.out / CHECKPOINT_NAME, self.state_dict())

    # -- optimisation ----------------------------------------------------------------------------
    def sgd_step(
        self,
        prep: dict[str, torch.Tensor],
        target: torch.Tensor,
        optimizer,
        *,
        rex: tuple[float, torch.Tensor] | None = None,
    ) -> float:
        """One SGD step of V on prepared causal states (MSE to ``target``); the forward pass
        under bf16 autocast with ``autocast_bf16`` (the loss in float32 either way).
        ``rex``: ``(weight, obstacle counts [B])`` adds ``weight *`` :func:`rex_penalty`."""
        with sgd_autocast(self.cfg.autocast_bf16):
            pred = self.value.evaluate(*prepared_value_input(prep))
        if rex is None:
            loss = torch.nn.functional.mse_loss(pred.float(), target)
        else:
            sq = (pred.float() - target) ** 2
            loss = sq.mean() + rex[0] * rex_penalty(sq, rex[1])
        optimizer.zero_grad(set_to_none=False)
        loss.backward()
        optimizer.step()
        self.value.reapply_constraints()
        return float(loss.detach())

    def table8(self, b: dict[str, torch.Tensor], episodes: int) -> tuple | None:
        """Paper Table 8's baselines on a sampled RL batch ``b`` (after ``episodes`` RL
        episodes): OREA replaces ``b["x"]`` by its obstacle-dropped copy (the online input
        only; the targets are computed before); iCaRL returns :meth:`sgd_step`'s ``rex``
        (None when its weight is 0, so the default loss is computed exactly as before)."""
        cfg = self.cfg
        rex = None
        w = cfg.icarl_weight_at(episodes)
        if w > 0:  # environments by the real obstacles of the first lag, before any drop
            rex = (w, real_rows(b["x"][:, 0], pad_first=self.pad_first).sum(-1))
        if cfg.orea_drop > 0:
            n, m = b["order"].shape[0], b["order"].shape[-1]
            drop = torch.rand(n, m, generator=self.gen) < cfg.orea_drop
            b["x"] = orea_drop_rows(b["x"], b["order"], drop, pad_first=self.pad_first)
        return rex

    def td_rewards(self, r: EpisodeResult) -> list[float]:
        """The rewards the value is trained on: the simulator's (the paper's) plus, with
        ``progress_kappa`` > 0, the progress term of :meth:`RewardConstants.progress` (the
        same term the look-ahead adds). The log's ``reward`` column stays the paper's."""
        reward = self.module.reward
        if reward.progress_kappa == 0:
            return r.rewards
        g = discount(self.cfg.gamma, self.cfg.time_step, r.v_pref)
        d = r.goal_distances
        return [x + reward.progress(d[t], d[t + 1], g) for t, x in enumerate(r.rewards)]

    def start_average(self) -> None:
        """Start the weight average (``weight_average_episodes``) at the online weights."""
        if self.cfg.weight_average_episodes > 0:
            self.average = [p.detach().clone() for p in self.value.parameters()]

    def update_average(self, n: int) -> None:
        """Move the average towards the online weights after a group of ``n`` RL episodes."""
        if self.average is None:
            return
        alpha = min(1.0, n / self.cfg.weight_average_episodes)
        with torch.no_grad():
            for a, p in zip(self.average, self.value.parameters(), strict=True):
                a.lerp_(p, alpha)

    @contextlib.contextmanager
    def averaged_weights(self):
        """The online network holds the averaged weights inside the block (in place, so the
        onnxruntime session and the workers' payloads read them), its own weights again after
        it; nothing changes without an average."""
        if self.average is None:
            yield
            return
        params = list(self.value.parameters())
        own = [p.detach().clone() for p in params]
        with torch.no_grad():
            for p, a in zip(params, self.average, strict=True):
                p.copy_(a)
        try:
            yield
        finally:
            with torch.no_grad():
                for p, w in zip(params, own, strict=True):
                    p.copy_(w)

    def refresh_all_targets(self) -> None:
        self.target.eval()
        self.memory.refresh_targets(self.target)

    # -- phases ------------------------------------------------------------------------------------
    def imitation(self, bar) -> None:
        cfg = self.cfg
        k = cfg.parallel_envs
        ds_states: list[CausalArrays] = []
        ds_values: list[np.ndarray] = []
        task = bar.add_task("ORCA demos", total=cfg.il_episodes) if bar else None
        # demonstrations are cases 0 .. il_episodes - 1 of split 'train' (self.cases)
        for start in range(0, cfg.il_episodes, k * _DEMO_ROUND):
            n = min(k * _DEMO_ROUND, cfg.il_episodes - start)
            results = self.episodes("train", start, n)
            for r in results:
                self.il_demos["episodes"] += 1
                self.il_demos[r.outcome] += 1
                if not r.terminal:
                    continue
                self.il_demos["stored"] += 1
                rewards = self.td_rewards(r)
                mc = discounted_returns(rewards, cfg.time_step, r.v_pref, cfg.gamma)
                ds_states.extend(r.states[:-1])
                ds_values.append(mc)
                # target values of these slots are filled in by refresh_all_targets below
                if cfg.demo_targets != "none":
                    fixed = mc if cfg.demo_targets == "mc" else None
                    self.memory.push_episode(r.states, rewards, True, self.value, fixed)
            if bar:
                bar.advance(task, n)
        if ds_states and cfg.il_epochs > 0:
            prep = prepare_raw(self.value, stack_raw(ds_states))
            values = torch.from_numpy(np.concatenate(ds_values).astype(np.float32))
            opt = torch.optim.SGD(self.value.parameters(), lr=cfg.il_lr, momentum=cfg.momentum)
            n = values.numel()
            task = bar.add_task("imitation epochs", total=cfg.il_epochs) if bar else None
            for epoch in range(cfg.il_epochs):
                perm = torch.randperm(n, generator=self.gen)
                losses = []
                for s in range(0, n, cfg.batch_size):
                    idx = perm[s : s + cfg.batch_size]
                    batch = {f: v.index_select(0, idx) for f, v in prep.items()}
                    losses.append(self.sgd_step(batch, values[idx], opt))
                self.log(
                    {
                        "phase": "il",
                        "episode": epoch + 1,
                        "episodes": self.il_demos["episodes"],
                        "loss": float(np.mean(losses)),
                        "memory": len(self.memory),
                    }
                )
                if bar:
                    bar.update(task, advance=1, description=f"imitation loss {np.mean(losses):.4f}")
        self.target.load_state_dict(self.value.state_dict())
        self.refresh_all_targets()
        self.start_average()
        if cfg.val_cases > 0:
            self.validate(cfg.val_cases)  # the imitation-only policy, logged as episode 0
        self.phase = "rl"
        self.checkpoint()

    def episodes(
        self,
        split: str,
        start: int,
        n: int,
        *,
        module: DecisionModule | None = None,
        epsilons: list[float] | None = None,
    ) -> list[EpisodeResult]:
        """Episodes on cases ``start .. start + n - 1`` of ``split``, in case order: greedy
        episodes of ``module``, ORCA demonstrations with None, or with ``epsilons`` (one per
        case) the online module's RL episodes of one group, each exploring from its own stream;
        spread over ``episode_workers`` processes (:mod:`cdplan.train.workers`) in blocks of
        whole lockstep groups (single episodes for an RL group), each the episodes one
        process runs."""
        cfg = self.cfg
        if epsilons is not None:
            module = self.module
        group = 1 if epsilons is not None else cfg.parallel_envs
        blocks = [
            (start + lo, start + hi) for lo, hi in episode_blocks(n, group, cfg.episode_workers)
        ]
        others = None
        if len(blocks) > 1:
            if self.workers is None:
                self.workers = EpisodeWorkers(cfg, cfg.episode_workers)
            payload = None if module is None else model_payload(module, None)
            eps = None
            if epsilons is not None:
                eps = [epsilons[lo - start : hi - start] for lo, hi in blocks[1:]]
            others = self.workers.run(split, blocks[1:], payload, eps)
        results: list[EpisodeResult] = []
        if blocks:
            lo, hi = blocks[0]
            session = self.session if module is not None else None
            own = None if epsilons is None else epsilons[: hi - lo]
            results = run_block(
                cfg, self.envs, split, lo, hi, module=module, session=session, epsilons=own
            )
        if others is not None:
            results += others()
        return results

    def validate(self, n_cases: int) -> dict[str, Any]:
        """Greedy episodes on the first ``n_cases`` validation cases of the delivered weights
        (the average with ``weight_average_episodes``); logs a ``val`` row."""
        cfg = self.cfg
        with self.averaged_weights():
            results = self.episodes("val", 0, n_cases, module=self.module)
        m = episode_metrics(results, cfg.time_step, cfg.gamma)
        m["episode"] = self.episode
        self.val_history.append(m)
        self.log(
            {
                "phase": "val",
                "episode": self.episode,
                "episodes": m["cases"],
                "success_rate": m["success_rate"],
                "collision_rate": m["collision_rate"],
                "timeout_rate": m["timeout_rate"],
                "nav_time": m["nav_time"] if m["nav_time"] is not None else "",
                "reward": m["reward"],
            }
        )
        return m

    def rl(self, bar, stop_after: int | None) -> bool:
        """RL episodes from ``self.episode``; returns False when stopped by ``stop_after``."""
        cfg = self.cfg
        k = cfg.parallel_envs
        task = bar.add_task("RL", total=cfg.rl_episodes, completed=self.episode) if bar else None
        while self.episode < cfg.rl_episodes:
            e0 = self.episode
            n = min(k, cfg.rl_episodes - e0)
            eps = [cfg.epsilon(e0 + i) for i in range(n)]
            if cfg.exploration_seeding == "episode":  # its own streams: spread over workers
                results = self.episodes("train", cfg.il_episodes + e0, n, epsilons=eps)
            else:
                results = run_group(
                    self.envs,
                    self.cases(cfg.il_episodes + e0, n),
                    range(cfg.il_episodes + e0, cfg.il_episodes + e0 + n),
                    cfg,
                    module=self.module,
                    epsilons=eps,
                    generator=self.gen,
                    oracle=cfg.oracle_lookahead,
                    session=self.session,
                )
            for r in results:
                self.recent.append(_OUTCOME_CODES[r.outcome])
                if r.terminal or cfg.timeout_episodes == "store":
                    idx = self.memory.push_episode(
                        r.states, self.td_rewards(r), r.terminal, self.value
                    )
                    if idx is not None:
                        self.target.eval()
                        self.memory.refresh_targets(self.target, idx)
            losses = []
            if cfg.rl_lr_final != 1.0:  # the paper's constant rate is never re-set
                for group in self.optimizer.param_groups:
                    group["lr"] = cfg.rl_lr_at(e0)
            if len(self.memory) > 0:
                for _ in range(n * cfg.batches_per_episode):
                    b = self.memory.sample(cfg.batch_size, self.gen)
                    v_pref = b["rpart"][:, 0, RPART_V_PREF]  # of the first state lag
                    g = torch.as_tensor(discount(cfg.gamma, cfg.time_step, v_pref))
                    if cfg.n_step == 1:  # Algorithm 1's target, computed as it always was
                        y = b["reward"] + (1.0 - b["done"]) * g * b["target_value"]
                    else:
                        y = self.memory.n_step_targets(b["index"], cfg.n_step, g)
                    y = torch.where(b["fixed"] > 0.5, b["fixed_value"], y)
                    losses.append(self.sgd_step(b, y, self.optimizer, rex=self.table8(b, e0)))
            self.update_average(n)
            self.episode = e0 + n
            if self.episode // cfg.target_update > e0 // cfg.target_update:
                self.target.load_state_dict(self.value.state_dict())
                self.target_updates += 1
                self.refresh_all_targets()
            m = episode_metrics(results, cfg.time_step, cfg.gamma)
            recent = list(self.recent)
            row = {
                "phase": "rl",
                "episode": self.episode,
                "epsilon": round(eps[-1], 6),
                "episodes": n,
                "success_rate": m["success_rate"],
                "collision_rate": m["collision_rate"],
                "timeout_rate": m["timeout_rate"],
                "nav_time": m["nav_time"] if m["nav_time"] is not None else "",
                "reward": m["reward"],
                "recent_success": recent.count(0) / len(recent),
                "recent_collision": recent.count(1) / len(recent),
                "loss": float(np.mean(losses)) if losses else "",
                "memory": len(self.memory),
                "target_updates": self.target_updates,
            }
            self.log(row)
            if bar:
                bar.update(
                    task,
                    completed=self.episode,
                    description=(
                        f"RL eps {eps[-1]:.2f} succ {row['recent_success']:.2f} "
                        f"coll {row['recent_collision']:.2f} loss {row['loss'] or math.nan:.4f}"
                    ),
                )
            if (
                self.episode < cfg.rl_episodes
                and self.episode // cfg.val_every > e0 // cfg.val_every
            ):
                self.validate(cfg.val_cases)
            if self.episode // cfg.checkpoint_every > e0 // cfg.checkpoint_every:
                self.checkpoint()
                if stop_after is not None and self.episode >= stop_after:
                    return False
        return True


def real_rows(x: torch.Tensor, *, pad_first: bool) -> torch.Tensor:
    """Bool [..., N]: the real (unmasked) obstacle rows of prepared encoder inputs [..., N, 14]
    (column 14 is ``is_pad`` for the LSTMs, ``pad_first``, and the mask for SARL)."""
    flag = x[..., ROW_FEATURE_DIM]
    return flag < 0.5 if pad_first else flag > 0.5


def orea_drop_rows(
    x: torch.Tensor, order: torch.Tensor, drop: torch.Tensor, *, pad_first: bool
) -> torch.Tensor:
    """OREA: prepared inputs ``x`` [B, L, N, 14] with the obstacles ``drop`` [B, N] (bool, raw
    obstacle index) removed from every state lag, as if they were never observed.

    ``order`` [B, L, N]: the raw index of each prepared row (:func:`replay.sort_orders`).
    A dropped real row becomes a padding row (features 0; ``is_pad`` 1 for the LSTMs, mask 0
    for SARL); padding rows stay as they are. For the LSTMs the rows are then stably re-sorted
    padding first, which keeps the exact-padding property (cdplan.train.backbones): the
    encoding equals that of the sequence without the dropped obstacles.
    """
    hit = torch.gather(drop, 1, order.flatten(1)).view_as(order) & real_rows(x, pad_first=pad_first)
    pad = torch.zeros(x.shape[-1], dtype=x.dtype)
    if pad_first:
        pad[ROW_FEATURE_DIM] = 1.0
    out = torch.where(hit.unsqueeze(-1), pad, x)
    if pad_first:
        key = (~real_rows(out, pad_first=True)).to(torch.int8)
        perm = torch.argsort(key, dim=-1, descending=True, stable=True)
        out = torch.gather(out, 2, perm.unsqueeze(-1).expand_as(out))
    return out


def rex_penalty(
    sq_err: torch.Tensor, counts: torch.Tensor, bounds: tuple[int, ...] = ICARL_GROUPS
) -> torch.Tensor:
    """V-REx's penalty: the (population) variance of the per-environment mean of ``sq_err``
    [B] over the environments present in the batch; environment of a row = its obstacle
    count ``counts`` [B] bucketed by ``bounds`` (upper bounds, inclusive: 0-3, 4-6, 7+).
    0 when fewer than two environments are present."""
    env = torch.bucketize(counts.to(torch.float32), torch.tensor(bounds, dtype=torch.float32))
    means = [sq_err[env == e].mean() for e in range(len(bounds) + 1) if bool((env == e).any())]
    if len(means) < 2:
        return sq_err.sum() * 0.0
    return torch.stack(means).var(unbiased=False)


def reward_constants(cfg: TrainConfig) -> RewardConstants:
    """The look-ahead's reward constants of a run: the paper's, with ``cfg.progress_kappa``."""
    if cfg.progress_kappa == 0:
        return DEFAULT_REWARD
    return RewardConstants(progress_kappa=cfg.progress_kappa)


@functools.cache
def bf16_lstm_supported() -> bool:
    """Whether this CPU runs an LSTM under bf16 autocast: oneDNN has no bf16 LSTM primitive
    for CPUs without native bf16 (AVX512-BF16 or AMX), e.g. AVX2-only ones, and raises a
    ``RuntimeError`` about a "primitive descriptor" there. Probed once with a tiny LSTM."""
    lstm = torch.nn.LSTM(2, 2, batch_first=True)
    try:
        with torch.no_grad(), torch.autocast("cpu", dtype=torch.bfloat16):
            lstm(torch.zeros(1, 1, 2))
    except RuntimeError:
        return False
    return True


def check_autocast_supported(cfg: TrainConfig) -> None:
    """``ValueError`` when ``cfg.autocast_bf16`` asks for a bf16 LSTM this CPU cannot run."""
    if cfg.autocast_bf16 and cfg.backbone != "sarl" and not bf16_lstm_supported():
        raise ValueError(
            f"autocast_bf16: this CPU cannot run the {cfg.backbone} LSTM in bf16 (oneDNN needs "
            f"native bf16, AVX512-BF16 or AMX; torch reports CPU capability "
            f"{torch.backends.cpu.get_cpu_capability()}); train without --autocast-bf16"
        )


def sgd_autocast(enabled: bool):
    """bf16 autocast on the CPU, or nothing at all (not a disabled autocast: bit-identical)."""
    if not enabled:
        return contextlib.nullcontext()
    return torch.autocast("cpu", dtype=torch.bfloat16)


def _progress(enabled: bool):
    if not enabled:
        return None
    from .._progress import progress_bar

    return progress_bar()


def extend(src_dir: str | Path, out_dir: str | Path, rl_episodes: int) -> TrainConfig:
    """Start ``out_dir`` from the finished run in ``src_dir``, to be continued to ``rl_episodes``.

    Copies the source's final checkpoint with its config :meth:`~TrainConfig.extended` (same
    exploration schedule) and returns that config; ``train(config, out_dir, resume=True)``
    then runs the remaining episodes. The result equals an unbroken run of the extended config
    (tested), so a 2000-episode ``paper`` run extended to 4000 is a ``long``-preset run.
    """
    src, out = Path(src_dir), Path(out_dir)
    ckpt_path = src / CHECKPOINT_NAME
    if not ckpt_path.is_file():
        raise ValueError(f"extend: no {CHECKPOINT_NAME} in run directory {src}")
    saved = load_payload(ckpt_path, what="extend")
    cfg = TrainConfig.from_dict(saved["config"])
    if saved["episode"] != cfg.rl_episodes or not (src / SUMMARY_NAME).is_file():
        raise ValueError(
            f"extend: {src} is not a finished run (episode {saved['episode']} of "
            f"{cfg.rl_episodes}); resume it first"
        )
    new = cfg.extended(rl_episodes)
    if (out / CHECKPOINT_NAME).exists() or (out / SUMMARY_NAME).exists():
        raise ValueError(f"out: {out} already holds a run; use another directory")
    out.mkdir(parents=True, exist_ok=True)
    saved["config"] = new.to_dict()
    save_torch_atomic(out / CHECKPOINT_NAME, saved)
    return new


def train(
    config: TrainConfig,
    out_dir: str | Path,
    resume: bool = False,
    *,
    progress: bool = False,
    stop_after: int | None = None,
) -> dict[str, Any]:
    """Run (or with ``resume`` continue) a training run in ``out_dir``; returns the summary.

    ``stop_after``: stop right after the checkpoint written at or past this RL episode, as a
    kill would (for time-boxed sessions and the resume test); no model or summary is written
    then. A resumed run produces the same weights, log and metrics as an unbroken one. Its
    config must equal the checkpoint's except for ``SPEED_ONLY_FIELDS``, which it may switch
    (the run then continues with the new value; the same function, other float sums).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    ckpt_path = out / CHECKPOINT_NAME
    saved = None
    if resume and ckpt_path.is_file():
        saved = load_payload(ckpt_path, what="resume")
        stored = TrainConfig.from_dict(saved["config"]).to_dict()
        asked = config.to_dict()
        # A speed-only field (e.g. lstm_packing, whose fast default changed) may differ: the
        # resumed run trains the same function, within float summation order.
        diff = sorted(k for k, v in stored.items() if asked[k] != v and k not in SPEED_ONLY_FIELDS)
        if diff:
            raise ValueError(
                f"resume: config differs from the checkpoint's in {diff}; "
                "resume with the same options"
            )
    elif not resume and (ckpt_path.exists() or (out / SUMMARY_NAME).exists()):
        raise ValueError(
            f"out: {out} already holds a run; pass resume=True (--resume) or use another directory"
        )
    prev_threads = torch.get_num_threads()
    torch.set_num_threads(config.torch_threads)
    try:
        run = _Run(config, out, progress)
        if saved is not None:
            run.load_state_dict(saved)
        bar = _progress(progress)
        if bar:
            bar.start()
        try:
            if run.phase == "il":
                run.imitation(bar)
            finished = run.rl(bar, stop_after)
            if not finished:
                return {"stopped_at": run.episode}
            final = run.validate(config.final_val_cases)
        finally:
            if bar:
                bar.stop()
            if run.workers is not None:
                run.workers.close()

        def save_model(name: str) -> None:
            payload = model_payload(
                run.module, config.to_dict(), predictor_sha256=run.predictor_sha256
            )
            save_torch_atomic(out / name, payload)

        files = {"model": MODEL_NAME, "checkpoint": CHECKPOINT_NAME, "log": LOG_NAME}
        with run.averaged_weights():
            save_model(MODEL_NAME)
        if run.average is not None:
            save_model(LAST_MODEL_NAME)
            files["last_weights"] = LAST_MODEL_NAME
        run.checkpoint()
        summary = {
            "config": config.to_dict(),
            "module": run.module.config(),
            "seeds": {
                "training": config.seed,
                "cases": {
                    "split": "train",
                    "seed": config.seed,
                    "demonstrations": [0, config.il_episodes],
                    "rl": [config.il_episodes, config.il_episodes + config.rl_episodes],
                },
                "validation": {
                    "split": "val",
                    "seed": config.seed,
                    "cases": config.val_cases,
                    "final_cases": config.final_val_cases,
                },
            },
            "wall_time_s": run.wall(),
            "episodes": run.episode,
            "target_updates": run.target_updates,
            "memory": len(run.memory),
            "demonstrations": run.il_demos,
            "validation": final,
            "validation_history": run.val_history,
            "weights": "average" if run.average is not None else "last",
            "files": files,
        }
        atomic_write_json(out / SUMMARY_NAME, summary, sort_keys=True)
        return summary
    finally:
        torch.set_num_threads(prev_threads)
