"""The 3D scene: draws an :class:`~cdplan.viz.Episode` at one tick on a viser server.

World frame (x, y) maps to viser's (x, y) with z up (metres). Bodies are upright cylinders of
their true radius standing on the ground grid; obstacles are one batched mesh (one message moves
all of them, so 50 stay smooth), trails one line-segment node, velocity arrows one arrow node.
Every tick's updates go out inside one ``server.atomic()`` block so the browser never shows a
half-updated frame. Static geometry is drawn once per episode: walls as thin grey boxes along
their segments, pillars as grey cylinders of their radius (static: no label, arrow or trail).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import viser

from ._episode import Episode, Frame, Track

#: Robot colours: the first planner red (the paper's Fig. 4 robot), the second (ghost) blue.
ROBOT_COLORS = ((220, 40, 40), (40, 90, 230))
#: Obstacle colours (matplotlib's tab10, its red swapped for ochre so no obstacle looks like
#: the robot), cycled by obstacle index as in the paper's Fig. 4.
OBSTACLE_COLORS = np.array(
    [
        (31, 119, 180),
        (255, 127, 14),
        (44, 160, 44),
        (148, 103, 189),
        (140, 86, 75),
        (227, 119, 194),
        (127, 127, 127),
        (188, 189, 34),
        (23, 190, 207),
        (190, 140, 40),
    ],
    dtype=np.float64,
)
_WHITE = np.array([255.0, 255.0, 255.0])
#: Colour of static geometry (walls and pillars): grey, unlike any pedestrian.
STATIC_COLOR = (110, 110, 120)
_IDENTITY = (1.0, 0.0, 0.0, 0.0)


@dataclass(frozen=True, slots=True)
class SceneStyle:
    """Sizes of the drawing (metres, seconds) and how the trails fade."""

    robot_height: float = 0.5
    obstacle_height: float = 1.0
    ghost_opacity: float = 0.45
    #: Obstacle trails show this many past ticks; robot trails show the whole episode.
    obstacle_trail_ticks: int = 16
    #: How far toward white the oldest trail segment fades (0 = no fading, 1 = white).
    trail_fade: float = 0.75
    #: Velocity arrows show where a body will be in this many seconds.
    arrow_seconds: float = 1.0
    trail_thickness: float = 0.06
    wall_height: float = 1.2
    wall_thickness: float = 0.08


def _unit_cylinder(sections: int = 24) -> tuple[np.ndarray, np.ndarray]:
    """Vertices/faces of a closed cylinder of radius 1 standing on z = 0 with height 1."""
    ang = np.linspace(0.0, 2.0 * np.pi, sections, endpoint=False)
    ring = np.stack([np.cos(ang), np.sin(ang)], axis=1)
    bottom = np.concatenate([ring, np.zeros((sections, 1))], axis=1)
    top = np.concatenate([ring, np.ones((sections, 1))], axis=1)
    centers = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    vertices = np.concatenate([bottom, top, centers]).astype(np.float32)
    cb, ct = 2 * sections, 2 * sections + 1
    faces = []
    for i in range(sections):
        j = (i + 1) % sections
        faces += [(i, j, sections + j), (i, sections + j, sections + i)]  # side, outward
        faces += [(cb, j, i), (ct, sections + i, sections + j)]  # bottom down, top up
    return vertices, np.asarray(faces, dtype=np.uint32)


def _faded(color: np.ndarray, age: np.ndarray, fade: float) -> np.ndarray:
    """Colour per age in [0, 1] (0 = newest): blends toward white by ``fade * age``."""
    w = (np.clip(age, 0.0, 1.0) * fade)[:, None]
    return color[None, :] * (1.0 - w) + _WHITE[None, :] * w


class SceneView:
    """Owns the scene nodes of one episode on ``server`` and moves them to a tick.

    Build with :meth:`setup` (once per episode), then call :meth:`show` with a tick index.
    ``handles`` exposes the nodes by role so tests can check what a browser would get.
    """

    def __init__(
        self, server: viser.ViserServer, *, style: SceneStyle | None = None, root: str = "/cdplan"
    ) -> None:
        self.server = server
        self.style = style or SceneStyle()
        self.root = root
        self.episode: Episode | None = None
        self.show_obstacle_labels = True
        self.show_trails = True
        self.show_arrows = True
        self.handles: dict[str, Any] = {}
        self._robot_handles: list[dict[str, Any]] = []
        self._obstacle_labels: list[Any] = []
        self._n_obstacles = -1
        self._mesh = _unit_cylinder()

    # -- building -----------------------------------------------------------------------------
    def setup(self, episode: Episode, *, extent: float | None = None) -> None:
        """Replace whatever was drawn by the nodes for ``episode`` and show its tick 0.

        ``extent`` is the half-width (m) of the ground grid; by default it covers every
        position in the episode plus a 1 m margin.
        """
        self.clear()
        self.episode = episode
        s = self.server.scene
        if extent is None:
            extent = _extent(episode)
        size = 2.0 * float(np.ceil(extent))
        self.handles["grid"] = s.add_grid(
            f"{self.root}/ground",
            width=size,
            height=size,
            plane="xy",
            cell_size=0.5,
            section_size=1.0,
            shadow_opacity=0.1,
        )
        self._add_static(episode)
        for k, track in enumerate(episode.tracks):
            self._robot_handles.append(self._add_robot(k, track))
        self.handles["robots"] = self._robot_handles
        self.handles["trails"] = s.add_line_segments(
            f"{self.root}/trails",
            np.zeros((1, 2, 3), np.float32),
            (200, 200, 200),
            thickness=self.style.trail_thickness,
        )
        self.handles["arrows"] = s.add_arrows(
            f"{self.root}/arrows",
            np.zeros((1, 2, 3), np.float32),
            (30, 30, 30),
            shaft_radius=0.025,
            head_radius=0.07,
            head_length=0.15,
        )
        self.show(0)

    def _add_static(self, episode: Episode) -> None:
        """Walls (thin boxes) and pillars (cylinders), under one parent node."""
        s, st = self.server.scene, self.style
        self.handles["static"] = s.add_frame(f"{self.root}/static", show_axes=False)
        walls, pillars = [], []
        for i, (x1, y1, x2, y2) in enumerate(episode.walls.tolist()):
            length = max(float(np.hypot(x2 - x1, y2 - y1)), 1e-3)
            yaw = float(np.arctan2(y2 - y1, x2 - x1))
            walls.append(
                s.add_box(
                    f"{self.root}/static/wall{i}",
                    color=STATIC_COLOR,
                    dimensions=(length, st.wall_thickness, st.wall_height),
                    wxyz=(float(np.cos(yaw / 2)), 0.0, 0.0, float(np.sin(yaw / 2))),
                    position=((x1 + x2) / 2, (y1 + y2) / 2, st.wall_height / 2),
                )
            )
        for i, (x, y, r) in enumerate(episode.pillars.tolist()):
            pillars.append(
                s.add_cylinder(
                    f"{self.root}/static/pillar{i}",
                    radius=max(r, 1e-3),
                    height=st.wall_height,
                    color=STATIC_COLOR,
                    position=(x, y, st.wall_height / 2),
                )
            )
        self.handles["walls"], self.handles["pillars"] = walls, pillars

    def _add_robot(self, k: int, track: Track) -> dict[str, Any]:
        s, st = self.server.scene, self.style
        color = ROBOT_COLORS[k % len(ROBOT_COLORS)]
        ghost = k > 0
        opacity = st.ghost_opacity if ghost else None
        base = f"{self.root}/robot{k}"
        frame = s.add_frame(base, show_axes=False)
        body = s.add_cylinder(
            f"{base}/body",
            radius=max(track.radius, 1e-3),
            height=st.robot_height,
            color=color,
            opacity=opacity,
            position=(0.0, 0.0, st.robot_height / 2.0),
        )
        # The ghost's label hangs below its body so the two never overlap at the shared start.
        label = s.add_label(
            f"{base}/label",
            f"{track.name}{' (ghost)' if ghost else ''}",
            position=(0.0, 0.0, 0.0 if ghost else st.robot_height + 0.25),
            anchor="top-center" if ghost else "bottom-center",
        )
        gx, gy = (float(v) for v in track.goal)
        goal = s.add_cylinder(
            f"{self.root}/goal{k}",
            radius=max(track.radius, 0.05),
            height=0.02,
            color=(40, 170, 60),
            opacity=0.6,
            position=(gx, gy, 0.01),
        )
        goal_label = s.add_label(
            f"{self.root}/goal{k}/label",
            "goal" if k == 0 else f"goal ({track.name})",
            position=(0.0, 0.0, 0.1),
            anchor="top-center",
            visible=k == 0 or not np.allclose(track.goal, self._first_goal()),
        )
        perceived = s.add_icosphere(
            f"{self.root}/perceived{k}",
            radius=0.08,
            color=(255, 170, 0),
            position=(0.0, 0.0, st.robot_height),
            visible=False,
        )
        return {
            "frame": frame,
            "body": body,
            "label": label,
            "goal": goal,
            "goal_label": goal_label,
            "perceived": perceived,
        }

    def _first_goal(self) -> np.ndarray:
        assert self.episode is not None  # internal: set by setup() before robots are added
        return self.episode.tracks[0].goal

    def _ensure_obstacles(self, n: int) -> None:
        """(Re)create the batched obstacle mesh and the labels when the count changes."""
        if n == self._n_obstacles:
            return
        s = self.server.scene
        old = self.handles.pop("obstacles", None)
        if old is not None:
            old.remove()
        for lab in self._obstacle_labels:
            lab.remove()
        self._obstacle_labels = []
        self.handles["obstacle_labels"] = self._obstacle_labels
        self._n_obstacles = n
        if n == 0:
            return
        colors = OBSTACLE_COLORS[np.arange(n) % len(OBSTACLE_COLORS)].astype(np.uint8)
        verts, faces = self._mesh
        self.handles["obstacles"] = s.add_batched_meshes_simple(
            f"{self.root}/obstacles",
            verts,
            faces,
            batched_wxyzs=np.tile(np.array(_IDENTITY, np.float32), (n, 1)),
            batched_positions=np.zeros((n, 3), np.float32),
            batched_scales=np.ones((n, 3), np.float32),
            batched_colors=colors,
            lod="off",
        )
        self._obstacle_labels = [
            s.add_label(
                f"{self.root}/obstacle_labels/{i + 1}",
                str(i + 1),
                anchor="bottom-center",
                visible=self.show_obstacle_labels,
            )
            for i in range(n)
        ]
        self.handles["obstacle_labels"] = self._obstacle_labels

    def clear(self) -> None:
        """Remove every node this view created."""
        for h in self._robot_handles:
            for key in ("frame", "goal", "perceived"):  # removing a parent removes its children
                h[key].remove()
        for lab in self._obstacle_labels:
            lab.remove()
        for key in ("grid", "trails", "arrows", "obstacles", "static"):
            node = self.handles.pop(key, None)
            if node is not None:
                node.remove()
        self._robot_handles, self._obstacle_labels = [], []
        self.handles = {}
        self._n_obstacles = -1
        self.episode = None

    # -- per tick -----------------------------------------------------------------------------
    def obstacle_frame(self, index: int) -> Frame:
        """The frame whose obstacles are drawn at tick ``index``.

        Track 0 while it has a frame at that tick, else the longest track. With the robot
        invisible to the obstacles (the paper's setting) both tracks hold the same obstacles.
        """
        assert self.episode is not None  # internal: show() checks first
        tracks = self.episode.tracks
        if index < len(tracks[0].frames):
            return tracks[0].frames[index]
        return max(tracks, key=lambda t: len(t.frames)).frame(index)

    def show(self, index: int) -> None:
        """Move every node to tick ``index`` (clamped to the episode), in one atomic update."""
        if self.episode is None:
            raise ValueError("scene: call setup(episode) before show(index)")
        ep, st = self.episode, self.style
        index = min(max(int(index), 0), ep.n_ticks - 1)
        of = self.obstacle_frame(index)
        obst = of.obstacles
        n = obst.shape[0]
        obst_z = np.zeros(n) if of.obstacles_alt is None else of.obstacles_alt
        with self.server.atomic():
            self._ensure_obstacles(n)
            if n:
                pos = np.zeros((n, 3), np.float32)
                pos[:, :2] = obst[:, :2]
                pos[:, 2] = obst_z
                scales = np.empty((n, 3), np.float32)
                scales[:, 0] = scales[:, 1] = np.maximum(obst[:, 4], 1e-3)
                scales[:, 2] = st.obstacle_height
                mesh = self.handles["obstacles"]
                mesh.batched_positions = pos
                mesh.batched_scales = scales
                if self.show_obstacle_labels:
                    for i, lab in enumerate(self._obstacle_labels):
                        lab.position = (
                            float(obst[i, 0]),
                            float(obst[i, 1]),
                            float(obst_z[i] + st.obstacle_height + 0.05),
                        )
            arrows: list[np.ndarray] = []
            arrow_colors: list[np.ndarray] = []
            for k, (track, h) in enumerate(zip(ep.tracks, self._robot_handles, strict=True)):
                f = track.frame(index)
                x, y = (float(v) for v in f.robot_pos)
                h["frame"].position = (x, y, f.robot_alt)
                if f.perceived_pos is not None and index < len(track.frames):
                    px, py = (float(v) for v in f.perceived_pos)
                    h["perceived"].position = (px, py, f.robot_alt + st.robot_height)
                    h["perceived"].visible = True
                else:
                    h["perceived"].visible = False
                z = f.robot_alt + st.robot_height + 0.05
                tip = f.robot_pos + f.robot_vel * st.arrow_seconds
                arrows.append(np.array([[x, y, z], [tip[0], tip[1], z]]))
                arrow_colors.append(np.array(ROBOT_COLORS[k % len(ROBOT_COLORS)], float))
            for i in range(n):
                z = obst_z[i] + st.obstacle_height + 0.05
                p, v = obst[i, :2], obst[i, 2:4] * st.arrow_seconds
                arrows.append(np.array([[p[0], p[1], z], [p[0] + v[0], p[1] + v[1], z]]))
                arrow_colors.append(OBSTACLE_COLORS[i % len(OBSTACLE_COLORS)])
            if self.show_arrows:
                self.handles["arrows"].points = np.asarray(arrows, np.float32)
                self.handles["arrows"].colors = np.asarray(arrow_colors).astype(np.uint8)
            self.handles["arrows"].visible = self.show_arrows
            if self.show_trails:
                pts, cols = self._trails(index)
                self.handles["trails"].points = pts
                self.handles["trails"].colors = cols
            self.handles["trails"].visible = self.show_trails

    def _trails(self, index: int) -> tuple[np.ndarray, np.ndarray]:
        """Line segments (M, 2, 3) and per-point colours (M, 2, 3) of every trail up to tick."""
        assert self.episode is not None
        st = self.style
        segs: list[np.ndarray] = []
        cols: list[np.ndarray] = []
        lift = 0.02  # just above the grid so the lines are not z-fighting with it
        for k, track in enumerate(self.episode.tracks):
            last = min(index, len(track.frames) - 1)
            if last < 1:
                continue
            xy = np.array([f.robot_pos for f in track.frames[: last + 1]])
            z = np.array([f.robot_alt for f in track.frames[: last + 1]]) + lift
            p = np.concatenate([xy, z[:, None]], axis=1)
            segs.append(np.stack([p[:-1], p[1:]], axis=1))
            age = (last - np.arange(last + 1)) / max(last, 1)
            c = _faded(np.array(ROBOT_COLORS[k % len(ROBOT_COLORS)], float), age, st.trail_fade)
            cols.append(np.stack([c[:-1], c[1:]], axis=1))
        first = max(0, index - st.obstacle_trail_ticks)
        window = [self.obstacle_frame(i) for i in range(first, index + 1)]
        n = window[-1].obstacles.shape[0]
        if len(window) >= 2 and n and all(w.obstacles.shape[0] == n for w in window):
            xy = np.stack([w.obstacles[:, :2] for w in window], axis=1)  # (n, T, 2)
            z = np.stack(
                [np.zeros(n) if w.obstacles_alt is None else w.obstacles_alt for w in window],
                axis=1,
            )
            p = np.concatenate([xy, z[:, :, None] + lift], axis=2)
            T = p.shape[1]
            age = (T - 1 - np.arange(T)) / st.obstacle_trail_ticks
            for i in range(n):
                segs.append(np.stack([p[i, :-1], p[i, 1:]], axis=1))
                c = _faded(OBSTACLE_COLORS[i % len(OBSTACLE_COLORS)], age, st.trail_fade)
                cols.append(np.stack([c[:-1], c[1:]], axis=1))
        if not segs:  # viser needs at least one segment; a zero-length one draws nothing
            return np.zeros((1, 2, 3), np.float32), np.full((1, 2, 3), 255, np.uint8)
        return (
            np.concatenate(segs).astype(np.float32),
            np.concatenate(cols).round().astype(np.uint8),
        )


def _extent(episode: Episode) -> float:
    """Half-width (m) of a square around the origin that holds every body and the static
    geometry, plus 1 m."""
    m = 1.0
    if episode.walls.shape[0]:
        m = max(m, float(np.max(np.abs(episode.walls))))
    if episode.pillars.shape[0]:
        m = max(m, float(np.max(np.abs(episode.pillars[:, :2]) + episode.pillars[:, 2:3])))
    for t in episode.tracks:
        m = max(m, float(np.max(np.abs(t.goal))) + t.radius)
        for f in t.frames:
            m = max(m, float(np.max(np.abs(f.robot_pos))) + t.radius)
            if f.obstacles.shape[0]:
                m = max(m, float(np.max(np.abs(f.obstacles[:, :2]) + f.obstacles[:, 4:5])))
    return m + 1.0
