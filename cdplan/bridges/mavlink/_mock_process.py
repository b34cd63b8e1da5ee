"""Run ``cdplan mock-autopilot`` as a child process (what ``cdplan mavlink --mock`` does).

The child gets its own session, so a Ctrl-C in the terminal reaches only the bridge: the bridge
can still hover the mock vehicle before it stops the mock with SIGTERM.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
from collections.abc import Sequence


class MockProcess:
    """``with MockProcess(flavor="px4", port=14540, args=[...]) as mock: ...``.

    Sends to ``udpout:127.0.0.1:PORT`` (the bridge listens there). ``args`` are extra
    ``cdplan mock-autopilot`` options. :meth:`stop` ends it with SIGTERM (it writes its
    ``--record`` then) and returns its exit code; :attr:`log_text` is its stderr.
    """

    def __init__(self, *, flavor: str, port: int, args: Sequence[str] = ()) -> None:
        if not (isinstance(port, int) and 0 < port < 65536):
            raise ValueError(f"port: expected 1..65535, got {port!r}")
        self.flavor = flavor
        self.port = port
        self.args = [str(a) for a in args]
        self._log = tempfile.TemporaryFile(mode="w+", encoding="utf-8")
        self.proc: subprocess.Popen | None = None

    @property
    def command(self) -> list[str]:
        return [
            sys.executable,
            "-m",
            "cdplan",
            "mock-autopilot",
            "--flavor",
            self.flavor,
            "--connection",
            f"udpout:127.0.0.1:{self.port}",
            *self.args,
        ]

    def start(self) -> MockProcess:
        self.proc = subprocess.Popen(
            self.command,
            stdin=subprocess.DEVNULL,
            stdout=self._log,
            stderr=self._log,
            start_new_session=True,
            env=dict(os.environ),
        )
        return self

    @property
    def pid(self) -> int:
        """The child's process id; ``RuntimeError`` before :meth:`start`."""
        if self.proc is None:
            raise RuntimeError("MockProcess not started: call start() first")
        return self.proc.pid

    def poll(self) -> int | None:
        return None if self.proc is None else self.proc.poll()

    def stop(self, timeout_s: float = 5.0) -> int | None:
        if self.proc is None:
            return None
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout_s)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout_s)
        return self.proc.returncode

    @property
    def log_text(self) -> str:
        self._log.flush()
        self._log.seek(0)
        return self._log.read()

    def __enter__(self) -> MockProcess:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()
