"""``Planner``: the embeddable runtime. numpy + onnxruntime only.

The exported graph is the whole decision (feature rotation, obstacle ordering, constant-velocity
lookahead, reward, value network, argmax). The planner only validates the observation, keeps the
history the model's state spec asks for (:class:`~cdplan.runtime.HistoryBuffer`, which also owns
the first-tick rule), packs the inputs with :func:`~cdplan.runtime.pack_inputs` into
preallocated arrays (robot-centred, float64 before the cast) and makes one ``session.run`` per
call.
The same input names work from onnxruntime's C/C++ API (docs/runtime.md).

Outside the arena (docs/runtime.md): before packing, :meth:`Planner.step` checks ``v_pref``
and ``radius`` against the model's trained ranges, answers ``reached`` (zero velocity, no graph
run) within the goal tolerance, and replaces a goal beyond the trained goal distance by the
moving carrot of :func:`cdplan.runtime.intermediate_goal`.

A planner is not thread-safe: use one per thread (sessions are cheap to share via
:meth:`Planner.from_session`).
"""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Mapping, Sequence
from importlib import resources
from pathlib import Path
from typing import Any, NoReturn

import numpy as np

from ._command import Command
from ._goal import goal_reached, intermediate_goal
from ._history import HistoryBuffer
from ._layout import OUTPUT_NAMES, pack_inputs
from ._model_spec import METADATA_KEY, RANGE_RTOL, ModelSpec
from ._observation import Observation, as_observation
from ._obstacle_range import within_range

#: Bundled model name -> file in ``cdplan/models``.
BUNDLED_MODELS: dict[str, str] = {"cd-lstm-rl": "cd-lstm-rl.onnx", "lstm-rl": "lstm-rl.onnx"}
#: What ``Planner.load()`` loads: the causal (CD-DRL-MP) LSTM-RL planner.
DEFAULT_MODEL = "cd-lstm-rl"

ObservationLike = Observation | Mapping[str, Any]
#: Default carrot distance as a share of the trained goal distance (docs/runtime.md: measured on
#: validation long routes and open-space goals, see docs/design-decisions.md).
CARROT_FRACTION = 0.75


def _stop_command(*, reached: bool) -> Command:
    v = np.zeros(2)
    v.flags.writeable = False
    return Command(velocity=v, action=0, q=None, reached=reached)


_STOP = _stop_command(reached=False)
_REACHED = _stop_command(reached=True)


def bundled_model_path(name: str) -> Path:
    """Path of a bundled model (``"cd-lstm-rl"`` or ``"lstm-rl"``); the file may be absent."""
    if name not in BUNDLED_MODELS:
        raise ValueError(
            f"model: expected a bundled name {sorted(BUNDLED_MODELS)} or a path, got {name!r}"
        )
    return Path(str(resources.files("cdplan") / "models" / BUNDLED_MODELS[name]))


def _resolve_model(model: str | os.PathLike[str] | None) -> Path:
    if model is None:
        model = DEFAULT_MODEL
    if isinstance(model, str) and model in BUNDLED_MODELS:
        path = bundled_model_path(model)
        if not path.is_file():
            raise FileNotFoundError(
                f"model: bundled planner {model!r} is not installed (expected {path})"
            )
        return path
    path = Path(model)
    if not path.is_file():
        raise FileNotFoundError(
            f"model: no such file {str(path)!r} (bundled names: {sorted(BUNDLED_MODELS)})"
        )
    return path


def _session_options(threads: int) -> Any:
    import onnxruntime as ort

    so = ort.SessionOptions()
    so.intra_op_num_threads = threads
    so.inter_op_num_threads = 1
    so.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    so.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
    so.log_severity_level = 3  # errors only: no per-session warnings in the robot's log
    return so


def _model_spec_from_session(session: Any, source: str) -> ModelSpec:
    meta = session.get_modelmeta().custom_metadata_map
    if METADATA_KEY not in meta:
        raise ValueError(
            f"model {source}: missing metadata {METADATA_KEY!r}; not a cdplan planner graph "
            f"(export one with `cdplan export`)"
        )
    try:
        spec = ModelSpec.from_json(meta[METADATA_KEY])
    except ValueError as exc:
        raise ValueError(f"model {source}: {exc}") from None
    inputs = [i.name for i in session.get_inputs()]
    if tuple(inputs) != spec.input_names:
        raise ValueError(
            f"model {source}: unknown input names {inputs}; its spec (state {spec.state_name!r}) "
            f"needs {list(spec.input_names)}"
        )
    outputs = [o.name for o in session.get_outputs()]
    if tuple(outputs[:3]) != OUTPUT_NAMES:
        raise ValueError(
            f"model {source}: unknown output names {outputs}; expected {list(OUTPUT_NAMES)}"
        )
    return spec


class Planner:
    """Turns observations into velocity commands with one exported planner graph.

    Build with :meth:`load` (bundled name or .onnx path) or :meth:`from_session`. Each tick call
    :meth:`step` with the robot's observation (an :class:`~cdplan.runtime.Observation` or the
    env's mapping layout); call :meth:`reset` at the start of each episode. :meth:`step_batch`
    decides for several robots at once (robot i = observation i, each with its own history).
    """

    def __init__(
        self,
        *,
        session: Any,
        spec: ModelSpec,
        source: str = "<session>",
        goal_tolerance: float | None = None,
        carrot_m: float | None = None,
        obstacle_range_m: float | None = None,
    ) -> None:
        self._session = session
        self.spec = spec
        self.source = source
        if goal_tolerance is not None and not (
            math.isfinite(goal_tolerance) and goal_tolerance >= 0
        ):
            raise ValueError(
                f"goal_tolerance: expected None (the robot radius) or a finite value >= 0 m, "
                f"got {goal_tolerance}"
            )
        #: Arrival distance (m); None = each observation's robot radius (the training rule).
        self.goal_tolerance = goal_tolerance
        if carrot_m is None:
            carrot_m = CARROT_FRACTION * spec.goal_range_m
        if not (math.isfinite(carrot_m) and 0 < carrot_m <= spec.goal_range_m):
            raise ValueError(
                f"carrot_m: expected a distance in (0, {spec.goal_range_m}] m (the model's "
                f"trained goal distance), got {carrot_m}"
            )
        #: How far ahead (m) the moving carrot of a far goal sits.
        self.carrot_m = float(carrot_m)
        if obstacle_range_m is None:
            obstacle_range_m = spec.obstacle_range_m or math.inf
        if not obstacle_range_m > 0:  # NaN fails this too
            raise ValueError(
                f"obstacle_range_m: expected a distance > 0 m (math.inf: every obstacle), "
                f"got {obstacle_range_m}"
            )
        #: Obstacles (centres) and walls (nearest points) farther than this (m) from the robot
        #: are left out of what the graph sees; ``math.inf``: none.
        self.obstacle_range_m = float(obstacle_range_m)
        lo, hi = spec.v_pref_interval
        self._v_pref_lim = (lo * (1 - RANGE_RTOL), hi * (1 + RANGE_RTOL))
        lo, hi = spec.radius_interval
        self._radius_lim = (lo * (1 - RANGE_RTOL), hi * (1 + RANGE_RTOL))
        self._history = self._new_history()
        self._batch_history: list[HistoryBuffer] = []
        self._feeds: dict[tuple[int, ...], dict[str, np.ndarray]] = {}
        self._outputs = list(OUTPUT_NAMES)

    # ----------------------------------------------------------------- construction
    @classmethod
    def load(
        cls,
        model: str | os.PathLike[str] | None = None,
        *,
        threads: int = 1,
        goal_tolerance: float | None = None,
        carrot_m: float | None = None,
        obstacle_range_m: float | None = None,
    ) -> Planner:
        """Load a planner: ``None`` = the bundled causal planner (:data:`DEFAULT_MODEL`), a
        bundled name (``"cd-lstm-rl"`` causal, ``"lstm-rl"`` non-causal) or a path to a .onnx.

        ``threads``: onnxruntime intra-op threads (default 1: a planner tick is small and one
        thread has the lowest latency; inter-op threads are always 1, execution sequential).
        ``goal_tolerance``: arrival distance in m (default: the robot radius, the training
        success rule). ``carrot_m``: distance of the far-goal carrot (default
        :data:`CARROT_FRACTION` of the model's trained goal distance). ``obstacle_range_m``:
        obstacles and walls farther than this from the robot are left out (default: the
        spec's obstacle range, none for files before format 5; ``math.inf``: keep every one).
        Raises ``FileNotFoundError`` for a missing file and ``ValueError`` for a file that is
        not a cdplan planner graph this version understands (the message says why).
        """
        import onnxruntime as ort

        if isinstance(threads, bool) or not isinstance(threads, int) or threads < 1:
            raise ValueError(f"threads: expected an integer >= 1, got {threads!r}")
        path = _resolve_model(model)
        try:
            session = ort.InferenceSession(
                str(path),
                sess_options=_session_options(threads),
                providers=["CPUExecutionProvider"],
            )
        except Exception as exc:  # onnxruntime raises its own types for corrupt / non-ONNX files
            raise ValueError(f"model {str(path)!r}: not a loadable ONNX file ({exc})") from None
        spec = _model_spec_from_session(session, repr(str(path)))
        return cls(
            session=session,
            spec=spec,
            source=str(path),
            goal_tolerance=goal_tolerance,
            carrot_m=carrot_m,
            obstacle_range_m=obstacle_range_m,
        )

    @classmethod
    def from_session(
        cls,
        session: Any,
        *,
        goal_tolerance: float | None = None,
        carrot_m: float | None = None,
        obstacle_range_m: float | None = None,
    ) -> Planner:
        """Wrap an existing ``onnxruntime.InferenceSession`` (your providers and options)."""
        if not hasattr(session, "get_modelmeta") or not hasattr(session, "run"):
            raise ValueError(
                f"session: expected an onnxruntime.InferenceSession, got {type(session).__name__}"
            )
        return cls(
            session=session,
            spec=_model_spec_from_session(session, "<session>"),
            goal_tolerance=goal_tolerance,
            carrot_m=carrot_m,
            obstacle_range_m=obstacle_range_m,
        )

    @property
    def session(self) -> Any:
        return self._session

    @property
    def input_names(self) -> tuple[str, ...]:
        return self.spec.input_names

    def __repr__(self) -> str:
        s = self.spec
        return f"Planner(backbone={s.backbone!r}, state={s.state_name!r}, source={self.source!r})"

    # ----------------------------------------------------------------- history
    def _new_history(self) -> HistoryBuffer:
        return HistoryBuffer.for_decisions(self.spec.state)

    def reset(self, robot: int | None = None) -> None:
        """Start a new episode: forget all history (``robot=None``), or only that of robot
        ``robot`` of :meth:`step_batch` (for vectorised envs whose episodes end separately)."""
        if robot is None:
            self._history.reset()
            self._batch_history = []
            return
        if not 0 <= robot < len(self._batch_history):
            raise ValueError(
                f"robot: expected an index in [0, {len(self._batch_history)}) of the current "
                f"step_batch robots, got {robot}"
            )
        self._batch_history[robot].reset()

    # ----------------------------------------------------------------- input packing
    def _pack(self, obs: Sequence[Observation], hist: Sequence[HistoryBuffer]) -> dict:
        return pack_inputs(
            self.spec.state,
            obs,
            histories=hist,
            rows=self.spec.fixed_obstacles,
            cache=self._feeds,
            wall_rows=self.spec.wall_rows,
        )

    def _run(self, feed: dict[str, np.ndarray]) -> list[np.ndarray]:
        q, action, velocity = self._session.run(self._outputs, feed)
        return [q, action, velocity]

    @staticmethod
    def _command(
        q: np.ndarray, action: np.ndarray, vel: np.ndarray, i: int, with_q: bool
    ) -> Command:
        if not math.isfinite(q[i].sum()):  # one reduction: any NaN or inf makes the sum so
            # inputs past float32's range (e.g. an obstacle 1e39 m away) poison q: stop
            # rather than act on an arbitrary argmax, so no input yields a non-finite command
            return _STOP
        v = vel[i].astype(np.float64)
        v.flags.writeable = False
        qi = None
        if with_q:
            qi = q[i].copy()
            qi.flags.writeable = False
        return Command(velocity=v, action=int(action[i]), q=qi)

    def _prepare(self, o: Observation, field: str) -> tuple[Observation, bool]:
        """Range checks, arrival, the far-goal carrot and the obstacle range: ``(what the graph
        sees, reached)``."""
        # the common in-range case formats no message (this runs every tick)
        lo, hi = self._v_pref_lim
        if not lo <= o.v_pref <= hi:
            _out_of_range(field + "v_pref", "v_pref", o.v_pref, self.spec.v_pref_interval, "m/s")
        lo, hi = self._radius_lim
        if not lo <= o.radius <= hi:
            _out_of_range(
                field + "radius", "a robot radius", o.radius, self.spec.radius_interval, "m"
            )
        tol = o.radius if self.goal_tolerance is None else self.goal_tolerance
        if goal_reached(o.robot_pos, o.goal, tol):
            return o, True
        goal = intermediate_goal(
            o.robot_pos, o.goal, range_m=self.spec.goal_range_m, carrot_m=self.carrot_m
        )
        if goal is not o.goal:
            o = dataclasses.replace(o, goal=goal)
        if self.obstacle_range_m != math.inf and (o.n_obstacles or o.n_walls):
            o = within_range(o, self.obstacle_range_m)
        return o, False

    # ----------------------------------------------------------------- decisions
    def step(self, obs: ObservationLike, *, return_q: bool = False) -> Command:
        """Decide this tick's command for one robot and record it in the history.

        ``obs``: an :class:`~cdplan.runtime.Observation` or the mapping layout (validated;
        ``ValueError`` naming the bad field). ``return_q``: include the 81 action values.
        """
        o, reached = self._prepare(as_observation(obs), "")
        h = self._history
        h.begin(o)
        if reached:
            cmd = _REACHED
        else:
            q, action, vel = self._run(self._pack((o,), (h,)))
            cmd = self._command(q, action, vel, 0, return_q)
        h.push(o, cmd.velocity)
        return cmd

    def step_batch(
        self, observations: Sequence[ObservationLike], *, return_q: bool = False
    ) -> list[Command]:
        """Decide for several robots in one ``session.run`` (obstacles padded with a mask).

        Observation i belongs to robot i, which keeps its own history; the first call after
        :meth:`reset` fixes the number of robots. Equals calling :meth:`step` of one planner per
        robot.
        """
        if isinstance(observations, Mapping | Observation) or not isinstance(
            observations, Sequence
        ):
            raise ValueError(
                f"observations: expected a sequence of observations (one per robot), "
                f"got {type(observations).__name__}"
            )
        if len(observations) == 0:
            raise ValueError(
                "observations: expected at least one observation, got an empty sequence"
            )
        obs, reached = [], []
        for i, x in enumerate(observations):
            try:
                o = as_observation(x)
            except ValueError as exc:
                raise ValueError(f"observations[{i}]: {exc}") from None
            o, done = self._prepare(o, f"observations[{i}]: ")
            obs.append(o)
            reached.append(done)
        if not self._batch_history:
            self._batch_history = [self._new_history() for _ in obs]
        elif len(self._batch_history) != len(obs):
            raise ValueError(
                f"observations: expected {len(self._batch_history)} robots (as in the first "
                f"step_batch after reset()), got {len(obs)}; call reset() to change the count"
            )
        hist = self._batch_history
        for h, o in zip(hist, obs, strict=True):
            h.begin(o)
        q, action, vel = self._run(self._pack(obs, hist))
        cmds = [
            _REACHED if reached[i] else self._command(q, action, vel, i, return_q)
            for i in range(len(obs))
        ]
        for h, o, c in zip(hist, obs, cmds, strict=True):
            h.push(o, c.velocity)
        return cmds


def _out_of_range(
    name: str, what: str, value: float, interval: tuple[float, float], unit: str
) -> NoReturn:
    """Raise the ``ValueError`` of a value outside the trained ``interval`` (named in it)."""
    a, b = interval
    raise ValueError(
        f"{name}: this model was trained for {what} in [{a}, {b}] {unit}, got {value} "
        "(docs/runtime.md, 'Outside the arena')"
    )
