"""The episode log: validation, metrics, JSON round trip, atomic files."""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest

from cdplan.sim import discounted_return
from cdplan.viz import Episode, Frame, Track


def _track(n_frames: int = 4, rewards=(0.0, -0.01, 0.0, 1.0)) -> Track:
    frames = [
        Frame.create(
            t=0.25 * k,
            robot_pos=(0.0, -4.0 + k),
            robot_vel=(0.0, 1.0),
            obstacles=[[1.0, -4.0 + k, 0.0, 0.0, 0.3]],
            reward=rewards[k],
        )
        for k in range(n_frames)
    ]
    return Track(
        name="orca", goal=(0.0, 4.0), radius=0.3, v_pref=1.0, frames=frames, outcome="success"
    )


def test_frame_rejects_bad_fields_by_name():
    with pytest.raises(ValueError, match=re.escape("robot_pos: expected 2 finite numbers")):
        Frame.create(t=0.0, robot_pos=(0.0, math.nan), robot_vel=(0, 0))
    with pytest.raises(ValueError, match=re.escape("obstacles: expected shape (n, 5), got (2, 4)")):
        Frame.create(t=0.0, robot_pos=(0, 0), robot_vel=(0, 0), obstacles=np.zeros((2, 4)))
    with pytest.raises(ValueError, match=re.escape("obstacles_alt: expected shape (1,), got (2,)")):
        Frame.create(
            t=0.0,
            robot_pos=(0, 0),
            robot_vel=(0, 0),
            obstacles=np.zeros((1, 5)),
            obstacles_alt=[0.0, 1.0],
        )


def test_track_and_episode_reject_bad_values():
    with pytest.raises(ValueError, match=re.escape("outcome: expected one of")):
        Track(name="x", goal=(0, 0), radius=0.3, v_pref=1.0, outcome="won")
    with pytest.raises(ValueError, match=re.escape("radius: expected a finite value >= 0, got -1")):
        Track(name="x", goal=(0, 0), radius=-1.0, v_pref=1.0)
    with pytest.raises(ValueError, match=re.escape("dt: expected a finite time step > 0 s, got 0")):
        Episode(dt=0.0, tracks=[_track()])
    with pytest.raises(ValueError, match=re.escape("tracks: expected at least one track")):
        Episode(dt=0.25, tracks=[])


def test_metrics_match_the_simulator_formulas():
    track = _track()
    m = track.metrics(gamma=0.9, dt=0.25)
    assert m.outcome == "success"
    assert m.time_s == pytest.approx(0.75)
    # Surface distance: centres 1 m apart, radii 0.3 + 0.3.
    assert m.min_distance_m == pytest.approx(0.4)
    assert m.discounted_reward == pytest.approx(discounted_return([-0.01, 0.0, 1.0], 0.25, 1.0))
    partial = track.metrics(gamma=0.9, dt=0.25, upto=1)
    assert partial.outcome == "running"
    assert partial.discounted_reward == pytest.approx(-0.01)


def test_json_round_trip_and_atomic_save(tmp_path):
    ep = Episode(dt=0.25, tracks=[_track()], case={"scenario": "circle-crossing", "seed": 3})
    path = ep.save(tmp_path / "sub" / "ep.json")
    assert [p.name for p in path.parent.iterdir()] == ["ep.json"]  # no temp file left behind
    back = Episode.load(path)
    assert back.case == ep.case and back.dt == ep.dt and back.n_ticks == 4
    for a, b in zip(back.tracks[0].frames, ep.tracks[0].frames, strict=True):
        np.testing.assert_array_equal(a.robot_pos, b.robot_pos)
        np.testing.assert_array_equal(a.obstacles, b.obstacles)
        assert a.reward == b.reward
    assert back.tracks[0].outcome == "success"


def test_load_rejects_other_files(tmp_path):
    missing = tmp_path / "missing.json"
    with pytest.raises(
        ValueError, match=re.escape(f"episode file: {str(missing)!r} does not exist")
    ):
        Episode.load(missing)
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"format": "something-else"}))
    with pytest.raises(
        ValueError, match=re.escape("expected format 'cdplan-episode', got 'something-else'")
    ):
        Episode.load(bad)
    bad.write_text(json.dumps({"format": "cdplan-episode", "version": 99}))
    with pytest.raises(ValueError, match=re.escape("expected version 1, got 99")):
        Episode.load(bad)
    bad.write_text("not json")
    with pytest.raises(ValueError, match=re.escape("is not a JSON episode log")):
        Episode.load(bad)
