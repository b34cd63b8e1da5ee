"""The viser scene on an in-process server: nodes exist and move as the simulation says."""

from __future__ import annotations

import re

import numpy as np
import pytest

from cdplan.viz import CaseSpec, Episode, Frame, SceneView, Track, live_model


@pytest.fixture(scope="module")
def compare_episode():
    model = live_model(CaseSpec(obstacles=7, seed=3), ["orca", "straight"])
    model.run_to_end()
    return model.episode


def test_setup_creates_every_node(server, compare_episode):
    view = SceneView(server)
    view.setup(compare_episode)
    h = view.handles
    assert {"grid", "robots", "trails", "arrows", "obstacles", "obstacle_labels"} <= set(h)
    assert len(h["robots"]) == 2
    assert h["obstacles"].batched_positions.shape == (7, 3)
    assert [lab.text for lab in h["obstacle_labels"]] == [str(i) for i in range(1, 8)]
    assert h["robots"][0]["label"].text == "orca"
    assert h["robots"][1]["label"].text == "straight (ghost)"
    assert h["robots"][1]["body"].opacity == pytest.approx(view.style.ghost_opacity)
    # Bodies have their true radii: the robot cylinder and the obstacle instance scales.
    assert h["robots"][0]["body"].radius == pytest.approx(0.3)
    np.testing.assert_allclose(h["obstacles"].batched_scales[:, 0], 0.3)
    np.testing.assert_allclose(h["robots"][0]["goal"].position[:2], compare_episode.tracks[0].goal)


def test_show_moves_nodes_to_the_simulated_state(server, compare_episode):
    view = SceneView(server)
    view.setup(compare_episode)
    h = view.handles
    last = compare_episode.n_ticks - 1
    for i in (0, 3, last):
        view.show(i)
        frame = compare_episode.tracks[0].frame(i)
        np.testing.assert_allclose(
            h["obstacles"].batched_positions[:, :2],
            view.obstacle_frame(i).obstacles[:, :2],
            atol=1e-5,
        )
        for k, track in enumerate(compare_episode.tracks):
            np.testing.assert_allclose(
                h["robots"][k]["frame"].position[:2], track.frame(i).robot_pos, atol=1e-6
            )
        label0 = h["obstacle_labels"][0].position
        np.testing.assert_allclose(label0[:2], view.obstacle_frame(i).obstacles[0, :2], atol=1e-5)
        # One arrow per body, from its position along its velocity.
        arrows = h["arrows"].points
        assert arrows.shape == (2 + 7, 2, 3)
        np.testing.assert_allclose(arrows[0, 1, :2] - arrows[0, 0, :2], frame.robot_vel, atol=1e-5)
    a, b = h["obstacles"].batched_positions.copy(), None
    view.show(1)
    b = h["obstacles"].batched_positions
    assert not np.allclose(a, b)  # the obstacles moved between tick 1 and the last tick


def test_trails_fade_and_cover_the_episode_so_far(server, compare_episode):
    view = SceneView(server)
    view.setup(compare_episode)
    view.show(0)
    assert view.handles["trails"].points.shape == (1, 2, 3)  # nothing yet: one empty segment
    i = min(10, compare_episode.n_ticks - 1)
    view.show(i)
    pts, cols = view.handles["trails"].points, view.handles["trails"].colors
    robot_segments = sum(min(i, len(t.frames) - 1) for t in compare_episode.tracks)
    assert pts.shape[0] == robot_segments + 7 * min(i, view.style.obstacle_trail_ticks)
    # Robot 0's trail: the newest segment has the robot's colour, the oldest is paler.
    first, newest = cols[0, 0].astype(int), cols[i - 1, 1].astype(int)
    assert newest.sum() < first.sum()
    view.show_trails = False
    view.show(i)
    assert not view.handles["trails"].visible


def test_obstacle_count_changes_rebuild_the_batch(server):
    """Live flights see vehicles come and go: the batched mesh follows the count."""
    frames = [
        Frame.create(
            t=0.0,
            robot_pos=(0, 0),
            robot_vel=(0, 0),
            robot_alt=5.0,
            obstacles=[[1, 1, 0, 0, 0.5]],
            obstacles_alt=[3.0],
        ),
        Frame.create(
            t=0.25,
            robot_pos=(0, 0.2),
            robot_vel=(0, 0.8),
            robot_alt=5.0,
            obstacles=[[1, 1, 0, 0, 0.5], [2, 2, 0, 0, 0.5], [3, 3, 1, 0, 0.5]],
            obstacles_alt=[3.0, 4.0, 6.0],
        ),
        Frame.create(t=0.5, robot_pos=(0, 0.4), robot_vel=(0, 0.8), robot_alt=5.0),
    ]
    ep = Episode(
        dt=0.25, tracks=[Track(name="px4", goal=(0, 5), radius=0.5, v_pref=1.0, frames=frames)]
    )
    view = SceneView(server)
    view.setup(ep)
    assert view.handles["obstacles"].batched_positions.shape == (1, 3)
    view.show(1)
    pos = view.handles["obstacles"].batched_positions
    assert pos.shape == (3, 3)
    np.testing.assert_allclose(pos[:, 2], [3.0, 4.0, 6.0])  # vehicles at their altitude
    assert view.handles["robots"][0]["frame"].position[2] == pytest.approx(5.0)
    assert len(view.handles["obstacle_labels"]) == 3
    view.show(2)
    assert "obstacles" not in view.handles and view.handles["obstacle_labels"] == []


def test_show_before_setup_is_an_error(server):
    with pytest.raises(ValueError, match=re.escape("scene: call setup(episode) before show")):
        SceneView(server).show(0)


def test_attacked_ticks_show_the_perceived_position(server):
    model = live_model(CaseSpec(obstacles=3, seed=1, attack_p=0.5, attack_delta=1.0), ["straight"])
    model.run_to_end()
    view = SceneView(server)
    view.setup(model.episode)
    marker = view.handles["robots"][0]["perceived"]
    frames = model.episode.tracks[0].frames
    assert any(f.perceived_pos is None for f in frames)
    assert any(f.perceived_pos is not None for f in frames)
    for i, f in enumerate(frames):
        view.show(i)
        assert marker.visible == (f.perceived_pos is not None)
        if f.perceived_pos is not None:
            np.testing.assert_allclose(marker.position[:2], f.perceived_pos, atol=1e-5)


def test_ground_and_camera_fit_a_200_m_route(server):
    from cdplan.sim import SpawnConfig
    from cdplan.viz._recording import set_camera

    spawn = SpawnConfig(route_length=200.0)
    model = live_model(
        CaseSpec(scenario="long-route", obstacles=2), ["straight"], env_kwargs={"spawn": spawn}
    )
    episode = model.episode
    start, goal = episode.tracks[0].frames[0].robot_pos, episode.tracks[0].goal
    assert np.hypot(*(goal - start)) == pytest.approx(200.0)
    view = SceneView(server)
    view.setup(episode)
    half = view.handles["grid"].width / 2
    assert half >= float(np.max(np.abs([*start, *goal]))) + 0.3  # the whole route on the ground
    set_camera(server, episode)
    u = (goal - start) / 200.0
    np.testing.assert_allclose(server.initial_camera.position[:2], start - 3.5 * u, atol=1e-9)
    np.testing.assert_allclose(server.initial_camera.look_at[:2], start + 4.0 * u, atol=1e-9)
