"""Obstacle encoders of the three backbones and the value network built on them.

An encoder maps joint-state rows [R, N, 13] (see :mod:`cdplan.train.features`) and their mask
[R, N] to a fixed-size encoding [R, H], in two steps: ``prepare`` (parameter-free: sorting,
masking; [R, N, 14]) and ``encode`` (the trainable network). The trainer caches prepared inputs
in its replay memory so an SGD step runs only the network. Backbones (docs/training.md, What is
trained):

* ``lstm-rl``: obstacles sorted by decreasing distance (closest last) into an LSTM, hidden 50.
* ``crit-lstm``: the same LSTM, obstacles ordered by collision criticality
  (:func:`criticality_key`).
* ``sarl``: CrowdNav's SARL attention pooling (mlp1 150-100, mlp2 100-50, attention 100-100-1
  on [mlp1 output, global mean], with_global_state true), masked.

**Masking with a plain LSTM.** Padding rows are sorted *first* (their key is "farthest"), their
13 features are zero and a 14th input feature ``is_pad`` = 1 drives the input gate through a
frozen weight of ``-1e4`` (all other gate weights of that column frozen at 0). From
h0 = c0 = 0 the input gate of a padding step is exactly 0, so c = f*0 + 0*g = 0 and h = 0: a
padded prefix leaves the state exactly as the unpadded sequence would find it. The exported
graph therefore keeps one standard ONNX ``LSTM`` op with a dynamic sequence length.
"""

from __future__ import annotations

from typing import Any, cast

import torch
import torch.nn.functional as F
from torch import nn
from torch.nn.utils.rnn import PackedSequence, pack_padded_sequence

from .config import BACKBONES as BACKBONES
from .features import ROBOT_FEATURE_DIM, ROW_FEATURE_DIM

LSTM_HIDDEN = 50
VALUE_DIMS = (150, 100, 100, 1)
SARL_MLP1 = (150, 100)
SARL_MLP2 = (100, 50)
SARL_ATTENTION = (100, 100, 1)
#: Frozen input-gate weight of the ``is_pad`` column (see the module docstring).
PAD_GATE_WEIGHT = -1.0e4

#: With gradients, :meth:`LSTMEncoder.encode` packs only when fewer than this share of the
#: steps are real rows (measured: slower at 55 % real, arena SGD; faster at 28 %, the mix's).
PACK_WITH_GRAD_BELOW = 0.4

# Sort keys (sequences are ordered by *decreasing* key; the LSTM sees the last row last).
_PAD_KEY = 1.0e9
_MAX_TTC = 1.0e5


def mlp(in_dim: int, dims: tuple[int, ...], *, last_relu: bool = False) -> nn.Sequential:
    """CrowdNav's ``mlp``: Linear layers with ReLU between them (and after the last if asked)."""
    layers: list[nn.Module] = []
    prev = in_dim
    for i, d in enumerate(dims):
        layers.append(nn.Linear(prev, d))
        if i != len(dims) - 1 or last_relu:
            layers.append(nn.ReLU())
        prev = d
    return nn.Sequential(*layers)


def distance_key(rows: torch.Tensor) -> torch.Tensor:
    """LSTM-RL's key [R, N]: centre distance ``da`` (decreasing order puts the closest last)."""
    return rows[..., 11]


def criticality_key(rows: torch.Tensor) -> torch.Tensor:
    """Crit-LSTM's key [R, N] from the constant-velocity time to collision (TTC).

    Relative position p (obstacle - robot) and velocity w (obstacle - robot), contact distance
    R = radius_sum: TTC is the smallest t >= 0 with |p + w t| = R. Keys, by class:

    * never reaching contact: the centre distance d (> 0);
    * reaching contact after TTC > 0: ``-1 / (1 + TTC)``, in [-1, 0);
    * already overlapping: ``|p|^2 - R^2 - 1`` (< -1; deeper overlap, smaller key).

    In decreasing-key order the sequence is: non-colliding obstacles from farthest to closest,
    then colliding ones from latest to most imminent, then overlapping ones from shallowest to
    deepest: the most critical comes last. No class is shifted by a large constant, so keys
    keep float32's full relative precision: an earlier key (``1e6 + d``) rounded distances to
    0.0625 m, and the ties it made were broken differently by torch's argsort and ONNX TopK
    (the exported graph then disagreed with torch; docs/design-decisions.md, "Crit-LSTM key").
    The order is the same as that key's wherever it had no ties.
    """
    px, py = rows[..., 6], rows[..., 7]
    wx = rows[..., 8] - rows[..., 4]
    wy = rows[..., 9] - rows[..., 5]
    rsum = rows[..., 12]
    a = wx * wx + wy * wy
    b = 2.0 * (px * wx + py * wy)
    c = px * px + py * py - rsum * rsum
    disc = b * b - 4.0 * a * c
    approaching = (a > 1e-12) & (b < 0) & (disc >= 0)
    safe_a = torch.where(a > 1e-12, a, torch.ones_like(a))
    ttc = (-b - torch.sqrt(torch.clamp(disc, min=0.0))) / (2.0 * safe_a)
    ttc = torch.clamp(ttc, min=0.0, max=_MAX_TTC)
    overlapping = c <= 0
    key = torch.where(approaching, -1.0 / (1.0 + ttc), rows[..., 11])
    return torch.where(overlapping, c - 1.0, key)


class LSTMEncoder(nn.Module):
    """Sorted-sequence LSTM encoder (LSTM-RL / Crit-LSTM) with the exact padding trick."""

    def __init__(self, *, key: str = "distance", hidden: int = LSTM_HIDDEN) -> None:
        super().__init__()
        if key not in ("distance", "criticality"):
            raise ValueError(f"key: expected 'distance' or 'criticality', got {key!r}")
        self.key = key
        self.out_dim = hidden
        self.lstm = nn.LSTM(ROW_FEATURE_DIM + 1, hidden, batch_first=True)
        #: Skip the padding steps in eager calls (:meth:`encode`); not part of the weights.
        self.packed = False
        self.reapply_constraints()

    @torch.no_grad()
    def reapply_constraints(self) -> None:
        """Re-freeze the ``is_pad`` column (call after every optimizer step)."""
        w = cast(torch.Tensor, self.lstm.weight_ih_l0)  # nn.LSTM's parameters are dynamic
        h = self.out_dim
        w[:, ROW_FEATURE_DIM] = 0.0
        w[:h, ROW_FEATURE_DIM] = PAD_GATE_WEIGHT  # PyTorch gate order: input, forget, cell, output

    def sort_order(self, rows: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        """[R, N] row indices in sequence order (padding first, then decreasing key): sorted
        row j of :meth:`prepare` is input row ``order[:, j]`` (OREA's drops follow rows)."""
        return torch.argsort(self._sort_key(rows, mask), dim=1, descending=True)

    def _sort_key(self, rows: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        key = distance_key(rows) if self.key == "distance" else criticality_key(rows)
        return torch.where(mask > 0.5, key, _PAD_KEY)

    def prepare(
        self, rows: torch.Tensor, mask: torch.Tensor, *, drop_pad_row: bool = False
    ) -> torch.Tensor:
        """Parameter-free part: sorted rows plus ``is_pad``, [R, N, 14] (padding first).

        ``drop_pad_row``: the caller guarantees at least one padding row per sequence (the
        decision module's :func:`~cdplan.train.features.append_pad_row`); the first sorted
        row, a padding row, is then left out unless it is the only one ([R, max(N - 1, 1),
        14]). From h0 = c0 = 0 a padding step leaves h = c = 0 exactly (module docstring), so
        the encoding is unchanged and the LSTM runs one step less per sequence.
        """
        key = self._sort_key(rows, mask)
        order = torch.argsort(key, dim=1, descending=True)
        if drop_pad_row:  # order[:, 1:] unless N = 1 (the pad row alone)
            n = key.shape[1]
            if isinstance(n, torch.Tensor):  # a traced size while exporting: stays dynamic
                # 0-d tensors, which torch's annotations of shape and arange do not admit
                n_t = cast(Any, n)
                start: Any = torch.clamp(n_t - 1, max=1)
                order = order.index_select(1, torch.arange(start, n_t, device=order.device))
            elif n > 1:
                order = order[:, 1:]
        # Rows and mask sorted together by ONE row gather on the flattened [R * N, 14] table
        # (``embedding`` is a plain ONNX Gather): the row offsets r * N are added to the order
        # instead of expanding it to 14 columns for a GatherElements (slow in onnxruntime).
        width = ROW_FEATURE_DIM + 1
        ext = torch.cat([rows, mask.unsqueeze(-1)], dim=-1).reshape(-1, width)
        n = key.shape[1]  # the table's row stride (``order`` may hold one row less)
        offsets = torch.arange(order.shape[0], device=order.device).unsqueeze(1) * n
        ext = F.embedding(order + offsets, ext)
        m = ext[..., ROW_FEATURE_DIM:]
        return torch.cat([ext[..., :ROW_FEATURE_DIM] * m, 1.0 - m], dim=-1)

    def encode(self, x: torch.Tensor) -> torch.Tensor:
        """Prepared input [R, N, 14] -> final LSTM hidden state [R, H].

        With :attr:`packed` (the trainer's ``lstm_packing``) and outside tracing, the leading
        padding steps are skipped: each sequence runs only its real rows (a
        ``PackedSequence``). A padding step from h = c = 0 leaves h = c = 0 and passes no
        gradient (module docstring), so this is the same function and the same gradients, with
        the work of the real rows only; only the float summation order of the kernels differs.
        Exports trace the padded form (one ONNX ``LSTM`` op).
        """
        # torch.jit.is_tracing is public API, missing from torch.jit's __all__
        tracing = torch.jit.is_tracing()  # pyright: ignore[reportPrivateImportUsage]
        seq = self._real_rows(x) if self.packed and not tracing and x.shape[1] > 1 else None
        _, (hn, _) = self.lstm(x if seq is None else seq)
        return hn[0]

    def _real_rows(self, x: torch.Tensor) -> PackedSequence | None:
        """``x``'s real rows as a ``PackedSequence``, or None where the padded pass is as fast
        or the padding does not all lead."""
        n = x.shape[1]
        is_pad = x[:, :, ROW_FEATURE_DIM]
        pads = is_pad.sum(dim=1).round().long()  # leading padding rows
        # padding rows must all lead (prepare and OREA's re-sort keep it so); else as padded.
        # With gradients a packed pass only pays when most steps are padding: its backward is
        # slower per step than the fused padded one (tools/bench_train.py --packing)
        real = 1.0 - float(pads.sum()) / pads.numel() / n
        with_grad = torch.is_grad_enabled() and any(p.requires_grad for p in self.lstm.parameters())
        if (
            int(pads.max()) == 0
            or (with_grad and real > PACK_WITH_GRAD_BELOW)
            or bool((is_pad[:, 1:] > is_pad[:, :-1]).any())
        ):
            return None
        # real rows first: row j of sequence r is input row pads[r] + j; an all-padding
        # sequence keeps one padding step (length 1), which leaves h = 0 as it should
        lengths = (n - pads).clamp(min=1)
        idx = (torch.arange(n).unsqueeze(0) + pads.unsqueeze(1)).clamp(max=n - 1)
        shifted = torch.gather(x, 1, idx.unsqueeze(-1).expand(-1, -1, x.shape[2]))
        return pack_padded_sequence(shifted, lengths, batch_first=True, enforce_sorted=False)

    def forward(self, rows: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        """Encodings [R, H] of rows [R, N, 13] with mask [R, N]: ``encode(prepare(rows, mask))``."""
        return self.encode(self.prepare(rows, mask))


class SARLEncoder(nn.Module):
    """CrowdNav SARL's attention pooling with a mask (all-masked rows pool to zeros)."""

    def __init__(self) -> None:
        super().__init__()
        self.mlp1 = mlp(ROW_FEATURE_DIM, SARL_MLP1, last_relu=True)
        self.mlp2 = mlp(SARL_MLP1[-1], SARL_MLP2)
        self.attention = mlp(SARL_MLP1[-1] * 2, SARL_ATTENTION)
        self.out_dim = SARL_MLP2[-1]

    def reapply_constraints(self) -> None:
        """Nothing is frozen in SARL (kept for a uniform encoder interface)."""

    def sort_order(self, rows: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        """[R, N] row indices: the identity (SARL keeps the input order)."""
        return torch.arange(rows.shape[1]).expand(rows.shape[0], -1)

    def prepare(
        self, rows: torch.Tensor, mask: torch.Tensor, *, drop_pad_row: bool = False
    ) -> torch.Tensor:
        """Parameter-free part: rows with the mask as a 14th column, [R, N, 14].

        ``drop_pad_row`` is accepted for a uniform interface and ignored (no sequence here).
        """
        return torch.cat([rows, mask.unsqueeze(-1)], dim=-1)

    def encode(self, x: torch.Tensor) -> torch.Tensor:
        """Prepared input [R, N, 14] -> attention-pooled feature [R, 50]."""
        rows = x[..., :ROW_FEATURE_DIM]
        mask = x[..., ROW_FEATURE_DIM]
        m = mask.unsqueeze(-1)
        h1 = self.mlp1(rows)
        count = torch.clamp(m.sum(dim=1, keepdim=True), min=1.0)
        global_state = (h1 * m).sum(dim=1, keepdim=True) / count
        att_in = torch.cat([h1, global_state.expand_as(h1)], dim=-1)
        scores = self.attention(att_in).squeeze(-1)
        scores = torch.where(mask > 0.5, scores, torch.full_like(scores, -1e9))
        smax = scores.max(dim=1, keepdim=True).values
        e = torch.exp(scores - smax) * mask
        w = e / torch.clamp(e.sum(dim=1, keepdim=True), min=1e-12)
        return (w.unsqueeze(-1) * self.mlp2(h1)).sum(dim=1)

    def forward(self, rows: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        """Encodings [R, H] of rows [R, N, 13] with mask [R, N]: ``encode(prepare(rows, mask))``."""
        return self.encode(self.prepare(rows, mask))


def make_encoder(backbone: str) -> LSTMEncoder | SARLEncoder:
    """The obstacle encoder of ``backbone`` (one of :data:`BACKBONES`)."""
    if backbone == "lstm-rl":
        return LSTMEncoder(key="distance")
    if backbone == "crit-lstm":
        return LSTMEncoder(key="criticality")
    if backbone == "sarl":
        return SARLEncoder()
    raise ValueError(f"backbone: expected one of {list(BACKBONES)}, got {backbone!r}")


def state_block_dim(encoder: LSTMEncoder | SARLEncoder) -> int:
    """Width of one state lag's block in the causal state: robot part + encoding."""
    return ROBOT_FEATURE_DIM + int(encoder.out_dim)
