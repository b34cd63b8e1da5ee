"""The GUI app on an in-process server, driven the way the browser's controls drive it."""

from __future__ import annotations

import threading

import numpy as np
import pytest

from cdplan.runtime import bundled_model_path
from cdplan.sim import available_models
from cdplan.viz import CaseSpec, ViewerModel
from cdplan.viz._app import ONNX_CHOICE, ViewerApp
from cdplan.viz._recording import load_episode


@pytest.fixture
def app(server):
    return ViewerApp(
        server=server, spec=CaseSpec(obstacles=4, seed=2), planners=["orca", "straight"]
    )


def test_gui_offers_the_planners_that_exist(app):
    g = app.gui
    options = list(g["planner"].options)
    assert options[-3:] == ["orca", "straight", ONNX_CHOICE]
    for name in ("cd-lstm-rl", "lstm-rl"):
        assert (name in options) == bundled_model_path(name).is_file()
    assert options[:-1] == available_models()
    assert g["compare"].value == "straight" and g["planner"].value == "orca"
    assert g["obstacles"].value == 4 and g["seed"].value == 2


def test_playback_controls_move_scene_and_scrubber(app):
    g = app.gui
    g["controls"].value = "Step"  # what a click on the button group does
    assert app.model.cursor == 1
    app.play()
    for _ in range(4):
        assert app.tick()
    assert app.model.cursor == 5
    assert g["tick"].value == 5 and g["tick"].max >= 5
    track = app.model.episode.tracks[0]
    robot = app.scene.handles["robots"][0]["frame"]
    np.testing.assert_allclose(robot.position[:2], track.frames[5].robot_pos, atol=1e-6)
    assert "t = 1.25 s, tick 5" in g["clock"].content
    assert "**orca**: running" in g["metrics"].content
    assert "**straight (ghost)**" in g["metrics"].content
    app.seek(2)  # the scrubber
    np.testing.assert_allclose(robot.position[:2], track.frames[2].robot_pos, atol=1e-6)
    assert g["tick"].value == 2 and app.model.n_ticks == 6  # scrubbing back keeps the frames
    app.reset()
    assert app.model.cursor == 0 and not app.playing


def test_play_loop_runs_the_episode_to_its_end(app):
    app.speed = 8.0
    stop = threading.Event()
    loop = threading.Thread(target=app.run, args=(stop,))
    app.play()
    loop.start()
    try:
        for _ in range(200):
            if not app.playing:
                break
            stop.wait(0.05)
    finally:
        stop.set()
        loop.join(timeout=5)
    assert app.model.at_end
    outcome = app.model.episode.tracks[0].outcome
    assert f"**orca**: {outcome}" in app.gui["metrics"].content


def test_new_episode_from_the_gui_fields(app, tmp_path):
    g = app.gui
    g["obstacles"].value = 3
    g["compare"].value = "none"
    g["attack_p"].value = 0.5
    g["attack_delta"].value = 0.5
    app.new_episode_from_gui()
    assert g["status"].content == ""
    assert len(app.model.episode.tracks) == 1
    assert app.scene.handles["obstacles"].batched_positions.shape == (3, 3)
    assert app.model.episode.case["attack_p"] == 0.5
    old = app.model
    g["planner"].value = ONNX_CHOICE
    g["planner_path"].value = str(tmp_path / "nope.onnx")
    app.new_episode_from_gui()
    missing = str(tmp_path / "nope.onnx")
    assert g["status"].content == f"**Error:** planner: no such file {missing!r}"
    assert app.model is old


def test_save_recording_and_load_it_back(server, app, tmp_path):
    out = app.save_recording(tmp_path / "run.viser")
    assert out is not None and out[0].stat().st_size > 0 and out[1].name == "run.episode.json"
    assert "Wrote" in app.gui["record_status"].content
    episode = load_episode(out[0])
    assert [t.outcome for t in episode.tracks] == [t.outcome for t in app.model.episode.tracks]
    app.load_model(ViewerModel(episode))
    assert app.gui["compare"].value == "straight"
    assert app.save_recording(tmp_path / "run.txt") is None
    assert "expected a file name ending in .viser" in app.gui["record_status"].content


def test_scrubber_drag_seeks_but_our_own_updates_do_not(app):
    import viser

    for _ in range(6):
        app.step()
    tick = app.gui["tick"]
    tick.value = 2  # a programmatic update (client None): the callback must ignore it
    assert app.model.cursor == 6
    app.play()
    for cb in tick._impl.update_cb:  # what viser runs when a browser drags the slider
        cb(viser.GuiEvent(client=None, client_id=7, target=tick))
    assert app.model.cursor == 2 and not app.playing


def test_a_failing_planner_stops_playback_with_a_message(app, monkeypatch):
    def boom() -> bool:
        raise RuntimeError("onnxruntime exploded")

    monkeypatch.setattr(app.model, "advance", boom)
    app.play()
    stop = threading.Event()
    t = threading.Thread(target=app.run, args=(stop,))
    t.start()
    for _ in range(100):
        if not app.playing:
            break
        stop.wait(0.02)
    stop.set()
    t.join(5)
    assert not app.playing
    assert "**Error while playing:** onnxruntime exploded" in app.gui["status"].content
