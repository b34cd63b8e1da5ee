"""A sweep spec (TOML) and its grid of cells.

A spec has these tables (docs/sweeps.md has a full example):

* ``[sweep]``: ``name``, ``out`` (the sweep folder; relative paths are relative to the current
  directory), ``backend`` (``local`` or ``ray``), ``jobs`` (cells at once), ``torch_threads``
  (torch threads per cell, default 1; it is the cells' ``TrainConfig.torch_threads`` too);
* ``[grid]``: lists ``backbone``, ``state``, ``scenario`` (the training scenario), ``seed`` and
  ``preset``; every combination is one :class:`Cell`;
* ``[train]``: overrides of :class:`cdplan.train.TrainConfig` fields, for every cell;
* ``[presets.NAME]``: optional named presets of the spec: ``base`` (a built-in preset, default
  ``paper``) plus ``TrainConfig`` overrides; ``[grid] preset`` may name them;
* ``[export]``: ``samples`` and ``seed`` of the export's parity check (``cdplan export``'s);
* ``[eval]``: the test set (``scenario``, ``cases``, ``obstacles``, ``seed``, optional
  ``attack``; the split is always ``test``), ``bootstrap`` resamples and the ``metrics`` of the
  table. ``scenario = "training"`` tests each cell on its own training scenario (the paper's
  Table 6: circle-crossing cells on circle-crossing cases, square on square).

Every cell's config is built (and so validated by ``TrainConfig``) when the spec is parsed, so a
bad value is reported before any work. Errors are ``ValueError`` naming the table and key.
"""

from __future__ import annotations

import dataclasses
import difflib
import itertools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from cdplan.eval.stats import METRICS
from cdplan.train.config import PRESETS, TrainConfig

BACKENDS = ("local", "ray")
#: Grid axes in cell-id order; all but ``preset`` are TrainConfig fields.
GRID_AXES = ("backbone", "state", "scenario", "seed", "preset")
#: Metrics a table may show (cdplan.eval's summary keys); by default the paper's five.
TABLE_METRICS = (*METRICS, "failure_rate")
DEFAULT_METRICS = METRICS

_TABLES = ("sweep", "grid", "train", "presets", "export", "eval")
_SWEEP_KEYS = ("name", "out", "backend", "jobs", "torch_threads")
_EXPORT_KEYS = ("samples", "seed")
_EVAL_KEYS = ("scenario", "cases", "obstacles", "split", "seed", "attack", "bootstrap", "metrics")
_TRAIN_FIELDS = {f.name: f for f in dataclasses.fields(TrainConfig)}
#: ``[eval] scenario`` value: test each cell on its own training scenario.
TRAINING_SCENARIO = "training"


def _unknown_keys(table: str, given: Mapping[str, Any], allowed: Sequence[str]) -> None:
    unknown = sorted(set(given) - set(allowed))
    if unknown:
        key = unknown[0]
        close = difflib.get_close_matches(key, allowed, n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise ValueError(
            f"{table}: unknown key {key!r}{hint}; expected keys: {', '.join(sorted(allowed))}"
        )


def _check_type(where: str, value: Any, kind: type) -> Any:
    """``value`` as ``kind`` (int, float, str, bool); an int is a valid float, a bool is only
    a bool."""
    if kind is bool:
        ok = isinstance(value, bool)
    elif kind is float:
        ok = isinstance(value, (int, float)) and not isinstance(value, bool)
    else:
        ok = isinstance(value, kind) and not isinstance(value, bool)
    if not ok:
        names = {int: "an integer", float: "a number", str: "a string", bool: "true or false"}
        raise ValueError(f"{where}: expected {names[kind]}, got {value!r}")
    return float(value) if kind is float else value


def _config_overrides(table: str, given: Mapping[str, Any]) -> dict[str, Any]:
    """TrainConfig overrides, names and types checked (grid axes and torch_threads refused)."""
    out: dict[str, Any] = {}
    for key, value in given.items():
        if key not in _TRAIN_FIELDS:
            close = difflib.get_close_matches(key, list(_TRAIN_FIELDS), n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise ValueError(
                f"{table}: {key!r} is not a TrainConfig field{hint}; see `cdplan train --help`"
            )
        if key in GRID_AXES:
            raise ValueError(f"{table}: {key!r} is a grid axis; set it in [grid] {key}")
        if key == "torch_threads":
            raise ValueError(f"{table}: set torch threads per cell in [sweep] torch_threads")
        kind = type(_TRAIN_FIELDS[key].default)
        out[key] = _check_type(f"{table}.{key}", value, kind)
    return out


@dataclass(frozen=True)
class EvalSpec:
    """The test set every cell is evaluated on, and what the table shows."""

    scenario: str = "circle-crossing"
    cases: int = 500
    obstacles: str = "1-10"
    seed: int = 0
    attack: str | None = None
    bootstrap: int = 2000
    metrics: tuple[str, ...] = DEFAULT_METRICS

    def test_sets(self, training_scenario: str | None = None) -> list[Any]:
        """The :class:`cdplan.eval.testsets.TestSet` list (one per obstacle spec).

        ``training_scenario``: the cell's, used when ``scenario`` is ``"training"``."""
        from cdplan.eval.testsets import parse_attack, parse_obstacles, sets_for

        scenario = self.scenario
        if scenario == TRAINING_SCENARIO:
            if training_scenario is None:
                raise ValueError(
                    "eval.scenario: 'training' needs the cell's training scenario (none given)"
                )
            scenario = training_scenario
        return sets_for(
            parse_obstacles(self.obstacles, "eval.obstacles"),
            self.cases,
            seed=self.seed,
            scenario=scenario,
            attack=parse_attack(self.attack, "eval.attack"),
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready settings (as stored in result.json and the table)."""
        return {**dataclasses.asdict(self), "split": "test", "metrics": list(self.metrics)}


@dataclass(frozen=True)
class Cell:
    """One training run of the grid: its axes, its config and its run folder."""

    backbone: str
    state: str
    scenario: str
    seed: int
    preset: str
    config: TrainConfig = field(compare=False, repr=False)
    run_dir: Path = field(compare=False)

    @property
    def id(self) -> str:
        """Readable and unique in a grid: ``lstm-rl-causal-circle-crossing-s0-paper``."""
        return cell_id(self.backbone, self.state, self.scenario, self.seed, self.preset)

    @property
    def group(self) -> tuple[str, str, str, str]:
        """The table row this cell is a seed of: (backbone, state, scenario, preset)."""
        return (self.backbone, self.state, self.scenario, self.preset)

    def axes(self) -> dict[str, Any]:
        """The cell's grid values, axis name -> value."""
        return {k: getattr(self, k) for k in GRID_AXES}


def cell_id(backbone: str, state: str, scenario: str, seed: int, preset: str) -> str:
    """``BACKBONE-STATE-SCENARIO-sSEED-PRESET``, the cell's run folder name."""
    return f"{backbone}-{state}-{scenario}-s{seed}-{preset}"


@dataclass(frozen=True)
class SweepSpec:
    """A parsed spec (see the module docstring). ``grid`` keeps the spec's value order."""

    name: str
    out: Path
    backend: str
    jobs: int
    torch_threads: int
    grid: dict[str, tuple[Any, ...]]
    train: dict[str, Any]
    presets: dict[str, dict[str, Any]]
    export_samples: int
    export_seed: int
    eval: EvalSpec
    cells: tuple[Cell, ...]

    @property
    def runs_dir(self) -> Path:
        """``OUT/runs``: one folder per cell."""
        return self.out / "runs"

    def replace(self, **changes: Any) -> SweepSpec:
        """This spec with ``changes`` (``out``, ``backend``, ``jobs``, ...), cells rebuilt."""
        d = {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.name != "cells"}
        d.update(changes)
        return _build(**d)


def _grid(given: Mapping[str, Any]) -> dict[str, tuple[Any, ...]]:
    from cdplan.runtime import STATE_VARIANTS
    from cdplan.sim.cases import SCENARIOS
    from cdplan.train.config import BACKBONES

    _unknown_keys("grid", given, GRID_AXES)
    out: dict[str, tuple[Any, ...]] = {}
    for axis in GRID_AXES:
        if axis not in given:
            raise ValueError(f"grid: missing {axis!r} (a list, e.g. {axis} = [...])")
        values = given[axis]
        if not isinstance(values, list) or not values:
            raise ValueError(f"grid.{axis}: expected a non-empty list, got {values!r}")
        kind = int if axis == "seed" else str
        values = [_check_type(f"grid.{axis}", v, kind) for v in values]
        dup = sorted({str(v) for v in values if values.count(v) > 1})
        if dup:
            raise ValueError(f"grid.{axis}: each value may appear once, got {dup} twice")
        out[axis] = tuple(values)
    allowed = {"backbone": BACKBONES, "state": tuple(STATE_VARIANTS), "scenario": SCENARIOS}
    for axis, choices in allowed.items():
        for v in out[axis]:
            if v not in choices:
                raise ValueError(f"grid.{axis}: expected values in {list(choices)}, got {v!r}")
    for seed in out["seed"]:
        if seed < 0:
            raise ValueError(f"grid.seed: expected seeds >= 0, got {seed}")
    return out


def _presets(given: Any) -> dict[str, dict[str, Any]]:
    if not isinstance(given, dict):
        raise ValueError(f"presets: expected tables [presets.NAME], got {given!r}")
    out: dict[str, dict[str, Any]] = {}
    for name, table in given.items():
        where = f"presets.{name}"
        if not isinstance(table, dict):
            raise ValueError(f"{where}: expected a table, got {table!r}")
        body = dict(table)
        base = _check_type(f"{where}.base", body.pop("base", "paper"), str)
        if base not in PRESETS:
            raise ValueError(f"{where}.base: expected one of {sorted(PRESETS)}, got {base!r}")
        out[name] = {"base": base, **_config_overrides(where, body)}
    return out


def _eval(given: Mapping[str, Any]) -> EvalSpec:
    from cdplan.sim.cases import SCENARIOS

    _unknown_keys("eval", given, _EVAL_KEYS)
    d = dict(given)
    split = d.pop("split", "test")
    if split != "test":
        raise ValueError(
            f"eval.split: expected 'test' (disjoint from the training and validation cases), "
            f"got {split!r}"
        )
    kinds = {"scenario": str, "cases": int, "seed": int, "attack": str, "bootstrap": int}
    for key, kind in kinds.items():
        if key in d:
            d[key] = _check_type(f"eval.{key}", d[key], kind)
    if "obstacles" in d:
        ob = d["obstacles"]
        if isinstance(ob, bool) or not isinstance(ob, (int, str)):
            raise ValueError(
                f"eval.obstacles: expected a count (5) or a string like '1-10' or '1,2,3', "
                f"got {ob!r}"
            )
        d["obstacles"] = str(ob)
    if "metrics" in d:
        m = d["metrics"]
        if not isinstance(m, list) or not m or any(x not in TABLE_METRICS for x in m):
            raise ValueError(
                f"eval.metrics: expected a non-empty list of {list(TABLE_METRICS)}, got {m!r}"
            )
        d["metrics"] = tuple(m)
    spec = EvalSpec(**d)
    if spec.scenario not in (*SCENARIOS, TRAINING_SCENARIO):
        raise ValueError(
            f"eval.scenario: expected one of {[*SCENARIOS, TRAINING_SCENARIO]}, "
            f"got {spec.scenario!r}"
        )
    for key in ("cases", "bootstrap"):
        if getattr(spec, key) < 1:
            raise ValueError(f"eval.{key}: expected >= 1, got {getattr(spec, key)}")
    if spec.seed < 0:
        raise ValueError(f"eval.seed: expected >= 0, got {spec.seed}")
    spec.test_sets(SCENARIOS[0])  # obstacles and attack errors now, not in the first cell
    return spec


def _build(
    *,
    name: str,
    out: Path,
    backend: str,
    jobs: int,
    torch_threads: int,
    grid: dict[str, tuple[Any, ...]],
    train: dict[str, Any],
    presets: dict[str, dict[str, Any]],
    export_samples: int,
    export_seed: int,
    eval: EvalSpec,
) -> SweepSpec:
    if backend not in BACKENDS:
        raise ValueError(f"sweep.backend: expected one of {list(BACKENDS)}, got {backend!r}")
    for key, value in (
        ("jobs", jobs),
        ("torch_threads", torch_threads),
        ("export_samples", export_samples),
    ):
        if value < 1:
            where = "export.samples" if key == "export_samples" else f"sweep.{key}"
            raise ValueError(f"{where}: expected >= 1, got {value}")
    unknown = [p for p in grid["preset"] if p not in presets and p not in PRESETS]
    if unknown:
        raise ValueError(
            f"grid.preset: {unknown[0]!r} is neither a built-in preset {sorted(PRESETS)} nor a "
            "[presets.NAME] table of the spec"
        )
    out = Path(out).absolute()
    cells = []
    for backbone, state, scenario, seed, preset_name in itertools.product(
        *(grid[a] for a in GRID_AXES)
    ):
        own = dict(presets.get(preset_name, {"base": preset_name}))
        base = PRESETS[own.pop("base")]
        cid = cell_id(backbone, state, scenario, seed, preset_name)
        try:
            config = TrainConfig(
                **{
                    **base,
                    **train,
                    **own,
                    "backbone": backbone,
                    "state": state,
                    "scenario": scenario,
                    "seed": seed,
                    "torch_threads": torch_threads,
                }
            )
        except ValueError as exc:
            raise ValueError(f"cell {cid}: {exc}") from None
        cells.append(Cell(backbone, state, scenario, seed, preset_name, config, out / "runs" / cid))
    return SweepSpec(
        name=name,
        out=out,
        backend=backend,
        jobs=jobs,
        torch_threads=torch_threads,
        grid=grid,
        train=train,
        presets=presets,
        export_samples=export_samples,
        export_seed=export_seed,
        eval=eval,
        cells=tuple(cells),
    )


def parse_spec(data: Mapping[str, Any], *, name: str = "sweep") -> SweepSpec:
    """A :class:`SweepSpec` from the spec's tables (``tomllib.load``'s result).

    ``name``: the sweep's name when ``[sweep] name`` is not given (the spec file's stem).
    """
    _unknown_keys("spec", data, _TABLES)
    for table in _TABLES:
        if table in data and not isinstance(data[table], dict):
            raise ValueError(f"{table}: expected a table [{table}], got {data[table]!r}")
    sweep = dict(data.get("sweep", {}))
    _unknown_keys("sweep", sweep, _SWEEP_KEYS)
    export = dict(data.get("export", {}))
    _unknown_keys("export", export, _EXPORT_KEYS)
    if "grid" not in data:
        raise ValueError("spec: missing the [grid] table (lists backbone, state, ...)")
    name = _check_type("sweep.name", sweep.get("name", name), str)
    if not name or any(c in name for c in "/\\"):
        raise ValueError(f"sweep.name: expected a non-empty name without '/', got {name!r}")
    return _build(
        name=name,
        out=Path(_check_type("sweep.out", sweep.get("out", f"sweeps/{name}"), str)),
        backend=_check_type("sweep.backend", sweep.get("backend", "local"), str),
        jobs=_check_type("sweep.jobs", sweep.get("jobs", 1), int),
        torch_threads=_check_type("sweep.torch_threads", sweep.get("torch_threads", 1), int),
        grid=_grid(data["grid"]),
        train=_config_overrides("train", data.get("train", {})),
        presets=_presets(data.get("presets", {})),
        export_samples=_check_type("export.samples", export.get("samples", 1000), int),
        export_seed=_check_type("export.seed", export.get("seed", 0), int),
        eval=_eval(data.get("eval", {})),
    )


def load_spec(path: str | Path) -> SweepSpec:
    """Read and parse the TOML spec at ``path`` (see :func:`parse_spec`)."""
    try:
        import tomllib
    except ModuleNotFoundError:  # Python 3.10: the backport, a dependency of [sweep] there
        try:
            # only installed on 3.10 ([sweep]), so not resolvable from a newer environment
            import tomli as tomllib  # pyright: ignore[reportMissingImports]
        except ModuleNotFoundError:
            raise ValueError(
                "SPEC: reading TOML on Python 3.10 needs tomli (pip install 'cdplan[sweep]')"
            ) from None
    p = Path(path)
    if not p.is_file():
        raise ValueError(f"SPEC: no such file {str(p)!r}")
    try:
        with open(p, "rb") as f:
            data = tomllib.load(f)
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"SPEC: {str(p)!r} is not valid TOML: {exc}") from None
    return parse_spec(data, name=p.stem)
