"""Headless Chromium screenshots of the viewer page (what a user's browser would show).

Chromium renders the page with software WebGL (SwiftShader), so this works on machines with
no GPU and no display; it is how the browser test and the docs screenshot look at the viewer.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import subprocess
import tempfile
from pathlib import Path

import numpy as np

#: Executable names tried in order.
CHROMIUM_NAMES = ("chromium", "chromium-browser", "google-chrome")


def find_chromium() -> str | None:
    """Path of a Chromium executable on PATH, or None."""
    for name in CHROMIUM_NAMES:
        path = shutil.which(name)
        if path:
            return path
    return None


def screenshot(
    url: str,
    out_png: str | os.PathLike[str],
    *,
    size: tuple[int, int] = (1280, 800),
    budget_ms: int = 4000,
    timeout_s: float = 180.0,
    attempts: int = 1,
) -> Path:
    """Render ``url`` in headless Chromium and write a PNG of ``size`` pixels.

    ``budget_ms`` is Chromium's virtual-time budget (how long the page runs before the
    capture). Headless Chromium occasionally never finishes its virtual-time budget on a
    WebGL page, and once wrote an all-white page; each of ``attempts`` tries gets ``timeout_s``
    and a fresh profile, and a try counts as failed when it hangs, writes no image or writes a
    blank one (:func:`is_blank`). Raises ``RuntimeError`` when Chromium is missing or no try
    writes a non-blank image.
    """
    exe = find_chromium()
    if exe is None:
        raise RuntimeError(f"screenshot: no Chromium on PATH (tried {list(CHROMIUM_NAMES)})")
    if attempts < 1:
        raise ValueError(f"attempts: expected >= 1, got {attempts}")
    out = Path(out_png).resolve()
    out.parent.mkdir(parents=True, exist_ok=True)
    for _ in range(attempts - 1):
        with contextlib.suppress(RuntimeError):  # hung, imageless or blank: retry, fresh profile
            return _screenshot_once(exe, url, out, size, budget_ms, timeout_s)
    return _screenshot_once(exe, url, out, size, budget_ms, timeout_s)


def _screenshot_once(
    exe: str, url: str, out: Path, size: tuple[int, int], budget_ms: int, timeout_s: float
) -> Path:
    with tempfile.TemporaryDirectory(prefix="cdplan-chromium-") as profile:
        cmd = [
            exe,
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--enable-unsafe-swiftshader",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            f"--user-data-dir={profile}",
            f"--screenshot={out}",
            f"--window-size={size[0]},{size[1]}",
            f"--virtual-time-budget={int(budget_ms)}",
            url,
        ]
        # Output goes to a file, not a pipe: Chromium's helper processes can outlive it and
        # would hold a pipe open. Its own session lets us end every helper it left behind.
        log_path = Path(profile) / "chromium.log"
        with open(log_path, "w") as log:
            proc = subprocess.Popen(
                cmd, stdout=log, stderr=subprocess.STDOUT, start_new_session=True
            )
            try:
                code = proc.wait(timeout=timeout_s)
            except subprocess.TimeoutExpired:
                code = None
            finally:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
        tail = log_path.read_text(errors="replace").strip().splitlines()[-3:]
    if code is None:
        raise RuntimeError(f"screenshot: Chromium did not finish in {timeout_s} s: {tail}")
    if not out.is_file():
        raise RuntimeError(f"screenshot: Chromium wrote no image (exit {code}): {tail}")
    import imageio.v3 as iio  # a viser dependency; lazy so that find_chromium stays light

    if is_blank(iio.imread(out)):
        out.unlink()  # not left behind for a caller to mistake for a capture
        raise RuntimeError(f"screenshot: Chromium wrote a blank (one-colour) image: {tail}")
    return out


def is_blank(image: np.ndarray, *, tolerance: int = 8) -> bool:
    """Whether ``image`` is one colour: every channel spans at most ``tolerance`` levels.

    ``image`` is ``(height, width)`` or ``(height, width, channels)`` with 8-bit levels; an
    alpha channel (the fourth) is ignored. A page that rendered nothing (all white, all black)
    is blank; the viewer's page has a scene and a control panel, hundreds of levels apart.
    """
    a = np.asarray(image)
    if a.ndim not in (2, 3) or a.size == 0:
        raise ValueError(f"image: expected a non-empty (h, w) or (h, w, c) array, got {a.shape}")
    if a.ndim == 3:
        a = a[..., :3]
    pixels = a.reshape(a.shape[0] * a.shape[1], -1).astype(np.int64)
    return bool((pixels.max(axis=0) - pixels.min(axis=0) <= tolerance).all())
