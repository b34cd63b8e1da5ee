"""The viewer's GUI: case and planner controls, playback, scrubber, metrics, recording.

:class:`ViewerApp` ties a :class:`~cdplan.viz.ViewerModel` (the episode and its cursor) to a
:class:`~cdplan.viz.SceneView` on one viser server and adds the control panel. The GUI's
callbacks (viser's threads) and the playback loop (:meth:`ViewerApp.run`) go through the same
public methods (:meth:`play`, :meth:`pause`, :meth:`step`, :meth:`reset`, :meth:`seek`,
:meth:`new_episode`, :meth:`save_recording`), which hold one lock, so tests can drive the app
exactly as a user would without a browser.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import viser

from cdplan.sim import available_models

from .._scenarios import SCENARIOS
from ._episode import TrackMetrics
from ._live import CaseSpec, live_model
from ._model import ViewerModel
from ._recording import record_viser, set_camera
from ._scene import SceneStyle, SceneView

#: Dropdown entry that switches to the ``.onnx`` path text box.
ONNX_CHOICE = ".onnx file..."
NO_COMPARE = "none"
#: Labels of the playback button group (one GUI row).
PLAYBACK_BUTTONS = ("Play", "Pause", "Step", "Reset")
MAX_GUI_OBSTACLES = 50
#: Playback speed range, in multiples of real time (``--speed``, the GUI slider).
PLAYBACK_SPEEDS = (0.25, 8.0)


def _fmt_metrics(name: str, m: TrackMetrics, ghost: bool) -> str:
    """Two markdown lines for one track: who and the outcome, then the numbers."""
    dmin = "-" if math.isinf(m.min_distance_m) else f"{m.min_distance_m:.2f} m"
    who = f"{name} (ghost)" if ghost else name
    return (
        f"**{who}**: {m.outcome}  \n"
        f"time {m.time_s:.2f} s · min dist {dmin} · disc. reward {m.discounted_reward:+.3f}"
    )


class ViewerApp:
    """The interactive viewer on ``server``.

    ``model`` is shown first (a loaded episode or a prepared live one); without it, the case
    ``spec`` is run live with ``planners`` (one, or two for compare mode). ``speed`` is the
    playback rate (1 = simulated real time, ``dt`` seconds per tick).
    """

    def __init__(
        self,
        *,
        server: viser.ViserServer,
        spec: CaseSpec | None = None,
        planners: Sequence[str] = ("orca",),
        model: ViewerModel | None = None,
        speed: float = 1.0,
        record_path: str = "episode.viser",
        style: SceneStyle | None = None,
    ) -> None:
        lo, hi = PLAYBACK_SPEEDS
        if not lo <= float(speed) <= hi:
            raise ValueError(f"speed: expected a value in [{lo}, {hi}], got {speed}")
        if model is None and not planners:
            raise ValueError("planners: expected one or two planner names, got none")
        self.server = server
        self.spec = spec or CaseSpec()
        self.planners = list(planners) or ["orca"]
        self.speed = float(speed)
        self.playing = False
        self.scene = SceneView(server, style=style)
        self.lock = threading.RLock()
        self.gui: dict[str, Any] = {}
        self._metrics_text = ""
        self._build_gui(record_path)
        self.load_model(model if model is not None else live_model(self.spec, self.planners))

    # -- GUI ----------------------------------------------------------------------------------
    def _build_gui(self, record_path: str) -> None:
        gui, g = self.server.gui, self.gui
        gui.configure_theme(control_width="medium", show_share_button=False)
        names = available_models()
        choices = [*names, ONNX_CHOICE]
        with gui.add_folder("Playback"):
            g["controls"] = gui.add_button_group("Playback", PLAYBACK_BUTTONS)
            g["speed"] = gui.add_slider(
                "Speed",
                min=PLAYBACK_SPEEDS[0],
                max=PLAYBACK_SPEEDS[1],
                step=0.25,
                initial_value=self.speed,
                hint="1 = simulated real time",
            )
            g["tick"] = gui.add_slider(
                "Time step",
                min=0,
                max=1,
                step=1,
                initial_value=0,
                hint="Scrub through the episode so far",
            )
            g["clock"] = gui.add_markdown("t = 0.00 s")
        with gui.add_folder("Metrics"):
            g["metrics"] = gui.add_markdown("")
        with gui.add_folder("Case"):
            g["scenario"] = gui.add_dropdown(
                "Scenario", SCENARIOS, initial_value=self.spec.scenario
            )
            g["obstacles"] = gui.add_slider(
                "Obstacles",
                min=0,
                max=MAX_GUI_OBSTACLES,
                step=1,
                initial_value=min(self.spec.obstacles, MAX_GUI_OBSTACLES),
            )
            g["seed"] = gui.add_number("Case seed", int(self.spec.seed), min=0, step=1)
            g["index"] = gui.add_number("Case index", int(self.spec.index), min=0, step=1)
            first = self.planners[0] if self.planners[0] in names else ONNX_CHOICE
            g["planner"] = gui.add_dropdown("Planner", choices, initial_value=first)
            g["planner_path"] = gui.add_text(
                "Planner .onnx",
                self.planners[0] if first == ONNX_CHOICE else "",
                visible=first == ONNX_CHOICE,
            )
            second = self.planners[1] if len(self.planners) > 1 else NO_COMPARE
            if second != NO_COMPARE and second not in names:
                second = ONNX_CHOICE
            g["compare"] = gui.add_dropdown(
                "Compare with",
                [NO_COMPARE, *choices],
                initial_value=second,
                hint="A second planner on the same case, drawn as a ghost",
            )
            g["compare_path"] = gui.add_text(
                "Compare .onnx",
                self.planners[1] if second == ONNX_CHOICE else "",
                visible=second == ONNX_CHOICE,
            )
            g["attack_p"] = gui.add_slider(
                "Attack P",
                min=0.0,
                max=1.0,
                step=0.05,
                initial_value=self.spec.attack_p,
                hint="Probability per tick that the planner's robot position is disturbed",
            )
            g["attack_delta"] = gui.add_slider(
                "Attack delta (m)",
                min=0.0,
                max=2.0,
                step=0.05,
                initial_value=self.spec.attack_delta,
                hint="Disturbance radius: uniform in [p - delta, p + delta] per axis",
            )
            g["new"] = gui.add_button("New episode", hint="Run the case above live")
            g["status"] = gui.add_markdown("")
        with gui.add_folder("Display", expand_by_default=False):
            g["trails"] = gui.add_checkbox("Trails", True)
            g["arrows"] = gui.add_checkbox("Velocity arrows", True)
            g["labels"] = gui.add_checkbox("Obstacle labels", True)
        with gui.add_folder("Recording", expand_by_default=False):
            g["record_path"] = gui.add_text("File (.viser)", record_path)
            g["record"] = gui.add_button(
                "Save recording", hint="Run to the end and write .viser + .episode.json"
            )
            g["record_status"] = gui.add_markdown("")

        actions = {"Play": self.play, "Pause": self.pause, "Step": self.step, "Reset": self.reset}
        g["controls"].on_click(lambda event: actions[event.target.value]())
        g["new"].on_click(lambda _: self.new_episode_from_gui())

        @g["record"].on_click
        def _save_recording(_: Any) -> None:  # a handler returns None (this returns the paths)
            self.save_recording(g["record_path"].value)

        @g["speed"].on_update
        def _(event: Any) -> None:
            self.speed = float(event.target.value)

        @g["tick"].on_update
        def _(event: Any) -> None:
            if event.client_id is None:  # our own update from refresh(), not a user drag
                return
            self.pause()
            self.seek(int(event.target.value))

        @g["planner"].on_update
        def _(event: Any) -> None:
            g["planner_path"].visible = event.target.value == ONNX_CHOICE

        @g["compare"].on_update
        def _(event: Any) -> None:
            g["compare_path"].visible = event.target.value == ONNX_CHOICE

        for key, attr in (("trails", "show_trails"), ("arrows", "show_arrows")):
            g[key].on_update(self._display_toggle(attr))

        @g["labels"].on_update
        def _(event: Any) -> None:
            with self.lock:
                self.scene.show_obstacle_labels = bool(event.target.value)
                for lab in self.scene.handles.get("obstacle_labels", []):
                    lab.visible = self.scene.show_obstacle_labels
                self.refresh()

    def _display_toggle(self, attr: str) -> Any:
        def cb(event: Any) -> None:
            with self.lock:
                setattr(self.scene, attr, bool(event.target.value))
                self.refresh()

        return cb

    # -- state --------------------------------------------------------------------------------
    def load_model(self, model: ViewerModel) -> None:
        """Show ``model`` from its tick 0 (replacing the scene), paused."""
        with self.lock:
            self.playing = False
            self.model = model
            set_camera(self.server, model.episode)
            self.scene.setup(model.episode)
            self._metrics_text = ""
            model.seek(0)
            self._case_to_gui(model.episode.case)
            self.refresh()

    def _case_to_gui(self, case: dict[str, Any]) -> None:
        """Show a loaded episode's case in the Case fields (so New episode re-runs it)."""
        g = self.gui
        for key, field in (
            ("scenario", "scenario"),
            ("seed", "seed"),
            ("index", "index"),
            ("attack_p", "attack_p"),
            ("attack_delta", "attack_delta"),
        ):
            if field in case:
                g[key].value = case[field]
        if "obstacles" in case:
            g["obstacles"].value = min(int(case["obstacles"]), MAX_GUI_OBSTACLES)

    def refresh(self) -> None:
        """Redraw the scene at the model's cursor and update the scrubber, clock and metrics."""
        with self.lock:
            m, g = self.model, self.gui
            i = m.cursor
            self.scene.show(i)
            tick = g["tick"]
            tick.max = max(1, m.n_ticks - 1)
            tick.value = i
            end = "" if m.live or i < m.n_ticks - 1 else " (end)"
            g["clock"].content = f"t = {m.time_s():.2f} s, tick {i} of {m.n_ticks - 1}{end}"
            rows = [
                _fmt_metrics(t.name, mt, k > 0)
                for k, (t, mt) in enumerate(zip(m.episode.tracks, m.metrics(), strict=True))
            ]
            text = "\n\n".join(rows)
            if text != self._metrics_text:
                g["metrics"].content = text
                self._metrics_text = text

    def play(self) -> None:
        with self.lock:
            if self.model.at_end:
                self.model.seek(0)
            self.playing = True

    def pause(self) -> None:
        with self.lock:
            self.playing = False

    def step(self) -> bool:
        """Pause and move one tick; False at the end of the episode."""
        with self.lock:
            self.playing = False
            moved = self.model.advance()
            self.refresh()
            return moved

    def reset(self) -> None:
        """Pause and go back to tick 0 (the episode so far is kept for scrubbing)."""
        with self.lock:
            self.playing = False
            self.model.seek(0)
            self.refresh()

    def seek(self, index: int) -> int:
        with self.lock:
            i = self.model.seek(index)
            self.refresh()
            return i

    def tick(self) -> bool:
        """One playback tick: advance if playing; stops playing at the end."""
        with self.lock:
            if not self.playing:
                return False
            moved = self.model.advance()
            if not moved or self.model.at_end:
                self.playing = False
            self.refresh()
            return moved

    def _gui_planners(self) -> list[str]:
        g = self.gui
        out = []
        for key, path_key in (("planner", "planner_path"), ("compare", "compare_path")):
            choice = g[key].value
            if choice == NO_COMPARE:
                continue
            if choice == ONNX_CHOICE:
                path = g[path_key].value.strip()
                if not path:
                    raise ValueError(f"{key}: choose a planner or type the path of an .onnx file")
                choice = path
            out.append(choice)
        return out

    def new_episode_from_gui(self) -> None:
        """Build the case and planners from the GUI fields and run them live."""
        g = self.gui
        try:
            spec = CaseSpec(
                scenario=g["scenario"].value,
                obstacles=int(g["obstacles"].value),
                seed=int(g["seed"].value),
                index=int(g["index"].value),
                attack_p=float(g["attack_p"].value),
                attack_delta=float(g["attack_delta"].value),
            )
            self.new_episode(spec, self._gui_planners())
        except ValueError as exc:
            g["status"].content = f"**Error:** {exc}"
            return
        g["status"].content = ""

    def new_episode(self, spec: CaseSpec, planners: Sequence[str]) -> None:
        """Run ``planners`` live on the case ``spec`` (raises ``ValueError`` on bad input)."""
        model = live_model(spec, planners)
        with self.lock:
            self.spec, self.planners = spec, list(planners)
            self.load_model(model)

    def save_recording(self, path: str | Path) -> tuple[Path, Path] | None:
        """Run the episode to its end and write ``path`` (.viser) and its episode log."""
        g = self.gui
        try:
            with self.lock:
                self.model.run_to_end()
                episode = self.model.episode
                out = record_viser(episode, path, style=self.scene.style)
                self.refresh()
        except (ValueError, OSError) as exc:
            g["record_status"].content = f"**Error:** {exc}"
            return None
        g["record_status"].content = f"Wrote `{out[0]}` and `{out[1].name}`"
        return out

    # -- loop ---------------------------------------------------------------------------------
    def run(self, stop: threading.Event | None = None) -> None:
        """Playback loop: one tick every ``dt / speed`` seconds while playing, until ``stop``."""
        stop = stop or threading.Event()
        while not stop.is_set():
            t0 = time.monotonic()
            try:
                self.tick()
            except Exception as exc:  # a failing planner must not kill the viewer: show it
                self.playing = False
                self.gui["status"].content = f"**Error while playing:** {exc}"
            period = self.model.episode.dt / self.speed if self.playing else 0.05
            stop.wait(max(0.0, period - (time.monotonic() - t0)))
