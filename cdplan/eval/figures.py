"""The paper's figures as matplotlib PNGs (Agg backend, imported only when plotting).

* Fig. 4 (:func:`plot_fig4`): one panel per (method, obstacle count): the robot's path with red
  diamonds at every tick, each obstacle's path with filled dots at every tick, tick numbers
  every ``label_every`` ticks (like the paper's time instants), hollow circles of true radius at
  the final positions, start and goal marked.
* Fig. 5 (:func:`plot_fig5`): success, failure, nav time and reward of each method against the
  attack settings of Table 4 (in the paper's order), with 95% intervals.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from cdplan.files import atomic_write
from cdplan.sim import ModelRef

from .testsets import TestSet


def record_trajectory(model: ModelRef, tset: TestSet) -> dict[str, Any]:
    """Run the first case of ``tset`` with ``model`` and keep every tick's true positions.

    Returns ``robot`` [[x, y]] (T + 1 positions, world frame, m), ``obstacles`` [T + 1][n][2],
    ``obstacle_radii``, ``robot_radius``, ``goal``, ``outcome``, ``time`` (s), ``dt``, ``case``.
    """
    from cdplan.sim import CrowdNavEnv, PositionAttack, attack_episode_seed, run_episode

    case = tset.make_cases()[0]
    base = CrowdNavEnv(**tset.env_kwargs())
    env: Any = base if tset.attack is None else PositionAttack(base, tset.attack)
    robot = [list(case.robot_start)]
    obstacles = [[list(p) for p in case.obstacle_starts]]

    def on_step(obs: Any, action: Any, reward: float, info: Any) -> None:
        robot.append([float(v) for v in base.robot_pos])
        crowd = base.crowd
        assert crowd is not None  # on_step runs after reset, which builds the crowd
        obstacles.append(crowd.positions.tolist())

    seed = (
        None if tset.attack is None else attack_episode_seed(tset.episode_attack_seed, tset.start)
    )
    rec = run_episode(env, model.load(), case, case_index=tset.start, seed=seed, on_step=on_step)
    env.close()
    return {
        "robot": robot,
        "obstacles": obstacles,
        "obstacle_radii": list(case.obstacle_radii),
        "robot_radius": case.robot_radius,
        "goal": list(case.robot_goal),
        "outcome": rec.outcome,
        "time": rec.time,
        "dt": base.time_step,
        "case": case.to_dict(),
    }


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig: Any, path: Path) -> Path:
    import io

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90, bbox_inches="tight")
    return atomic_write(path, buf.getvalue())


def plot_fig4(
    trajectories: dict[str, dict[str, dict[str, Any]]],
    methods: Sequence[str],
    path: str | Path,
    *,
    label_every: int = 4,
) -> Path:
    """Fig. 4: ``trajectories[method][obstacle set]`` (from :func:`record_trajectory`)."""
    import numpy as np
    from matplotlib.patches import Circle

    plt = _pyplot()
    set_labels = list(next(iter(trajectories.values())))
    fig, axes = plt.subplots(
        len(methods),
        len(set_labels),
        figsize=(5.2 * len(set_labels), 5.2 * len(methods)),
        squeeze=False,
    )
    # tab10 without its red (index 3): red is the robot's colour, as in the paper's figure.
    palette = [plt.get_cmap("tab10")(k) for k in (0, 1, 2, 4, 5, 6, 7, 8, 9)]
    for i, method in enumerate(methods):
        for j, label in enumerate(set_labels):
            ax = axes[i][j]
            t = trajectories[method][label]
            robot = np.asarray(t["robot"])
            obst = np.asarray(t["obstacles"])  # (T + 1, n, 2)
            for k in range(obst.shape[1]):
                c = palette[k % len(palette)]
                ax.plot(obst[:, k, 0], obst[:, k, 1], "-", color=c, lw=1, alpha=0.8)
                ax.plot(obst[:, k, 0], obst[:, k, 1], "o", color=c, ms=3)
                for step in range(0, obst.shape[0], label_every):
                    ax.annotate(
                        str(step),
                        obst[step, k],
                        fontsize=6,
                        color=c,
                        xytext=(2, 2),
                        textcoords="offset points",
                    )
                ax.add_patch(Circle(obst[-1, k], t["obstacle_radii"][k], fill=False, color=c))
                ax.annotate(
                    f"{k + 1}",
                    obst[0, k],
                    fontsize=8,
                    color=c,
                    weight="bold",
                    xytext=(-8, -10),
                    textcoords="offset points",
                )
            ax.plot(robot[:, 0], robot[:, 1], "-", color="red", lw=1.5)
            ax.plot(robot[:, 0], robot[:, 1], "D", color="red", ms=4)
            for step in range(0, robot.shape[0], label_every):
                ax.annotate(
                    str(step),
                    robot[step],
                    fontsize=7,
                    color="darkred",
                    xytext=(3, -8),
                    textcoords="offset points",
                )
            ax.add_patch(Circle(robot[-1], t["robot_radius"], fill=False, color="red", lw=1.5))
            ax.plot(*t["goal"], "*", color="black", ms=12)
            ax.set_title(
                f"{method}, {label} obstacles: {t['outcome']} at {t['time']:.2f} s", fontsize=10
            )
            ax.set_aspect("equal")
            ax.set_xlim(-5.5, 5.5)
            ax.set_ylim(-5.5, 5.5)
            ax.set_xlabel("x (m)")
            ax.set_ylabel("y (m)")
            ax.grid(alpha=0.3)
    fig.suptitle(
        f"Trajectories (markers every {t['dt']:g} s, numbers = tick index); robot red",
        fontsize=11,
    )
    out = _save(fig, Path(path))
    plt.close(fig)
    return out


def plot_fig5(result: dict[str, Any], path: str | Path) -> Path:
    """Fig. 5 from a table4-style result (``results[method][attack label]``)."""
    import numpy as np

    plt = _pyplot()
    rows = [r for r in result["rows"]]
    panels = (
        ("success_rate", "success rate"),
        ("failure_rate", "failure rate"),
        ("nav_time", "nav time (s)"),
        ("reward", "reward"),
    )
    fig, axes = plt.subplots(1, 4, figsize=(18, 4))
    x = np.arange(len(rows))
    for ax, (key, title) in zip(axes, panels, strict=True):
        for k, (method, res) in enumerate(result["results"].items()):
            y = np.array(
                [np.nan if res[r]["mean"][key] is None else res[r]["mean"][key] for r in rows]
            )
            lo = np.array(
                [np.nan if res[r]["ci95"][key] is None else res[r]["ci95"][key][0] for r in rows]
            )
            hi = np.array(
                [np.nan if res[r]["ci95"][key] is None else res[r]["ci95"][key][1] for r in rows]
            )
            ax.errorbar(
                x + (k - 0.5) * 0.12,
                y,
                yerr=[y - lo, hi - y],
                marker="os^v"[k % 4],
                capsize=3,
                label=method,
            )
        ax.set_xticks(x, rows, rotation=45)
        ax.set_xlabel("attack P_D / delta (m)")
        ax.set_title(title)
        ax.grid(alpha=0.3)
    axes[0].legend()
    fig.suptitle("Performance against attack strength (95% intervals)")
    out = _save(fig, Path(path))
    plt.close(fig)
    return out
