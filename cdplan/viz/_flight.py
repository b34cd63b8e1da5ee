"""Live view of a MAVLink flight: an ``on_tick`` hook for the MAVLink bridge.

``cdplan mavlink --view`` passes :meth:`FlightView.on_tick` to the bridge. Every tick it logs
the bridge's :class:`~cdplan.bridges.mavlink.TickState` (planner frame: x = East,
y = North, metres) as a :class:`~cdplan.viz.Frame` and draws it: the vehicle and the obstacle
vehicles at their altitude (metres above the EKF origin), trails, velocity arrows, the goal,
plus a status panel (phase, time, altitude, minimum separation). The hook never raises into the
flight (the bridge records hook errors as events anyway) and costs about one scene update.
"""

from __future__ import annotations

import contextlib
import io
import math
import threading
from typing import Any

import numpy as np
import viser

from ._episode import Episode, Frame, Track
from ._recording import set_camera
from ._scene import SceneStyle, SceneView

FLIGHT_STYLE = SceneStyle(robot_height=0.25, obstacle_height=0.25)


class FlightView:
    """Draws a live flight on ``server``; create with :meth:`serve` or pass a server."""

    def __init__(
        self,
        *,
        server: viser.ViserServer,
        name: str = "vehicle",
        radius: float = 0.3,
        v_pref: float = 1.0,
        dt: float = 0.25,
        style: SceneStyle | None = None,
    ) -> None:
        self.server = server
        self.name, self.radius, self.v_pref, self.dt = name, float(radius), float(v_pref), dt
        # Flat discs, not pedestrian columns: these are aircraft at their altitude.
        self.scene = SceneView(server, style=style or FLIGHT_STYLE)
        self.episode: Episode | None = None
        self.lock = threading.Lock()
        self.ticks = 0
        server.gui.configure_theme(show_share_button=False)
        with server.gui.add_folder("Flight"):
            self.status = server.gui.add_markdown("waiting for the first tick")

    @classmethod
    def serve(cls, *, host: str = "127.0.0.1", port: int = 8080, **kwargs: Any) -> FlightView:
        """Start a viser server on ``host``/``port`` (the next free port if taken)."""
        with contextlib.redirect_stdout(io.StringIO()):  # viser's banner; we print the URL
            server = viser.ViserServer(host=host, port=port, verbose=False)
        return cls(server=server, **kwargs)

    @property
    def url(self) -> str:
        return f"http://{self.server.get_host()}:{self.server.get_port()}"

    def on_tick(self, state: Any) -> None:
        """The bridge's hook: log ``state`` (a ``TickState``) and draw it."""
        alt = float(state.altitude_m)
        obst = np.asarray(state.obstacles_world, dtype=np.float64).reshape(-1, 5)
        # Obstacle altitudes when the bridge reports them; else they fly in our band.
        obst_alt = getattr(state, "obstacles_alt_m", None)
        obst_alt = np.full(obst.shape[0], alt) if obst_alt is None else np.asarray(obst_alt)
        frame = Frame.create(
            t=float(state.t_s),
            robot_pos=state.pos_world,
            robot_vel=state.vel_world,
            robot_alt=alt,
            obstacles=obst,
            obstacles_alt=obst_alt,
            min_distance_so_far=state.min_separation_m,
        )
        with self.lock:
            if self.episode is None:
                track = Track(
                    name=self.name,
                    goal=state.goal_world,
                    radius=self.radius,
                    v_pref=self.v_pref,
                    frames=[frame],
                )
                self.episode = Episode(dt=self.dt, tracks=[track], case={"source": "mavlink"})
                set_camera(self.server, self.episode)
                # The flight area is unknown up front: a grid around start and goal.
                self.scene.setup(self.episode)
            else:
                self.episode.tracks[0].frames.append(frame)
                self.scene.show(len(self.episode.tracks[0].frames) - 1)
            self.ticks += 1
            sep = state.min_separation_m
            sep_text = "-" if sep is None or not math.isfinite(sep) else f"{sep:.2f} m"
            self.status.content = (
                f"**{self.name}**: {state.phase}  \n"
                f"t = {state.t_s:.2f} s · altitude {alt:.2f} m · {obst.shape[0]} obstacles  \n"
                f"min separation {sep_text}"
            )

    def close(self) -> None:
        with contextlib.redirect_stdout(io.StringIO()):
            self.server.stop()
