"""Live MAVLink flights in the viewer: the bridge's on_tick hook drawn at altitude."""

from __future__ import annotations

import numpy as np
import pytest

from cdplan.bridges.mavlink import TickState
from cdplan.cli import main
from cdplan.viz._flight import FlightView
from cdplan.viz._recording import free_port


def _state(t: float, y: float, alt: float, n_obst: int) -> TickState:
    obst = np.array([[1.0 + i, y, 0.0, 0.5, 0.3] for i in range(n_obst)]).reshape(-1, 5)
    return TickState(
        t_s=t,
        phase="plan",
        pos_world=np.array([0.0, y]),
        vel_world=np.array([0.0, 1.0]),
        altitude_m=alt,
        goal_world=np.array([0.0, 4.0]),
        obstacles_world=obst,
        velocity_world=np.array([0.0, 1.0]),
        min_separation_m=0.7 if n_obst else None,
    )


def test_on_tick_draws_the_flight_at_altitude(server):
    view = FlightView(server=server, name="cd-lstm-rl", radius=0.3)
    view.on_tick(_state(0.0, -4.0, 0.0, 0))
    view.on_tick(_state(0.25, -3.75, 1.0, 2))
    view.on_tick(_state(0.5, -3.5, 2.0, 3))
    frames = view.episode.tracks[0].frames
    assert len(frames) == 3 and view.ticks == 3
    robot = view.scene.handles["robots"][0]["frame"]
    np.testing.assert_allclose(robot.position, (0.0, -3.5, 2.0), atol=1e-6)
    pos = view.scene.handles["obstacles"].batched_positions
    assert pos.shape == (3, 3)
    np.testing.assert_allclose(pos[:, 2], 2.0)  # in our band: drawn at our altitude
    assert "**cd-lstm-rl**: plan" in view.status.content
    assert "altitude 2.00 m · 3 obstacles" in view.status.content
    assert "min separation 0.70 m" in view.status.content


@pytest.mark.slow
def test_cdplan_mavlink_mock_view(monkeypatch):
    """``cdplan mavlink --mock px4 --view`` end to end: every tick reaches the viewer."""
    views: list[FlightView] = []
    close = FlightView.close

    def keep(self: FlightView) -> None:
        views.append(self)
        close(self)

    monkeypatch.setattr(FlightView, "close", keep)
    code = main(
        [
            "mavlink", "--mock", "px4", "--planner", "orca", "--quiet",
            "--view", "--view-port", str(free_port()),
            "--obstacles", "2", "--start", "0,-1.5", "--goal", "0,1.5", "--altitude", "1.5",
            "--mock-arg=--heartbeat-rate=5", "--mock-arg=--crossing-radius=2",
            "--mock-arg=--obstacle-altitude=1.5", "--mock-arg=--vehicle-visible",
        ]
    )  # fmt: skip
    assert code == 0
    (view,) = views
    frames = view.episode.tracks[0].frames
    assert len(frames) == view.ticks > 10
    assert max(f.robot_alt for f in frames) == pytest.approx(1.5, abs=0.2)
    assert max(f.obstacles.shape[0] for f in frames) == 2
    np.testing.assert_allclose(frames[-1].robot_pos, (0.0, 1.5), atol=0.35)
