"""Validation episodes over worker processes (``val_workers``): the same episodes, more cores.

A validation runs greedy episodes of the current policy on the first n ``val`` cases, in
lockstep groups of ``parallel_envs`` (:meth:`cdplan.train.trainer._Run.validate`). Each tick
is mostly Python that holds one core (the simulator step, ORCA, the input packing), and the
episodes are independent of each other, so a validation splits its groups into ``val_workers``
contiguous blocks: the trainer's process runs the first, worker processes the others, each
rebuilding the module from the weights sent with the call (:func:`model_payload`). A group is
the same group in either layout (same cases, same lockstep batch), so every episode is the one
a single process runs, up to the float summation order of the workers' one thread.

The workers are started once per run as fresh interpreters (a fork of a process whose torch
and onnxruntime thread pools run is unsafe; ``multiprocessing``'s spawn re-runs the caller's
main script), each with one torch thread and, with ``onnx_rollouts``, a one-thread onnxruntime
session; :meth:`ValidationWorkers.close` ends them.
"""

from __future__ import annotations

import os
import pickle
import subprocess
import sys
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .config import TrainConfig
    from .decision import DecisionModule
    from .rollout import EpisodeResult


def validation_blocks(n_cases: int, group: int, workers: int) -> list[tuple[int, int]]:
    """Contiguous case ranges ``[(start, stop)]`` of whole lockstep groups, at most
    ``workers`` of them, the first (the trainer's own) the largest, as even as whole groups
    allow; empty ranges are left out."""
    if n_cases < 0 or group < 1 or workers < 1:
        raise ValueError(
            f"validation_blocks: expected n_cases >= 0, group >= 1, workers >= 1; got "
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
    module: DecisionModule,
    start: int,
    stop: int,
    session: Any = None,
) -> list[EpisodeResult]:
    """Greedy episodes on ``val`` cases ``start .. stop - 1`` in lockstep groups of
    ``parallel_envs`` counted from ``start`` (the validation's own grouping when ``start``
    is a multiple of it)."""
    from .mix import training_cases
    from .rollout import run_group

    cases = training_cases(cfg, "val", start, stop - start)
    k = cfg.parallel_envs
    results: list[EpisodeResult] = []
    for s in range(0, len(cases), k):
        part = cases[s : s + k]
        results += run_group(
            envs,
            part,
            range(start + s, start + s + len(part)),
            cfg,
            module=module,
            record=False,
            session=session,
        )
    return results


class ValidationWorkers:
    """``workers - 1`` worker processes that run validation blocks for the trainer.

    Each is ``python -m cdplan.train.validation`` (a fresh interpreter, so nothing of the
    trainer's process or of the script that started it is re-run), fed pickled calls on its
    stdin and answering on its stdout; its own prints go to stderr.
    """

    def __init__(self, cfg: TrainConfig, workers: int) -> None:
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 2:
            raise ValueError(f"workers: expected an integer >= 2, got {workers!r}")
        self.procs = [
            subprocess.Popen(
                [sys.executable, "-m", "cdplan.train.validation"],
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
            )
            for _ in range(workers - 1)
        ]
        for p in self.procs:
            self._send(p, cfg.to_dict())

    @staticmethod
    def _send(proc: subprocess.Popen, obj: Any) -> None:
        assert proc.stdin is not None  # opened with PIPE (not user input)
        pickle.dump(obj, proc.stdin, protocol=pickle.HIGHEST_PROTOCOL)
        proc.stdin.flush()

    def run(
        self, payload: dict[str, Any], blocks: list[tuple[int, int]]
    ) -> Callable[[], list[EpisodeResult]]:
        """Start :func:`run_block` on each of ``blocks`` (at most one per worker) with the module
        rebuilt from ``payload`` (a :func:`~cdplan.train.checkpoint.model_payload`); returns
        the function that waits for their results (in block order)."""
        if len(blocks) > len(self.procs):
            raise ValueError(f"blocks: expected at most {len(self.procs)}, got {len(blocks)}")
        busy = self.procs[: len(blocks)]
        for p, (lo, hi) in zip(busy, blocks, strict=True):
            self._send(p, (payload, lo, hi))

        def results() -> list[EpisodeResult]:
            out: list[EpisodeResult] = []
            for p in busy:
                assert p.stdout is not None
                try:
                    status, value = pickle.load(p.stdout)
                except EOFError:
                    raise RuntimeError(
                        f"validation worker exited (code {p.wait()}); see its stderr above"
                    ) from None
                if status != "ok":
                    raise RuntimeError(f"validation worker failed: {value}")
                out += value
            return out

        return results

    def close(self) -> None:
        """End the worker processes (they exit at the end of their input)."""
        for p in self.procs:
            if p.stdin is not None:
                p.stdin.close()
        for p in self.procs:
            try:
                p.wait(timeout=30)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
            if p.stdout is not None:
                p.stdout.close()
        self.procs = []


def _worker_block(
    cfg: TrainConfig, envs: list, payload: dict[str, Any], start: int, stop: int
) -> list[EpisodeResult]:
    from .backbones import LSTMEncoder
    from .checkpoint import module_from_payload
    from .session import SessionDecision

    module = module_from_payload(payload)
    if cfg.lstm_packing and isinstance(module.value.encoder, LSTMEncoder):
        module.value.encoder.packed = True  # as the trainer's module
    session = SessionDecision(module, threads=1) if cfg.onnx_rollouts else None
    return run_block(cfg, envs, module, start, stop, session)


def _serve() -> None:
    """A worker's loop: the config, then ``(payload, start, stop)`` calls until stdin ends."""
    import torch

    from .config import TrainConfig
    from .rollout import make_envs

    out = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)  # anything printed goes to stderr, never into the answers
    inp = sys.stdin.buffer
    torch.set_num_threads(1)
    cfg = TrainConfig.from_dict(pickle.load(inp))
    envs = make_envs(cfg, cfg.parallel_envs)
    while True:
        try:
            payload, start, stop = pickle.load(inp)
        except EOFError:
            return
        try:
            answer: tuple[str, Any] = ("ok", _worker_block(cfg, envs, payload, start, stop))
        except Exception as e:  # reported to the trainer, which raises it
            answer = ("error", f"{type(e).__name__}: {e}")
        pickle.dump(answer, out, protocol=pickle.HIGHEST_PROTOCOL)
        out.flush()


if __name__ == "__main__":
    _serve()
