"""Episode worker processes (``episode_workers``): the same episodes on more cores.

Two phases of a run step many independent episodes whose results nothing reads until all are
done: the ORCA demonstrations of the imitation warm start and every validation (greedy episodes
of the current policy on the first n ``val`` cases). Each tick is mostly Python that holds one
core (the simulator step, ORCA, the input packing), so those episodes are split into
``episode_workers`` contiguous blocks of whole lockstep groups (``parallel_envs``): the trainer's
process runs the first, worker processes the others (for a validation, from the weights sent
with the call, :func:`~cdplan.train.checkpoint.model_payload`), and the results are joined in
case order. A group is the same group in either layout (same cases, same lockstep batch), so
every episode is the one a single process runs, up to the float summation order of the
workers' one thread. A group of RL episodes is spread only when each episode explores from
its own stream (``exploration_seeding="episode"``, :func:`~cdplan.train.rollout.exploration_rngs`):
then the group's episodes are split into ``episode_workers`` blocks run at the same time from
the weights of that moment, and the SGD step still follows the whole group (Algorithm 1's
order). With the run's shared generator (the paper's presets) RL groups stay in the trainer.

The workers start once per run as fresh interpreters, ``python -m cdplan.train.workers``, fed
pickled calls on stdin and answering on stdout: a fork of a process whose torch and onnxruntime
thread pools run is unsafe, and ``multiprocessing``'s spawn re-runs the caller's main script
(any script calling ``train()`` without an ``if __name__ == "__main__"`` guard). Each has one
torch thread and, with ``onnx_rollouts``, a one-thread onnxruntime session;
:meth:`EpisodeWorkers.close` ends them.
"""

from __future__ import annotations

import os
import pickle
import subprocess
import sys
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .config import TrainConfig
    from .decision import DecisionModule
    from .rollout import EpisodeResult
    from .session import SessionDecision


def episode_blocks(n_cases: int, group: int, workers: int) -> list[tuple[int, int]]:
    """Contiguous case ranges ``[(start, stop)]`` (offsets from the first case) of whole
    lockstep groups, at most ``workers`` of them, the first (the trainer's own) the largest,
    as even as whole groups allow; empty ranges are left out."""
    if n_cases < 0 or group < 1 or workers < 1:
        raise ValueError(
            f"episode_blocks: expected n_cases >= 0, group >= 1, workers >= 1; got "
            f"{n_cases}, {group}, {workers}"
        )
    groups = -(-n_cases // group)
    per, extra = divmod(groups, workers)
    blocks, g0 = [], 0
    for w in range(workers):
        g1 = g0 + per + (1 if w < extra else 0)
        lo, hi = g0 * group, min(g1 * group, n_cases)
        if hi > lo:
            blocks.append((lo, hi))
        g0 = g1
    return blocks


def run_block(
    cfg: TrainConfig,
    envs: list,
    split: str,
    start: int,
    stop: int,
    *,
    module: DecisionModule | None = None,
    session: SessionDecision | None = None,
    epsilons: Sequence[float] | None = None,
) -> list[EpisodeResult]:
    """Episodes on cases ``start .. stop - 1`` of ``split`` in lockstep groups of
    ``parallel_envs`` counted from ``start``: greedy episodes of ``module`` (a validation,
    nothing recorded), or with ``epsilons`` (one per case) its epsilon-greedy RL episodes
    (causal states recorded; each from its own stream, :func:`rollout.exploration_rngs`; the
    oracle look-ahead with ``cfg.oracle_lookahead``), or with ``module=None`` ORCA
    demonstrations (causal states recorded)."""
    from .mix import training_cases
    from .rollout import exploration_rngs, run_group

    cases = training_cases(cfg, split, start, stop - start)
    k = cfg.parallel_envs
    results: list[EpisodeResult] = []
    for s in range(0, len(cases), k):
        part = cases[s : s + k]
        indices = range(start + s, start + s + len(part))
        if module is None:
            results += run_group(envs, part, indices, cfg, demonstrator="orca")
        elif epsilons is not None:
            results += run_group(
                envs,
                part,
                indices,
                cfg,
                module=module,
                epsilons=epsilons[s : s + k],
                rngs=exploration_rngs(cfg, indices),
                oracle=cfg.oracle_lookahead,
                session=session,
            )
        else:
            results += run_group(
                envs, part, indices, cfg, module=module, record=False, session=session
            )
    return results


class EpisodeWorkers:
    """``workers - 1`` worker processes that run episode blocks for the trainer."""

    def __init__(self, cfg: TrainConfig, workers: int) -> None:
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 2:
            raise ValueError(f"workers: expected an integer >= 2, got {workers!r}")
        self.procs = [
            subprocess.Popen(
                [sys.executable, "-m", "cdplan.train.workers"],
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
            )
            for _ in range(workers - 1)
        ]
        for p in self.procs:
            _send(p, cfg.to_dict())

    def run(
        self,
        split: str,
        blocks: list[tuple[int, int]],
        payload: dict[str, Any] | None = None,
        epsilons: Sequence[Sequence[float]] | None = None,
    ) -> Callable[[], list[EpisodeResult]]:
        """Start :func:`run_block` on each of ``blocks`` (at most one per worker): greedy
        episodes of the module rebuilt from ``payload`` (a
        :func:`~cdplan.train.checkpoint.model_payload`; with ``epsilons``, one sequence per
        block, its RL episodes), or ORCA demonstrations when it is None. Returns the function
        that waits for their results (in block order)."""
        if len(blocks) > len(self.procs):
            raise ValueError(f"blocks: expected at most {len(self.procs)}, got {len(blocks)}")
        busy = self.procs[: len(blocks)]
        eps = list(epsilons) if epsilons is not None else [None] * len(blocks)
        for p, (lo, hi), e in zip(busy, blocks, eps, strict=True):
            _send(p, (split, lo, hi, payload, None if e is None else list(e)))

        def results() -> list[EpisodeResult]:
            out: list[EpisodeResult] = []
            for p in busy:
                try:
                    status, value = pickle.load(_pipe(p.stdout))
                except EOFError:
                    raise RuntimeError(
                        f"episode worker exited (code {p.wait()}); see its stderr above"
                    ) from None
                if status != "ok":
                    raise RuntimeError(f"episode worker failed: {value}")
                out += value
            return out

        return results

    def close(self) -> None:
        """End the worker processes (they exit at the end of their input)."""
        for p in self.procs:
            _pipe(p.stdin).close()
        for p in self.procs:
            try:
                p.wait(timeout=30)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
            _pipe(p.stdout).close()
        self.procs = []


def _pipe(stream):
    if stream is None:  # every worker is opened with stdin and stdout pipes
        raise RuntimeError("episode worker: its pipes are gone")
    return stream


def _send(proc: subprocess.Popen, obj: Any) -> None:
    stream = _pipe(proc.stdin)
    pickle.dump(obj, stream, protocol=pickle.HIGHEST_PROTOCOL)
    stream.flush()


class _Modules:
    """A worker's decision module and session, built (and traced) once per module config; each
    call then loads the weights it was sent, which the session reads in place."""

    def __init__(self, cfg: TrainConfig) -> None:
        self.cfg = cfg
        self.key: Any = None
        self.module: DecisionModule | None = None
        self.session: SessionDecision | None = None

    def load(self, payload: dict[str, Any]) -> tuple[DecisionModule, SessionDecision | None]:
        from .checkpoint import module_from_payload
        from .session import episode_setup

        key = pickle.dumps((payload["module"], payload.get("predictor")))
        if self.module is None or key != self.key:
            self.module = module_from_payload(payload)
            self.session = episode_setup(self.module, self.cfg, threads=1)  # as the trainer's
            self.key = key
        else:
            self.module.value.load_state_dict(payload["value_state"])
        return self.module, self.session


def _worker_block(
    cfg: TrainConfig,
    envs: list,
    modules: _Modules,
    split: str,
    start: int,
    stop: int,
    payload: dict | None,
    epsilons: list[float] | None,
) -> list[EpisodeResult]:
    if payload is None:
        return run_block(cfg, envs, split, start, stop)
    module, session = modules.load(payload)
    return run_block(
        cfg, envs, split, start, stop, module=module, session=session, epsilons=epsilons
    )


def _serve() -> None:
    """A worker's loop: the config, then ``(split, start, stop, payload, epsilons)`` calls
    until stdin ends."""
    import torch

    from .config import TrainConfig
    from .rollout import make_envs

    out = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)  # anything printed goes to stderr, never into the answers
    inp = sys.stdin.buffer
    torch.set_num_threads(1)
    cfg = TrainConfig.from_dict(pickle.load(inp))
    envs = make_envs(cfg, cfg.parallel_envs)
    modules = _Modules(cfg)
    while True:
        try:
            call = pickle.load(inp)
        except EOFError:
            return
        try:
            answer: tuple[str, Any] = ("ok", _worker_block(cfg, envs, modules, *call))
        except Exception as e:  # reported to the trainer, which raises it
            answer = ("error", f"{type(e).__name__}: {e}")
        pickle.dump(answer, out, protocol=pickle.HIGHEST_PROTOCOL)
        out.flush()


if __name__ == "__main__":
    _serve()
