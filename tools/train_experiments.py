r"""The training experiments towards the `fast` preset: run the grid, draw success vs wall time.

Runs ``examples/sweeps/train_experiments.toml`` (each TrainConfig experiment option against the
`paper` baseline, both states, seeds 0-2) through ``cdplan sweep`` (train, export, evaluate
each cell; a killed grid continues where it stopped), then reads every cell's ``log.csv``
validation rows and writes, under ``--results``:

* ``curves.csv``: one row per validation of every cell (preset, state, seed, RL episode,
  wall time in s, validation success / collision / timeout);
* ``summary.md`` / ``summary.csv``: per (preset, state) the mean over seeds of the final
  validation success, its per-seed values, the mean wall time and the test success of the
  sweep's evaluation;
* ``curves.png``: validation success against wall time (minutes), one panel per state, one
  colour per preset, one line per seed.

Usage::

    python tools/train_experiments.py --dry-run            # the cells and their status
    python tools/train_experiments.py --jobs 2             # the whole grid (hours)
    python tools/train_experiments.py --base smoke --seeds 0 --eval-cases 10 \
        --out runs/sweeps/train_experiments-smoke --results results/train_experiments/smoke
    python tools/train_experiments.py --collect-only       # redraw from finished runs

``--base NAME`` replaces every experiment's base preset (and drops the spec's ``[train]``
table, which is tuned for `paper`): ``smoke`` proves the pipeline end to end in minutes.
"""

from __future__ import annotations

import argparse
import copy
import csv
import io
import math
import statistics
import sys
from collections import defaultdict
from pathlib import Path
from typing import Any, NamedTuple

ROOT = Path(__file__).resolve().parent.parent
DEFAULT_SPEC = ROOT / "examples" / "sweeps" / "train_experiments.toml"
CURVE_COLUMNS = ("preset", "state", "seed", "episode", "wall_time", "success", "collision",
                 "timeout")  # fmt: skip


#: Command-line option -> the (table, key) of the sweep spec it replaces when given.
SPEC_OVERRIDES = {
    "seeds": ("grid", "seed"),
    "states": ("grid", "state"),
    "out": ("sweep", "out"),
    "jobs": ("sweep", "jobs"),
    "eval_cases": ("eval", "cases"),
}


def spec_data(path: Path, *, base: str | None = None, **overrides: Any) -> dict[str, Any]:
    """The sweep spec's TOML mapping with the command line's changes applied.

    ``base``: every experiment's base preset (the spec's ``[train]`` table is dropped);
    ``overrides``: values of the :data:`SPEC_OVERRIDES` options, ``None`` for one not given.
    """
    try:
        import tomllib
    except ModuleNotFoundError:  # Python 3.10: the backport, as cdplan.sweep.load_spec
        import tomli as tomllib
    with open(path, "rb") as f:
        data = tomllib.load(f)
    data = copy.deepcopy(data)
    if base is not None:
        for table in data.get("presets", {}).values():
            table["base"] = base
        data.pop("train", None)
    for option, value in overrides.items():
        if value is not None:
            table, key = SPEC_OVERRIDES[option]
            data.setdefault(table, {})[key] = value
    return data


def _rate(x: str) -> float | None:
    return float(x) if x != "" else None


def collect(spec) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """``(curves, summary)`` rows from the cells' run folders (cells without a log skipped)."""
    import json

    curves: list[dict[str, Any]] = []
    finals: dict[tuple[str, str], list[Final]] = defaultdict(list)
    for cell in spec.cells:
        run = spec.runs_dir / cell.id
        log = run / "log.csv"
        if not log.is_file():
            continue
        with open(log, newline="") as f:
            rows = [r for r in csv.DictReader(f) if r["phase"] == "val"]
        for r in rows:
            curves.append(
                {
                    "preset": cell.preset,
                    "state": cell.state,
                    "seed": cell.seed,
                    "episode": int(r["episode"]),
                    "wall_time": float(r["wall_time"]),
                    "success": _rate(r["success_rate"]),
                    "collision": _rate(r["collision_rate"]),
                    "timeout": _rate(r["timeout_rate"]),
                }
            )
        summary = run / "summary.json"
        if not summary.is_file():
            continue  # unfinished: its curve so far is drawn, no final row
        s = json.loads(summary.read_text())
        test = nav = reward = None
        if (run / "result.json").is_file():
            metrics = json.loads((run / "result.json").read_text())["metrics"]
            test, nav, reward = metrics["success_rate"], metrics["nav_time"], metrics["reward"]
        if (run / "model.onnx").is_file():
            open8 = open_space_ratios(run / "model.onnx")
        else:  # e.g. a cell restored from results/ without its graph: the cached numbers
            open8 = _cached_open_space(run / OPEN_SPACE_CACHE)
        val = s["validation"]["success_rate"]
        finals[(cell.preset, cell.state)].append(
            Final(cell.seed, val, s["wall_time_s"], test, nav, reward, open8)
        )
    return curves, summarize(finals, [str(p) for p in spec.grid["preset"]])


#: The preset the other rows are compared with when the grid has it.
BASELINE = "baseline"


#: Beside each cell's model: its :func:`open_space_ratios` and the model's sha256.
OPEN_SPACE_CACHE = "open_space_8m.json"


def _cached_open_space(cache: Path, sha256: str | None = None) -> list[float] | None:
    """The ratios stored in ``cache`` (None: no file, or stored for a model other than
    ``sha256`` when one is given)."""
    import json

    if not cache.is_file():
        return None
    data = json.loads(cache.read_text())
    if sha256 is not None and data.get("model_sha256") != sha256:
        return None
    return [math.inf if r is None else r for r in data["ratios"]]


def open_space_ratios(model: Path) -> list[float]:
    """The open-space check of ``tools/outside_arena.py`` at 8 m (no obstacles, from rest, 9
    goals): arrival time over the straight-line time per goal, ``inf`` where not arrived.
    Cached beside the model (``open_space_8m.json``, keyed by the model's sha256)."""
    import importlib.util
    import json

    from cdplan import Planner
    from cdplan.files import atomic_write, sha256_file

    sha = sha256_file(model)
    cache = model.parent / OPEN_SPACE_CACHE
    cached = _cached_open_space(cache, sha)
    if cached is not None:
        return cached
    loader = importlib.util.spec_from_file_location(
        "outside_arena", ROOT / "tools" / "outside_arena.py"
    )
    tool = importlib.util.module_from_spec(loader)
    loader.loader.exec_module(tool)
    ratios = tool.time_ratios(Planner.load(model), 8.0)
    stored = [r if math.isfinite(r) else None for r in ratios]
    atomic_write(cache, json.dumps({"model_sha256": sha, "ratios": stored}) + "\n")
    return ratios


class Final(NamedTuple):
    """What a finished cell gives the summary."""

    seed: int
    val_success: float
    wall_time_s: float
    #: success rate and nav time (s) of the sweep's test evaluation (None: not evaluated)
    test_success: float | None = None
    nav_time_s: float | None = None
    #: the test evaluation's mean discounted return under the paper's reward (whatever reward
    #: the cell trained with, e.g. a progress term)
    reward: float | None = None
    #: :func:`open_space_ratios` of the exported graph (None: not exported)
    open8: list[float] | None = None


def summarize(finals: dict[tuple[str, str], list[Final]], presets: list[str]) -> list[dict]:
    """One row per (preset, state) from the :class:`Final` of each finished cell: means over
    seeds with a 95 % t-interval over seeds (:func:`cdplan.eval.stats.seed_interval`; empty
    with fewer than two seeds), per-seed values, and, when the grid has a ``baseline`` preset,
    the difference of the validation means from the baseline's of the same state over the
    seeds both have finished (paired by seed). ``open8_*``: per seed, of
    :func:`open_space_ratios`' 9 goals, how many were reached and the median time ratio
    (``inf`` when fewer than half arrived)."""
    from cdplan.eval.stats import seed_interval

    def interval(values: list[float]) -> str:
        ci = seed_interval(values)
        return "" if ci is None else f"[{ci[0]:.3f}, {ci[1]:.3f}]"

    base = {
        state: {f.seed: f.val_success for f in runs}
        for (preset, state), runs in finals.items()
        if preset == BASELINE
    }
    order = {p: i for i, p in enumerate(presets)}
    table = []
    for (preset, state), runs in sorted(
        finals.items(), key=lambda kv: (kv[0][1], order.get(kv[0][0], len(order)), kv[0][0])
    ):
        runs = sorted(runs, key=lambda f: f.seed)
        vals = [f.val_success for f in runs]
        tests = [f.test_success for f in runs if f.test_success is not None]
        navs = [f.nav_time_s for f in runs if f.nav_time_s is not None]
        rewards = [f.reward for f in runs if f.reward is not None]
        opens = [f.open8 for f in runs if f.open8 is not None]
        ref = base.get(state, {})
        paired = [f.val_success - ref[f.seed] for f in runs if f.seed in ref]
        table.append(
            {
                "preset": preset,
                "state": state,
                "seeds": " ".join(str(f.seed) for f in runs),
                "val_success_mean": statistics.fmean(vals),
                "val_success_ci95": interval(vals),
                "val_success_per_seed": " ".join(f"{v:.3f}" for v in vals),
                "val_minus_baseline": (
                    statistics.fmean(paired) if paired and preset != BASELINE else None
                ),
                "wall_time_min_mean": statistics.fmean(f.wall_time_s for f in runs) / 60,
                "wall_time_min_per_seed": " ".join(f"{f.wall_time_s / 60:.1f}" for f in runs),
                "test_success_mean": statistics.fmean(tests) if tests else None,
                "test_success_per_seed": " ".join(f"{t:.3f}" for t in tests),
                "test_nav_time_s_mean": statistics.fmean(navs) if navs else None,
                "test_reward_mean": statistics.fmean(rewards) if rewards else None,
                "open8_arrived": " ".join(
                    f"{sum(math.isfinite(r) for r in o)}/{len(o)}" for o in opens
                ),
                "open8_median_ratio": " ".join(f"{statistics.median(o):.2f}" for o in opens),
            }
        )
    return table


def _csv_text(rows: list[dict[str, Any]], columns) -> str:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(columns), lineterminator="\n")
    w.writeheader()
    w.writerows(rows)
    return buf.getvalue()


def _markdown(table: list[dict[str, Any]]) -> str:
    def fmt(x: Any) -> str:
        return "" if x is None else f"{x:.3f}" if isinstance(x, float) else str(x)

    cols = list(table[0]) if table else ["preset"]
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    lines += ["| " + " | ".join(fmt(r[c]) for c in cols) + " |" for r in table]
    return "\n".join(lines) + "\n"


def read_curves(path: Path) -> list[dict[str, Any]]:
    """Curve rows (:data:`CURVE_COLUMNS`) from a CSV such as ``curves.csv``."""
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    if rows and set(CURVE_COLUMNS) - set(rows[0]):
        raise ValueError(f"{path}: expected columns {list(CURVE_COLUMNS)}, got {list(rows[0])}")
    return [
        {
            **r,
            "seed": int(r["seed"]),
            "episode": int(r["episode"]),
            "wall_time": float(r["wall_time"]),
            **{k: _rate(r[k]) for k in ("success", "collision", "timeout")},
        }
        for r in rows
    ]


def mean_curve(
    runs: list[list[tuple[int, float, float]]],
) -> tuple[list[float], list[float]]:
    """The mean over seeds of ``(episode, wall time, success)`` points at each episode that
    every seed validated at: ``(mean wall times, mean successes)`` in episode order."""
    common = set.intersection(*({e for e, _, _ in pts} for pts in runs))
    xs, ys = [], []
    for episode in sorted(common):
        at = [next((t, v) for e, t, v in pts if e == episode) for pts in runs]
        xs.append(statistics.fmean(t for t, _ in at))
        ys.append(statistics.fmean(v for _, v in at))
    return xs, ys


def plot(
    curves: list[dict[str, Any]],
    presets: list[str],
    states: list[str],
    reference: list[dict[str, Any]] | None = None,
) -> bytes:
    """The success-vs-wall-time figure as PNG bytes; ``reference`` rows (other presets, e.g.
    from earlier sessions) are drawn dashed, after the spec's presets. A preset with several
    seeds: one faint line per seed and a bold one through their means (:func:`mean_curve`)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(states), figsize=(6 * len(states), 4.5), squeeze=False)
    reference = reference or []
    ref_presets = [p for p in dict.fromkeys(r["preset"] for r in reference) if p not in presets]
    colours = plt.get_cmap("tab10" if len(presets) + len(ref_presets) <= 10 else "tab20")
    everything = [*curves, *reference]
    for ax, state in zip(axes[0], states, strict=True):
        for k, preset in enumerate([*presets, *ref_presets]):
            style = "--o" if preset in ref_presets else "-o"
            runs = defaultdict(list)
            for r in everything:
                if r["state"] == state and r["preset"] == preset and r["success"] is not None:
                    runs[r["seed"]].append((r["episode"], r["wall_time"] / 60, r["success"]))
            if not runs:
                continue
            colour = colours(k % 20)
            thin = len(runs) > 1  # several seeds: each faint, their mean drawn bold
            for pts in runs.values():
                _, xs, ys = zip(*sorted(pts), strict=True)
                label = None if thin else preset
                alpha = 0.3 if thin else 1.0
                ax.plot(xs, ys, style, ms=2, lw=0.7, color=colour, alpha=alpha, label=label)
            if thin:
                xs, ys = mean_curve(list(runs.values()))
                n = len(runs)
                ax.plot(xs, ys, style, ms=3, lw=1.8, color=colour, label=f"{preset} ({n} seeds)")
        ax.set(title=state, xlabel="wall time (min)", ylabel="validation success", ylim=(0, 1))
        ax.grid(alpha=0.3)
    axes[0][-1].legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    return buf.getvalue()


def main(argv: list[str] | None = None) -> int:
    sys.path.insert(0, str(ROOT))
    from cdplan.files import atomic_write
    from cdplan.sweep.runner import run_sweep, statuses
    from cdplan.sweep.spec import parse_spec

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spec", type=Path, default=DEFAULT_SPEC, help="the sweep spec (TOML)")
    ap.add_argument("--base", help="base preset of every experiment (e.g. smoke)")
    ap.add_argument("--seeds", type=lambda s: [int(x) for x in s.split(",")], help="e.g. 0,1,2")
    ap.add_argument("--states", type=lambda s: s.split(","), help="e.g. noncausal,causal")
    ap.add_argument("--out", help="the sweep's folder (default: the spec's [sweep] out)")
    ap.add_argument("--jobs", type=int, help="cells at once (default: the spec's)")
    ap.add_argument("--eval-cases", type=int, help="test cases per obstacle set")
    ap.add_argument(
        "--results", type=Path, default=ROOT / "results" / "train_experiments", help="tables"
    )
    ap.add_argument(
        "--reference-curves",
        type=Path,
        help="a curves CSV (same columns as curves.csv) of other presets to draw dashed beside",
    )
    ap.add_argument("--dry-run", action="store_true", help="list the cells and their status")
    ap.add_argument("--collect-only", action="store_true", help="tables from finished cells")
    args = ap.parse_args(argv)
    overrides = {option: getattr(args, option) for option in SPEC_OVERRIDES}
    data = spec_data(args.spec, base=args.base, **overrides)
    spec = parse_spec(data, name=args.spec.stem)
    if args.dry_run:
        for cell_id, status in statuses(spec).items():
            print(f"{status:8s} {cell_id}")
        return 0
    ok = True
    if not args.collect_only:
        ok = run_sweep(spec).ok
    curves, table = collect(spec)
    res = args.results
    res.mkdir(parents=True, exist_ok=True)
    atomic_write(res / "curves.csv", _csv_text(curves, CURVE_COLUMNS))
    if table:
        atomic_write(res / "summary.csv", _csv_text(table, list(table[0])))
    atomic_write(res / "summary.md", _markdown(table))
    presets = list(spec.grid["preset"])
    reference = read_curves(args.reference_curves) if args.reference_curves else []
    figure = plot(curves, presets, list(spec.grid["state"]), reference)
    atomic_write(res / "curves.png", figure)
    print(_markdown(table))
    print(f"wrote {res}/curves.csv, summary.md, summary.csv, curves.png")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
