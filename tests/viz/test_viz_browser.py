"""The page a user sees: headless Chromium renders the viewer; the screenshot is not blank."""

from __future__ import annotations

import os
import re
import sys

import imageio.v3 as iio
import numpy as np
import pytest

from cdplan.viz import CaseSpec, _browser
from cdplan.viz._app import ViewerApp
from cdplan.viz._browser import find_chromium, is_blank, screenshot


@pytest.fixture
def chromium() -> str:
    """Chromium's path; the test skips without one, except under CI (``CI=true``), where it fails:
    CI installs Chromium, so a missing one is a broken setup, not a reason to skip."""
    exe = find_chromium()
    if exe is None:
        if os.environ.get("CI", "").lower() not in ("", "0", "false"):
            pytest.fail(f"chromium is not on PATH and CI={os.environ['CI']!r}: CI must run this")
        pytest.skip("chromium is not on PATH")
    return exe


@pytest.mark.slow
def test_chromium_renders_scene_and_gui(chromium, server, tmp_path):
    app = ViewerApp(
        server=server, spec=CaseSpec(obstacles=10, seed=2), planners=["orca", "straight"]
    )
    for _ in range(8):
        app.step()
    url = f"http://127.0.0.1:{server.get_port()}/"
    # The GUI reaches the page over the websocket in real time while the capture runs on
    # Chromium's virtual-time budget: on a loaded machine a capture can show the panel still
    # empty ("Connected", no controls yet). Such a capture is retried, the last one asserted.
    for attempt in range(3):
        png = screenshot(url, tmp_path / f"page{attempt}.png", timeout_s=90, attempts=3)
        img = iio.imread(png)[..., :3].astype(int)
        # The scene: the robot's red body is drawn (WebGL ran and the scene arrived).
        red = (img[..., 0] > 170) & (img[..., 1] < 90) & (img[..., 2] < 90)
        # The GUI: the control panel (right) holds the blue buttons of the playback group.
        panel = img[:, 900:]
        blue = (panel[..., 2] > 180) & (panel[..., 0] < 80)
        if red.sum() > 30 and blue.sum() > 500:
            break
    assert img.shape == (800, 1280, 3)
    assert img.std() > 10 and len(np.unique(img.reshape(-1, 3), axis=0)) > 200  # not blank
    assert red.sum() > 30
    assert blue.sum() > 500


def test_is_blank():
    white = np.full((4, 6, 3), 255, np.uint8)
    assert is_blank(white)
    assert is_blank(np.zeros((4, 6), np.uint8))  # grey-scale
    nearly = white.copy()
    nearly[0, 0] = 247  # 8 levels off: still one colour
    assert is_blank(nearly)
    nearly[0, 0, 2] = 246
    assert not is_blank(nearly)
    rgba = np.concatenate([white, np.arange(24, dtype=np.uint8).reshape(4, 6, 1)], axis=2)
    assert is_blank(rgba)  # alpha is ignored
    with pytest.raises(
        ValueError,
        match=re.escape("image: expected a non-empty (h, w) or (h, w, c) array, got (0, 3, 3)"),
    ):
        is_blank(np.zeros((0, 3, 3)))


FAKE_CHROMIUM = """#!{python}
# Writes its --screenshot: first an all-white image, then a varied one.
import pathlib, sys
import imageio.v3 as iio
import numpy as np
out = next(a.split("=", 1)[1] for a in sys.argv if a.startswith("--screenshot="))
count = pathlib.Path({count!r})
n = int(count.read_text()) if count.exists() else 0
count.write_text(str(n + 1))
img = np.full((8, 8, 3), 255, np.uint8) if n == 0 else np.arange(192, dtype=np.uint8)
iio.imwrite(out, img.reshape(8, 8, 3))
"""


@pytest.fixture
def fake_chromium(tmp_path, monkeypatch):
    """A stand-in Chromium whose first screenshot is all white; returns its call counter."""
    count = tmp_path / "calls"
    exe = tmp_path / "fake-chromium"
    exe.write_text(FAKE_CHROMIUM.format(python=sys.executable, count=str(count)))
    exe.chmod(0o755)
    monkeypatch.setattr(_browser, "find_chromium", lambda: str(exe))
    return count


def test_blank_screenshot_is_retried(fake_chromium, tmp_path):
    png = screenshot("about:blank", tmp_path / "page.png", timeout_s=60, attempts=2)
    assert fake_chromium.read_text() == "2"
    assert not is_blank(iio.imread(png))


def test_blank_screenshot_fails_when_out_of_attempts(fake_chromium, tmp_path):
    with pytest.raises(RuntimeError, match=re.escape("Chromium wrote a blank (one-colour) image")):
        screenshot("about:blank", tmp_path / "page.png", timeout_s=60, attempts=1)
    assert not (tmp_path / "page.png").exists()
