"""The viewer's state machine, separate from viser: an episode, its live runners and a cursor.

:class:`ViewerModel` is what the GUI (and the tests) drive: :meth:`~ViewerModel.advance` moves
the cursor one tick, replaying recorded frames first and stepping the live simulation only at
the end of what is recorded; :meth:`~ViewerModel.seek` scrubs. It never touches viser, so it can
be stepped without a browser or a server.
"""

from __future__ import annotations

import threading
from collections.abc import Sequence
from typing import Protocol

from ._episode import Episode, Track, TrackMetrics


class TrackRunner(Protocol):
    """Produces the frames of one track: each :meth:`step` appends one frame to ``track`` and
    sets ``track.outcome`` when the episode ends (success, collision or timeout)."""

    track: Track

    def step(self) -> None: ...


class ViewerModel:
    """An :class:`Episode` plus the cursor the viewer shows.

    ``runners`` (one per track, same order) extend the episode live; without them the model
    only replays (a loaded episode). All public methods hold one lock, so GUI callbacks on
    viser's threads and the playback loop can call them concurrently.
    """

    def __init__(self, episode: Episode, runners: Sequence[TrackRunner] = ()) -> None:
        if runners and len(runners) != len(episode.tracks):
            raise ValueError(
                f"runners: expected one per track ({len(episode.tracks)}), got {len(runners)}"
            )
        for i, r in enumerate(runners):
            if r.track is not episode.tracks[i]:
                raise ValueError(f"runners[{i}]: does not write to episode track {i}")
        self.episode = episode
        self.runners = list(runners)
        self.cursor = 0
        self.lock = threading.RLock()

    @property
    def n_ticks(self) -> int:
        return self.episode.n_ticks

    @property
    def live(self) -> bool:
        """Whether stepping can still add frames (some track with a runner is running)."""
        return any(not r.track.done for r in self.runners)

    @property
    def at_end(self) -> bool:
        """The cursor is on the last frame and nothing more can be simulated."""
        with self.lock:
            return self.cursor >= self.n_ticks - 1 and not self.live

    def advance(self) -> bool:
        """Move one tick forward (simulating if needed); False when already at the end."""
        with self.lock:
            if self.cursor < self.n_ticks - 1:
                self.cursor += 1
                return True
            if not self.live:
                return False
            for r in self.runners:
                if not r.track.done:
                    r.step()
            self.cursor = min(self.cursor + 1, self.n_ticks - 1)
            return True

    def seek(self, index: int) -> int:
        """Put the cursor on tick ``index`` clamped to the frames so far; returns the tick."""
        with self.lock:
            self.cursor = min(max(int(index), 0), self.n_ticks - 1)
            return self.cursor

    def run_to_end(self, max_ticks: int = 100_000) -> int:
        """Simulate until every track has ended (or ``max_ticks``); returns the tick count."""
        with self.lock:
            for _ in range(int(max_ticks)):
                if not self.live:
                    break
                for r in self.runners:
                    if not r.track.done:
                        r.step()
            return self.n_ticks

    def metrics(self) -> list[TrackMetrics]:
        """Per-track metrics over the frames up to the cursor."""
        with self.lock:
            ep = self.episode
            return [t.metrics(gamma=ep.gamma, dt=ep.dt, upto=self.cursor) for t in ep.tracks]

    def time_s(self) -> float:
        """Simulated time at the cursor (s)."""
        with self.lock:
            return self.cursor * self.episode.dt
