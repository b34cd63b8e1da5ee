"""Static geometry in the viewer: walls and pillars are drawn, recorded and reloaded."""

from __future__ import annotations

import re

import numpy as np
import pytest

from cdplan.viz import CaseSpec, Episode, SceneView, live_model


@pytest.fixture(scope="module")
def doorway():
    model = live_model(CaseSpec(scenario="doorway", obstacles=3, seed=0), ["orca"])
    model.run_to_end()
    return model.episode


def test_walls_are_thin_boxes_along_their_segments(server, doorway):
    assert doorway.walls.shape == (2, 4)
    view = SceneView(server)
    view.setup(doorway)
    boxes = view.handles["walls"]
    assert len(boxes) == 2 and view.handles["pillars"] == []
    for box, (x1, y1, x2, y2) in zip(boxes, doorway.walls, strict=True):
        np.testing.assert_allclose(box.position[:2], [(x1 + x2) / 2, (y1 + y2) / 2], atol=1e-6)
        assert box.dimensions[0] == pytest.approx(np.hypot(x2 - x1, y2 - y1), rel=1e-6)
    view.clear()
    assert "walls" not in view.handles


def test_pillars_are_static_cylinders(server):
    model = live_model(CaseSpec(scenario="pillars", obstacles=2, seed=0), ["straight"])
    ep = model.episode
    assert ep.pillars.shape == (6, 3)
    # frames hold the pedestrians only: pillars are drawn from the episode, unlabelled
    assert ep.tracks[0].frames[0].obstacles.shape == (2, 5)
    view = SceneView(server)
    view.setup(ep)
    cylinders = view.handles["pillars"]
    assert [c.radius for c in cylinders] == pytest.approx(ep.pillars[:, 2].tolist())
    assert len(view.handles["obstacle_labels"]) == 2


def test_recordings_keep_the_geometry_and_old_files_load(doorway, tmp_path):
    back = Episode.load(doorway.save(tmp_path / "d.episode.json"))
    np.testing.assert_array_equal(back.walls, doorway.walls)
    old = doorway.to_json()
    del old["walls"]
    assert Episode.from_json(old).walls.shape == (0, 4)
    assert "walls" not in Episode.from_json(old).to_json()
    with pytest.raises(ValueError, match=re.escape("pillars: expected shape (n, 3), got (1, 2)")):
        Episode.from_json({**old, "pillars": [[0.0, 1.0]]})
