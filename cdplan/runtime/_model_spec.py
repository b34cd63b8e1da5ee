"""The versioned model spec: the JSON that an exported planner graph carries in ``metadata_props``.

The exporter writes it (``exporters``) and the runtime reads it (:class:`cdplan.runtime.Planner`);
both go through :class:`ModelSpec`, so there is one definition of the format. The JSON lives under
the metadata key :data:`METADATA_KEY`. Format version :data:`FORMAT_VERSION`:

===================  ============================================================================
key                  meaning
===================  ============================================================================
format               always ``"cdplan.planner"``
format_version       integer; the runtime refuses versions it does not know
backbone             value-network backbone, e.g. ``"lstm-rl"``
state                ``{"name": "causal", "state_lags": [0, 1], "action_lags": [1]}``
actions              ``{"count": 81, "order": ..., "speed_fractions": [5], "headings_rad": [16],
                     "scaled_by": "v_pref"}`` (see :mod:`cdplan.runtime._actions`)
dt, gamma            tick length (s) and discount factor used by the lookahead
defaults             ``{"radius": 0.3, "v_pref": 1.0}`` (m, m/s) the model was trained with
inputs, outputs      graph input / output names, in order
fixed_obstacles      null for dynamic obstacle count, or K: the graph takes exactly K padded rows
quantization         null, or e.g. ``"int8-dynamic"``
training             free-form: scenario, obstacle range, config of the training run
provenance           free-form: cdplan / torch / onnx versions, source checkpoint sha256, date
reward               (version 2) the look-ahead's reward constants ``{"success_reward": 1.0,
                     "collision_penalty": -0.25, "discomfort_dist": 0.2,
                     "discomfort_factor": 0.5}`` (:class:`cdplan.runtime.RewardConstants`)
ranges               (version 2, optional) what the model was trained on: ``{"goal_distance_m":
                     8.0, "v_pref": [1.0, 1.0], "radius": [0.3, 0.3]}`` (m, m/s, m). Absent
                     (and in version 1): goal distance :data:`ARENA_GOAL_DISTANCE_M`, v_pref and
                     radius exactly the ``defaults``. The planner refuses observations outside
                     the v_pref and radius ranges and gives far goals a carrot inside the goal
                     distance (docs/runtime.md, "Outside the arena")
static_geometry      (version 3) how the graph sees walls: ``{"walls": "nearest-point-rows",
                     "wall_radius": 0.0}``: each wall segment is one obstacle row, its point
                     nearest to the robot with zero velocity and radius ``wall_radius`` (m),
                     after the observation's own rows (:func:`cdplan.runtime.pack_inputs`).
                     Pillars are obstacle rows with zero velocity. Versions 1 and 2: the same
                     encoding, radius :data:`~cdplan.runtime._layout.WALL_RADIUS`. Version 4
                     adds ``"wall_points": k, "wall_spacing": s`` (odd k >= 1, s > 0 m): each
                     wall is k rows, its nearest point and the points ``j s`` m from it along
                     the segment (:class:`~cdplan.runtime.WallRows`); versions 1-3: k = 1
===================  ============================================================================

Version 6 adds the optional top-level ``safety`` block ``{"rule":
"constant-velocity-contact", "horizon_s": H}``: the graph's ``action`` and ``velocity`` come
from a safety layer on top of ``q``, the best-q candidate velocity that keeps clear of every
obstacle row for ``H`` seconds at constant velocities (``exporters/_safety.py``; docs/runtime.md,
"Safety layer"). Absent (every file before version 6): ``action`` is the argmax of ``q``.
Version 7 lets that block hold ``"q_tolerance": eps`` (>= 0; absent = 0): among the clear
candidates whose q is within ``eps`` of the best clear q, the layer takes the one with the
largest velocity component toward the goal (the goal-progress tie-break, docs/runtime.md).
Version 8 lets it also hold ``"q_tolerance_ticks": K`` (>= 0; absent = 0): a tolerance in
ticks of delay, ``K max(q*, 0) (1 - gamma^(dt v_pref))`` with ``q*`` the best clear q; the
layer's eps is the larger of the two (``exporters/_safety.py``).

Version 5 adds the optional ``ranges`` field ``"obstacle_distance_m": R_o`` (m > 0): obstacles
whose centre and walls whose nearest point is farther than ``R_o`` from the robot are left out
of the graph's inputs (docs/runtime.md, "Far obstacles"). Absent (every file before version 5):
nothing is left out.

**Version history.**

* **1** (cdplan 0.1 before the reward block; the previously bundled arena planners,
  ``tests/runtime/data/arena/``): the keys
  above without ``reward``; the constants were implied. Still read: a version-1 spec gets
  :data:`~cdplan.runtime.DEFAULT_REWARD` (the constants every version-1 model was trained and
  exported with), and its graph is used unchanged.
* **2**: adds the required ``reward`` block (written by the exporter from the decision
  module's constants) and the optional ``ranges`` block (from the training scenario).
  The graph interface is unchanged (the inputs' robot-centred frame is the
  runtime's packing convention, valid for graphs of both versions since they are translation
  invariant).
* **3**: adds the required ``static_geometry`` block (the wall encoding above). The graph
  interface is unchanged: walls only add obstacle rows, so version 1 and 2 files load with the
  same encoding and, without walls, give the same commands as before.
* **4**: the ``static_geometry`` block also holds ``wall_points`` and ``wall_spacing``
  (required), so a graph can be trained to see each wall as several points along it (its
  extent and direction, not only its nearest point). Interface unchanged; a version-3 file is
  ``wall_points`` 1 and gives the same commands as before.
* **5**: the ``ranges`` block may hold ``obstacle_distance_m``, the obstacle range of the
  planner (``cdplan export --obstacle-range``; the default export writes none). Interface
  unchanged; a version-4 file has no obstacle range and gives the same commands as before.
* **6**: the optional ``safety`` block (above). Interface unchanged (same inputs and outputs;
  ``q`` is still the network's values); a version-5 file has no safety layer and gives the
  same commands as before.
* **7**: the ``safety`` block may hold ``q_tolerance`` (above). Interface unchanged; a
  version-6 file has tolerance 0 (the best clear q) and gives the same commands as before.
* **8**: the ``safety`` block may hold ``q_tolerance_ticks`` (above). Interface unchanged; a
  version-7 file has none (0) and gives the same commands as before.

Graph inputs and outputs, their names, columns and frame: :mod:`cdplan.runtime._layout`.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ._actions import HEADINGS, N_ACTIONS, SPEED_FRACTIONS
from ._layout import OUTPUT_NAMES, WALL_RADIUS, WALL_SPACING, WallRows, graph_input_names
from ._reward import DEFAULT_REWARD, RewardConstants
from ._spec import StateSpec

METADATA_KEY = "cdplan.spec"
FORMAT_NAME = "cdplan.planner"
FORMAT_VERSION = 8
KNOWN_FORMAT_VERSIONS = (1, 2, 3, 4, 5, 6, 7, 8)
#: The safety rules this runtime knows (the ``safety`` block's ``rule``; the graph applies it).
SAFETY_RULES = ("constant-velocity-contact",)
#: The wall encodings this runtime knows (the ``static_geometry`` block's ``walls``).
WALL_ENCODINGS = ("nearest-point-rows",)
#: The goal distance every arena-trained model saw: CrowdNav's robot starts at (0, -4) with the
#: goal at (0, 4), in circle- and square-crossing alike (docs/simulator.md).
ARENA_GOAL_DISTANCE_M = 8.0
#: Relative slack of the v_pref / radius range checks (float32 round trips of the same value).
RANGE_RTOL = 1e-6
ACTION_ORDER = "0 = stop; then index = 1 + heading_j * 5 + speed_i (CrowdNav product order)"
#: The top-level keys of format version 1 (``training`` and ``provenance`` are free-form).
_TOP_LEVEL_KEYS_V1 = frozenset(
    {
        "format",
        "format_version",
        "backbone",
        "state",
        "actions",
        "dt",
        "gamma",
        "defaults",
        "inputs",
        "outputs",
        "fixed_obstacles",
        "quantization",
        "training",
        "provenance",
    }
)
#: The top-level keys per known format version.
_TOP_LEVEL_KEYS = {
    1: _TOP_LEVEL_KEYS_V1,
    2: _TOP_LEVEL_KEYS_V1 | {"reward", "ranges"},
    3: _TOP_LEVEL_KEYS_V1 | {"reward", "ranges", "static_geometry"},
    4: _TOP_LEVEL_KEYS_V1 | {"reward", "ranges", "static_geometry"},
    5: _TOP_LEVEL_KEYS_V1 | {"reward", "ranges", "static_geometry"},
    6: _TOP_LEVEL_KEYS_V1 | {"reward", "ranges", "static_geometry", "safety"},
    7: _TOP_LEVEL_KEYS_V1 | {"reward", "ranges", "static_geometry", "safety"},
    8: _TOP_LEVEL_KEYS_V1 | {"reward", "ranges", "static_geometry", "safety"},
}
#: Tolerance when checking a model's action set against :mod:`cdplan.runtime._actions`.
_ACTION_TOL = 1e-6


def _action_block() -> dict[str, Any]:
    return {
        "count": N_ACTIONS,
        "order": ACTION_ORDER,
        "speed_fractions": [float(x) for x in SPEED_FRACTIONS],
        "headings_rad": [float(x) for x in HEADINGS],
        "scaled_by": "v_pref",
    }


def _require(d: dict, key: str, kind: type | tuple[type, ...], where: str = "model spec") -> Any:
    if key not in d:
        raise ValueError(f"{where}: missing field {key!r}")
    value = d[key]
    if not isinstance(value, kind) or (isinstance(value, bool) and kind is not bool):
        names = kind.__name__ if isinstance(kind, type) else "/".join(k.__name__ for k in kind)
        raise ValueError(f"{where}: field {key!r} expected {names}, got {value!r}")
    return value


def _ranges(block: Any, version: int) -> dict[str, Any]:
    """``ModelSpec`` keyword arguments from a ``ranges`` block (None: the defaults)."""
    if block is None:
        return {}
    if not isinstance(block, dict):
        raise ValueError(f"model spec: field 'ranges' expected dict, got {block!r}")
    known = ["goal_distance_m", "v_pref", "radius"] + (
        ["obstacle_distance_m"] if version >= 5 else []
    )
    unknown = sorted(set(block) - set(known))
    if unknown:
        raise ValueError(
            f"model spec: ranges: unknown fields {unknown} (known: {', '.join(known)})"
        )
    out: dict[str, Any] = {}
    where = "model spec 'ranges'"
    for key, name in (
        ("goal_distance_m", "goal_range_m"),
        ("obstacle_distance_m", "obstacle_range_m"),
    ):
        if key in block:
            out[name] = float(_require(block, key, (int, float), where))
    for key in ("v_pref", "radius"):
        if key in block:
            pair = _require(block, key, list, where)
            if len(pair) != 2 or not all(
                isinstance(x, (int, float)) and not isinstance(x, bool) for x in pair
            ):
                raise ValueError(f"{where}: field {key!r} expected [low, high], got {pair!r}")
            out[f"{key}_range"] = (float(pair[0]), float(pair[1]))
    return out


def _static_geometry(block: Any, version: int) -> dict[str, Any]:
    """``ModelSpec`` keyword arguments from a version-3 or -4 ``static_geometry`` block."""
    where = "model spec 'static_geometry'"
    known = ["walls", "wall_radius"] + (["wall_points", "wall_spacing"] if version >= 4 else [])
    _only_known(block, known, where)
    encoding = _one_of(block, "walls", WALL_ENCODINGS, where)
    out = {
        "wall_encoding": encoding,
        "wall_radius": float(_require(block, "wall_radius", (int, float), where)),
    }
    if version >= 4:
        out["wall_points"] = _require(block, "wall_points", int, where)
        out["wall_spacing"] = float(_require(block, "wall_spacing", (int, float), where))
    return out


def _safety(block: Any, version: int) -> dict[str, Any]:
    """``ModelSpec`` keyword arguments from a version-6 to -8 ``safety`` block."""
    where = "model spec 'safety'"
    if not isinstance(block, dict):
        raise ValueError(f"{where}: expected dict, got {block!r}")
    known = ["rule", "horizon_s"] + (["q_tolerance"] if version >= 7 else [])
    _only_known(block, known + (["q_tolerance_ticks"] if version >= 8 else []), where)
    _one_of(block, "rule", SAFETY_RULES, where)
    out: dict[str, Any] = {
        "safety_horizon_s": float(_require(block, "horizon_s", (int, float), where))
    }
    for key in ("q_tolerance", "q_tolerance_ticks"):
        if key in block:
            out[f"safety_{key}"] = float(_require(block, key, (int, float), where))
    return out


def _only_known(block: dict, known: list[str], where: str) -> None:
    unknown = sorted(set(block) - set(known))
    if unknown:
        raise ValueError(f"{where}: unknown fields {unknown} (known: {', '.join(known)})")


def _one_of(block: dict, key: str, choices: tuple[str, ...], where: str) -> str:
    value = _require(block, key, str, where)
    if value not in choices:
        raise ValueError(f"{where}: field {key!r} expected one of {list(choices)}, got {value!r}")
    return value


@dataclass(frozen=True, kw_only=True)
class ModelSpec:
    """What a planner graph is: backbone, state spec, action set, timing, names, provenance."""

    backbone: str
    state_name: str
    state: StateSpec
    dt: float
    gamma: float
    radius: float = 0.3
    v_pref: float = 1.0
    fixed_obstacles: int | None = None
    quantization: str | None = None
    training: dict[str, Any] = field(default_factory=dict)
    provenance: dict[str, Any] = field(default_factory=dict)
    reward: RewardConstants = DEFAULT_REWARD
    #: The farthest goal seen in training (m); beyond it the planner steers to a carrot.
    goal_range_m: float = ARENA_GOAL_DISTANCE_M
    #: Obstacles (centres) and walls (nearest points) farther than this from the robot (m) are
    #: left out of the graph's inputs; None = none (every file before format 5).
    obstacle_range_m: float | None = None
    #: Trained ``v_pref`` interval (m/s); None = exactly ``v_pref``.
    v_pref_range: tuple[float, float] | None = None
    #: Trained robot ``radius`` interval (m); None = exactly ``radius``.
    radius_range: tuple[float, float] | None = None
    #: How the graph sees walls (:data:`WALL_ENCODINGS`; module docstring).
    wall_encoding: str = WALL_ENCODINGS[0]
    #: Radius (m) of a wall's obstacle rows.
    wall_radius: float = WALL_RADIUS
    #: Obstacle rows per wall (odd; 1 = its nearest point, every file before format 4).
    wall_points: int = 1
    #: Spacing (m) of a wall's rows along it (used when ``wall_points`` > 1).
    wall_spacing: float = WALL_SPACING
    #: Horizon (s) of the graph's safety layer; None = no layer (every file before format 6).
    safety_horizon_s: float | None = None
    #: The safety layer's goal-progress tie-break: among clear candidates within this much of
    #: the best clear q, the one most toward the goal; 0 = the best clear q (format 6 files).
    safety_q_tolerance: float = 0.0
    #: The same tolerance in ticks of delay, ``K max(q*, 0) (1 - gamma^(dt v_pref))`` at the best
    #: clear q ``q*`` (format 8); the layer's tolerance is the larger of the two. 0 = none.
    safety_q_tolerance_ticks: float = 0.0

    def __post_init__(self) -> None:
        if self.wall_encoding not in WALL_ENCODINGS:
            raise ValueError(
                f"model spec: static_geometry 'walls' expected one of {list(WALL_ENCODINGS)}, "
                f"got {self.wall_encoding!r}"
            )
        if not (math.isfinite(self.wall_radius) and self.wall_radius >= 0):
            raise ValueError(
                f"model spec: static_geometry 'wall_radius' expected a finite number >= 0, "
                f"got {self.wall_radius}"
            )
        try:
            self.wall_rows  # noqa: B018 - validates wall_points and wall_spacing
        except ValueError as exc:
            raise ValueError(f"model spec: static_geometry: {exc}") from None
        if not (math.isfinite(self.goal_range_m) and self.goal_range_m > 0):
            raise ValueError(
                f"model spec: ranges 'goal_distance_m' expected a number > 0, "
                f"got {self.goal_range_m}"
            )
        r = self.obstacle_range_m
        if r is not None and not (math.isfinite(r) and r > 0):
            raise ValueError(
                f"model spec: ranges 'obstacle_distance_m' expected a number > 0, got {r}"
            )
        # None means "exactly the default": stored as that interval so equal specs compare equal
        if self.v_pref_range is None:
            object.__setattr__(self, "v_pref_range", (float(self.v_pref), float(self.v_pref)))
        if self.radius_range is None:
            object.__setattr__(self, "radius_range", (float(self.radius), float(self.radius)))
        for name, rng in (("v_pref", self.v_pref_range), ("radius", self.radius_range)):
            if rng is not None and not (
                len(rng) == 2 and all(math.isfinite(x) and x >= 0 for x in rng) and rng[0] <= rng[1]
            ):
                raise ValueError(
                    f"model spec: ranges {name!r} expected [low, high] with 0 <= low <= high, "
                    f"got {list(rng)}"
                )
        if not (math.isfinite(self.dt) and self.dt > 0):
            raise ValueError(f"model spec: field 'dt' expected a number > 0, got {self.dt}")
        if not (math.isfinite(self.gamma) and 0 < self.gamma <= 1):
            raise ValueError(
                f"model spec: field 'gamma' expected a number in (0, 1], got {self.gamma}"
            )
        h = self.safety_horizon_s
        if h is not None and not (math.isfinite(h) and h > 0):
            raise ValueError(f"model spec: safety 'horizon_s' expected a number > 0 (s), got {h}")
        for key in ("q_tolerance", "q_tolerance_ticks"):
            tol = getattr(self, f"safety_{key}")
            if not (math.isfinite(tol) and tol >= 0) or (tol > 0 and h is None):
                raise ValueError(
                    f"model spec: safety {key!r} expected a finite number >= 0 in a safety "
                    f"block, got {tol}"
                )
        k = self.fixed_obstacles
        if k is not None and (isinstance(k, bool) or not isinstance(k, int) or k < 1):
            raise ValueError(
                f"model spec: field 'fixed_obstacles' expected null or an integer >= 1, "
                f"got {self.fixed_obstacles}"
            )

    @property
    def input_names(self) -> tuple[str, ...]:
        return graph_input_names(self.state)

    @functools.cached_property
    def wall_rows(self) -> WallRows:
        """How the graph sees each wall (what :func:`cdplan.runtime.pack_inputs` takes; built
        once, the planner packs with it every tick)."""
        return WallRows(radius=self.wall_radius, points=self.wall_points, spacing=self.wall_spacing)

    @property
    def v_pref_interval(self) -> tuple[float, float]:
        """The trained ``v_pref`` interval (m/s)."""
        return self.v_pref_range or (self.v_pref, self.v_pref)

    @property
    def radius_interval(self) -> tuple[float, float]:
        """The trained robot ``radius`` interval (m)."""
        return self.radius_range or (self.radius, self.radius)

    @property
    def output_names(self) -> tuple[str, ...]:
        return OUTPUT_NAMES

    def with_safety(
        self, horizon_s: float, q_tolerance: float = 0.0, q_tolerance_ticks: float = 0.0
    ) -> ModelSpec:
        """This spec with a safety layer of ``horizon_s`` seconds (and its tie-break)."""
        return dataclasses.replace(
            self,
            safety_horizon_s=float(horizon_s),
            safety_q_tolerance=float(q_tolerance),
            safety_q_tolerance_ticks=float(q_tolerance_ticks),
        )

    def _safety_block(self) -> dict[str, Any]:
        if self.safety_horizon_s is None:
            return {}
        block: dict[str, Any] = {"rule": SAFETY_RULES[0], "horizon_s": self.safety_horizon_s}
        if self.safety_q_tolerance > 0:  # written only when set, as format 6 wrote the block
            block["q_tolerance"] = self.safety_q_tolerance
        if self.safety_q_tolerance_ticks > 0:  # format 8; without it, what format 7 wrote
            block["q_tolerance_ticks"] = self.safety_q_tolerance_ticks
        return {"safety": block}

    def to_dict(self) -> dict[str, Any]:
        return {
            "format": FORMAT_NAME,
            "format_version": FORMAT_VERSION,
            "backbone": self.backbone,
            "state": {"name": self.state_name, **self.state.to_dict()},
            "actions": _action_block(),
            "dt": float(self.dt),
            "gamma": float(self.gamma),
            "defaults": {"radius": float(self.radius), "v_pref": float(self.v_pref)},
            "inputs": list(self.input_names),
            "outputs": list(self.output_names),
            "fixed_obstacles": self.fixed_obstacles,
            "quantization": self.quantization,
            "training": self.training,
            "provenance": self.provenance,
            "reward": self.reward.to_dict(),
            "ranges": {
                "goal_distance_m": float(self.goal_range_m),
                "v_pref": [float(x) for x in self.v_pref_interval],
                "radius": [float(x) for x in self.radius_interval],
                **(
                    {}
                    if self.obstacle_range_m is None
                    else {"obstacle_distance_m": float(self.obstacle_range_m)}
                ),
            },
            "static_geometry": {
                "walls": self.wall_encoding,
                "wall_radius": self.wall_radius,
                "wall_points": self.wall_points,
                "wall_spacing": self.wall_spacing,
            },
            **self._safety_block(),
        }

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), sort_keys=True)

    @classmethod
    def from_json(cls, text: str) -> ModelSpec:
        """Parse and check the metadata JSON; ``ValueError`` saying why it is not understood."""
        try:
            d = json.loads(text)
        except json.JSONDecodeError as exc:
            raise ValueError(
                f"model spec: metadata {METADATA_KEY!r} is not valid JSON ({exc})"
            ) from exc
        if not isinstance(d, dict):
            raise ValueError(f"model spec: expected a JSON object, got {type(d).__name__}")
        return cls.from_dict(d)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> ModelSpec:
        fmt = d.get("format")
        if fmt != FORMAT_NAME:
            raise ValueError(f"model spec: field 'format' expected {FORMAT_NAME!r}, got {fmt!r}")
        version = _require(d, "format_version", int)
        if version not in KNOWN_FORMAT_VERSIONS:
            raise ValueError(
                f"model spec: unknown format version {version}; this cdplan understands "
                f"{list(KNOWN_FORMAT_VERSIONS)} (upgrade cdplan to load newer models)"
            )
        known = _TOP_LEVEL_KEYS[version]
        unknown = sorted(set(d) - known)
        if unknown:
            raise ValueError(
                f"model spec: unknown fields {unknown} for format version {version} "
                f"(known: {sorted(known)})"
            )
        if version == 1:
            reward = DEFAULT_REWARD  # version 1 implied the default constants
        else:
            try:
                reward = RewardConstants.from_dict(_require(d, "reward", dict))
            except ValueError as exc:
                raise ValueError(f"model spec: {exc}") from None
        ranges = _ranges(d.get("ranges") if version >= 2 else None, version)
        if version >= 3:
            ranges.update(_static_geometry(_require(d, "static_geometry", dict), version))
        if version >= 6 and "safety" in d:
            ranges.update(_safety(d["safety"], version))
        state = _require(d, "state", dict)
        state_name = _require(state, "name", str, "model spec 'state'")
        spec = StateSpec.from_dict(state)
        actions = _require(d, "actions", dict)
        count = _require(actions, "count", int, "model spec 'actions'")
        if count != N_ACTIONS:
            raise ValueError(f"model spec: wrong action count: expected {N_ACTIONS}, got {count}")
        for key, ref in (("speed_fractions", SPEED_FRACTIONS), ("headings_rad", HEADINGS)):
            got = np.asarray(_require(actions, key, list, "model spec 'actions'"), dtype=np.float64)
            if got.shape != ref.shape or not np.allclose(got, ref, rtol=0, atol=_ACTION_TOL):
                raise ValueError(
                    f"model spec: actions {key!r} differ from this cdplan's action set "
                    f"(expected {ref.tolist()}, got {got.tolist()})"
                )
        if actions.get("scaled_by") != "v_pref":
            raise ValueError(
                "model spec: actions 'scaled_by' expected 'v_pref', "
                f"got {actions.get('scaled_by')!r}"
            )
        defaults = _require(d, "defaults", dict)
        out = cls(
            backbone=_require(d, "backbone", str),
            state_name=state_name,
            state=spec,
            dt=float(_require(d, "dt", (int, float))),
            gamma=float(_require(d, "gamma", (int, float))),
            radius=float(_require(defaults, "radius", (int, float), "model spec 'defaults'")),
            v_pref=float(_require(defaults, "v_pref", (int, float), "model spec 'defaults'")),
            fixed_obstacles=d.get("fixed_obstacles"),
            quantization=d.get("quantization"),
            training=d.get("training") or {},
            provenance=d.get("provenance") or {},
            reward=reward,
            **ranges,
        )
        inputs = _require(d, "inputs", list)
        if tuple(inputs) != out.input_names:
            raise ValueError(
                f"model spec: unknown input names {inputs}; state {state_name!r} "
                f"({spec.to_dict()}) needs {list(out.input_names)}"
            )
        outputs = _require(d, "outputs", list)
        if tuple(outputs) != OUTPUT_NAMES:
            raise ValueError(
                f"model spec: unknown output names {outputs}; expected {list(OUTPUT_NAMES)}"
            )
        return out
