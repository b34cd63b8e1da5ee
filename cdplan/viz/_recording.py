"""Recordings: an episode as a ``.viser`` file for viser's client timeline, and back.

``record_viser(episode, "run.viser")`` draws the episode tick by tick on a private, local viser
server while viser's scene serializer records (``insert_sleep(dt)`` between ticks, so the
timeline runs in simulated real time), and writes two files atomically:

* ``run.viser``: the recording; viser's web client plays it with its timeline
  (``?playbackPath=``; :func:`serve_recording` / ``cdplan view --play run.viser`` serve it);
* ``run.episode.json``: the episode log (:mod:`cdplan.viz._episode`) beside it, which
  ``cdplan view --load run.viser`` (or ``--load run.episode.json``) reads back into the
  interactive viewer. A ``.viser`` file holds draw commands, not simulator states, so the log
  is what makes a recording re-loadable with scrubbing and metrics.
"""

from __future__ import annotations

import contextlib
import functools
import http.server
import io
import os
import socket
import threading
from pathlib import Path

import numpy as np
import viser

from cdplan.files import atomic_write

from ._episode import Episode
from ._scene import SceneStyle, SceneView

#: Suffix of the episode log written beside a recording.
LOG_SUFFIX = ".episode.json"
#: Path under which :func:`serve_recording` serves the recording.
PLAYBACK_PATH = "/recording.viser"


def free_port(host: str = "127.0.0.1") -> int:
    """A TCP port on ``host`` that was free a moment ago (for servers and tests)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])


def episode_log_path(recording: str | os.PathLike[str]) -> Path:
    """``run.viser`` -> ``run.episode.json`` (the log written beside a recording)."""
    p = Path(recording)
    return p.with_name(p.stem + LOG_SUFFIX)


def set_camera(server: viser.ViserServer, episode: Episode) -> None:
    """Point new clients' camera at the case from behind the robot's start, looking ahead.

    The camera stands 3.5 m behind the start (against the start-to-goal heading), 6.5 m up, and
    looks at the point 4 m ahead of the start (the goal if nearer). In the arena (start
    (0, -4), goal (0, 4)) that is the centre; on a long route it is the first stretch, not the
    far-away middle.
    """
    track = episode.tracks[0]
    start = np.asarray(track.frames[0].robot_pos if track.frames else (0.0, -4.0), np.float64)
    ahead = np.asarray(track.goal, np.float64) - start
    dist = float(np.hypot(ahead[0], ahead[1]))
    u = ahead / dist if dist > 1e-9 else np.array([0.0, 1.0])
    eye = start - 3.5 * u
    target = start + min(4.0, dist) * u
    server.initial_camera.position = (float(eye[0]), float(eye[1]), 6.5)
    server.initial_camera.look_at = (float(target[0]), float(target[1]), 0.0)
    server.initial_camera.up = (0.0, 0.0, 1.0)


def record_viser(
    episode: Episode, path: str | os.PathLike[str], *, style: SceneStyle | None = None
) -> tuple[Path, Path]:
    """Write ``episode`` as a ``.viser`` recording plus its JSON log; returns both paths."""
    path = Path(path)
    if path.suffix != ".viser":
        raise ValueError(
            f"recording path: expected a file name ending in .viser, got {str(path)!r}"
        )
    # A private server: the viewer's own clients never see the recording being drawn. Its
    # start/stop banners go to a buffer (viser prints them whatever ``verbose`` says).
    with contextlib.redirect_stdout(io.StringIO()):
        server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    try:
        set_camera(server, episode)
        view = SceneView(server, style=style)
        view.setup(episode)
        serializer = server.get_scene_serializer()
        for i in range(1, episode.n_ticks):
            serializer.insert_sleep(episode.dt)
            view.show(i)
        serializer.insert_sleep(episode.dt)  # hold the last frame for one tick
        data = serializer.serialize()
    finally:
        with contextlib.redirect_stdout(io.StringIO()):
            server.stop()
    atomic_write(path, data)
    log = episode_log_path(path)
    episode.save(log)
    return path, log


def load_episode(path: str | os.PathLike[str]) -> Episode:
    """Read an episode from a JSON log, or from the log beside a ``.viser`` recording."""
    p = Path(path)
    if p.suffix == ".viser":
        log = episode_log_path(p)
        if not log.is_file():
            raise ValueError(
                f"--load: {str(p)!r} has no episode log beside it (expected {str(log)!r},"
                " written by `cdplan view --record`)"
            )
        return Episode.load(log)
    if p.suffix == ".json":
        return Episode.load(p)
    raise ValueError(f"--load: expected a .viser recording or a .json episode log, got {str(p)!r}")


class _PlaybackHandler(http.server.SimpleHTTPRequestHandler):
    recording: Path

    def translate_path(self, path: str) -> str:
        if path.partition("?")[0] == PLAYBACK_PATH:
            return str(self.recording)
        return super().translate_path(path)

    def log_message(self, format: str, *args: object) -> None:  # quiet: no per-request lines
        return


def serve_recording(
    path: str | os.PathLike[str], *, host: str = "127.0.0.1", port: int = 8080
) -> tuple[http.server.ThreadingHTTPServer, str]:
    """Serve viser's bundled web client and the recording; returns (server, playback URL).

    The server runs on a daemon thread; call ``server.shutdown()`` to stop it.
    """
    rec = Path(path)
    if not rec.is_file():
        raise ValueError(f"--play: recording {str(rec)!r} does not exist")
    client = Path(viser.__file__).resolve().parent / "client" / "build"
    handler = type("Handler", (_PlaybackHandler,), {"recording": rec.resolve()})
    httpd = http.server.ThreadingHTTPServer(
        (host, port), functools.partial(handler, directory=str(client))
    )
    threading.Thread(target=httpd.serve_forever, name="cdplan-playback", daemon=True).start()
    url = f"http://{host}:{httpd.server_address[1]}/?playbackPath={PLAYBACK_PATH}"
    return httpd, url
