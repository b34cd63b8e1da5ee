"""Fault injection for the mock autopilot: packet loss, added latency, dropped messages.

Windows are ``START[:DURATION]`` seconds counted from the moment the vehicle is airborne (the
crowd starts then too), so a test can hit the middle of a flight; no duration = until the end.
"""

from __future__ import annotations

import heapq
import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, slots=True)
class Window:
    """A time window (s since airborne): ``start <= t < start + duration``."""

    start_s: float
    duration_s: float = math.inf

    def contains(self, t: float | None) -> bool:
        return t is not None and self.start_s <= t < self.start_s + self.duration_s

    @classmethod
    def parse(cls, text: str, *, name: str) -> Window:
        """``"3"`` (from 3 s on) or ``"3:2"`` (from 3 s for 2 s)."""
        start_s, sep, dur_s = str(text).partition(":")
        try:
            start = float(start_s)
            dur = float(dur_s) if sep else math.inf
        except ValueError:
            raise ValueError(
                f"{name}: expected START[:DURATION] in seconds, got {text!r}"
            ) from None
        if not (math.isfinite(start) and start >= 0 and dur > 0):
            raise ValueError(f"{name}: expected START >= 0 and DURATION > 0, got {text!r}")
        return cls(start, dur)


@dataclass(frozen=True, kw_only=True)
class FaultConfig:
    """Faults the mock injects; windows count from the moment the vehicle is airborne."""

    loss_pct: float = 0.0
    """Drop this percentage of packets, in both directions (%)."""
    latency_s: float = 0.0
    """Delay every outgoing packet by this much, one way (s)."""
    heartbeat_dropout: Window | None = None
    """Send no vehicle HEARTBEAT inside this window."""
    position_dropout: Window | None = None
    """Send no vehicle LOCAL/GLOBAL position inside this window (heartbeats go on: the stale
    position case)."""
    seed: int = 0
    """Seed of the packet-loss draws."""

    def __post_init__(self) -> None:
        if not (0.0 <= self.loss_pct <= 100.0):
            raise ValueError(f"loss_pct: expected 0..100, got {self.loss_pct}")
        if not (math.isfinite(self.latency_s) and 0.0 <= self.latency_s <= 10.0):
            raise ValueError(f"latency_s: expected 0..10 s, got {self.latency_s}")


class FaultyLink:
    """Wraps a raw ``write(bytes)``: drops and delays packets per :class:`FaultConfig`.

    Call :meth:`flush` often (each loop iteration) to release delayed packets.
    """

    def __init__(
        self, write: Callable[[bytes], object], faults: FaultConfig, clock: Callable[[], float]
    ) -> None:
        self._write = write
        self.faults = faults
        self._clock = clock
        self._rng = np.random.default_rng(faults.seed)
        self._queue: list[tuple[float, int, bytes]] = []
        self._seq = itertools.count()
        self.sent = 0
        self.dropped = 0

    def drop_incoming(self) -> bool:
        """Draw whether one received packet is lost."""
        return self.faults.loss_pct > 0 and self._rng.random() * 100.0 < self.faults.loss_pct

    def write(self, buf: bytes) -> None:
        if self.faults.loss_pct > 0 and self._rng.random() * 100.0 < self.faults.loss_pct:
            self.dropped += 1
            return
        if self.faults.latency_s > 0:
            heapq.heappush(
                self._queue, (self._clock() + self.faults.latency_s, next(self._seq), bytes(buf))
            )
            return
        self._send(buf)

    def flush(self) -> None:
        now = self._clock()
        while self._queue and self._queue[0][0] <= now:
            self._send(heapq.heappop(self._queue)[2])

    def _send(self, buf: bytes) -> None:
        try:
            self._write(buf)
            self.sent += 1
        except OSError:
            self.dropped += 1  # nobody listening yet (ECONNREFUSED on loopback)
