"""The page a user sees: headless Chromium renders the viewer; the screenshot is not blank."""

from __future__ import annotations

import imageio.v3 as iio
import numpy as np
import pytest

from cdplan.viz import CaseSpec
from cdplan.viz._app import ViewerApp
from cdplan.viz._browser import find_chromium, screenshot

pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(find_chromium() is None, reason="chromium is not on PATH"),
]


def test_chromium_renders_scene_and_gui(server, tmp_path):
    app = ViewerApp(
        server=server, spec=CaseSpec(obstacles=10, seed=2), planners=["orca", "straight"]
    )
    for _ in range(8):
        app.step()
    url = f"http://127.0.0.1:{server.get_port()}/"
    png = screenshot(url, tmp_path / "page.png", timeout_s=90, attempts=3)
    img = iio.imread(png)[..., :3].astype(int)
    assert img.shape == (800, 1280, 3)
    assert img.std() > 10 and len(np.unique(img.reshape(-1, 3), axis=0)) > 200  # not blank
    # The scene: the robot's red body is drawn (WebGL ran and the scene arrived).
    red = (img[..., 0] > 170) & (img[..., 1] < 90) & (img[..., 2] < 90)
    assert red.sum() > 30
    # The GUI: the control panel (right) holds the blue buttons of the playback group.
    panel = img[:, 900:]
    blue = (panel[..., 2] > 180) & (panel[..., 0] < 80)
    assert blue.sum() > 500
