"""Seeded test sets: which cases, which obstacle counts, which attack.

A :class:`TestSet` is a block of test cases ``make_cases(scenario, cases, obstacles, "test",
seed, start=start)`` plus an optional position attack (paper eq. 9). Cases come from the
simulator's ``"test"`` split: training uses ``"train"`` and validation ``"val"``, so the three
never share a random stream whatever the seed numbers (``cdplan.sim.cases``).

Several sets in one evaluation (``--obstacles 1,2,...,10``) use disjoint index blocks: set ``j``
holds case indices ``[j * cases, (j + 1) * cases)`` so the sets are independent (with one block
per set, two sets with different counts would otherwise share their first draws). Because case
``i`` never depends on how many cases are drawn, a set of 100 is the first 100 cases of the set
of 1500 with the same seed, obstacles and start (the paper's Table 1 sets behave the same way).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from cdplan.sim import Attack
from cdplan.sim.cases import parse_obstacle_count

ObstacleSpec = int | tuple[int, int]


def format_obstacles(obstacles: ObstacleSpec) -> str:
    """``5`` -> ``"5"``, ``(1, 10)`` -> ``"1-10"``."""
    if isinstance(obstacles, tuple):
        return (
            str(obstacles[0]) if obstacles[0] == obstacles[1] else f"{obstacles[0]}-{obstacles[1]}"
        )
    return str(obstacles)


def parse_obstacle_item(text: str, option: str = "--obstacles") -> ObstacleSpec:
    """``"5"`` -> 5, ``"1-10"`` -> (1, 10); ValueError naming ``option`` otherwise."""
    return parse_obstacle_count(
        text,
        option=option,
        expected="a count like 5, a range like 1-10 or a comma list of them (1,2,3 or 1-4,6-13)",
    )


def parse_obstacles(text: str, option: str = "--obstacles") -> list[ObstacleSpec]:
    """A comma list of counts / ranges, one test set each: ``"1-10"`` -> ``[(1, 10)]``,
    ``"1,2,3"`` -> ``[1, 2, 3]``. Duplicates are refused."""
    items = [s for s in str(text).split(",")]
    if not items or any(not s.strip() for s in items):
        raise ValueError(
            f"{option}: expected a count like 5, a range like 1-10 or a comma list of them "
            f"(1,2,3 or 1-4,6-13), got {text!r}"
        )
    out = [parse_obstacle_item(s, option) for s in items]
    names = [format_obstacles(o) for o in out]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ValueError(
            f"{option}: each obstacle set may appear once, got {dup} twice in {text!r}"
        )
    return out


def parse_attack(text: str | None, option: str = "--attack") -> Attack | None:
    """``"P,DELTA"`` -> :class:`~cdplan.sim.Attack`; P as a fraction (0.1) or percent (10%).

    ``None``, ``""`` or ``"none"`` mean no attack; ``"0,0"`` is the attack-free setting too.
    """
    if text is None or str(text).strip().lower() in ("", "none"):
        return None
    parts = str(text).split(",")
    msg = (
        f"{option}: expected P,DELTA with P the attack probability in [0, 1] (or a percentage "
        f"like 10%) and DELTA >= 0 the attack radius in m, e.g. 0.1,0.5; got {text!r}"
    )
    if len(parts) != 2:
        raise ValueError(msg)
    p_text, d_text = parts[0].strip(), parts[1].strip()
    try:
        p = float(p_text[:-1]) / 100.0 if p_text.endswith("%") else float(p_text)
        delta = float(d_text)
    except ValueError:
        raise ValueError(msg) from None
    if not (0.0 <= p <= 1.0) or not (delta >= 0.0) or delta == float("inf"):
        raise ValueError(msg)
    return Attack(p, delta)


@dataclass(frozen=True)
class TestSet:
    """A block of seeded test cases and the attack applied while running them.

    ``attack_seed``: seeds the attack stream of episode ``i`` as
    ``SeedSequence([attack_seed, i])`` (``cdplan.sim.run_episodes``' rule, with ``i`` the case
    index); defaults to ``seed``.
    """

    __test__ = False  # not a pytest test class despite its name

    label: str
    obstacles: ObstacleSpec
    cases: int
    seed: int = 0
    scenario: str = "circle-crossing"
    start: int = 0
    attack: Attack | None = None
    attack_seed: int | None = None

    def __post_init__(self) -> None:
        if self.cases < 1:
            raise ValueError(f"cases: expected >= 1, got {self.cases}")
        if self.seed < 0:
            raise ValueError(f"seed: expected >= 0, got {self.seed}")
        if self.start < 0:
            raise ValueError(f"start: expected >= 0, got {self.start}")

    @property
    def episode_attack_seed(self) -> int:
        """The seed of the attack streams: ``attack_seed``, or ``seed`` when it is None."""
        return self.seed if self.attack_seed is None else int(self.attack_seed)

    @property
    def max_obstacles(self) -> int:
        """The largest obstacle count of a case (per patch times the patches in long-route)."""
        from cdplan.sim.env import padding_for

        return padding_for(self.scenario, self.obstacles)

    def make_cases(self, start: int | None = None, stop: int | None = None) -> list[Any]:
        """Cases of this set with indices ``[start, stop)`` (default: the whole set)."""
        from cdplan.sim import make_cases

        lo = self.start if start is None else int(start)
        hi = self.start + self.cases if stop is None else int(stop)
        return make_cases(self.scenario, hi - lo, self.obstacles, "test", self.seed, start=lo)

    def env_kwargs(self) -> dict[str, Any]:
        """CrowdNavEnv options for this set (padding = the set's largest count)."""
        return {"scenario": self.scenario, "obstacles": self.obstacles}

    def stream_key(self) -> str:
        """Identity of the episodes this set produces, except the case range (cache key)."""
        a = "none" if self.attack is None else f"{self.attack.p_d:g},{self.attack.delta:g}"
        seed = "" if self.attack is None else f"-as{self.episode_attack_seed}"
        return f"{self.scenario}-o{format_obstacles(self.obstacles)}-test-s{self.seed}-a{a}{seed}"

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description: label, scenario, obstacles, case seed and index range, attack."""
        obst = list(self.obstacles) if isinstance(self.obstacles, tuple) else self.obstacles
        return {
            "label": self.label,
            "scenario": self.scenario,
            "obstacles": obst,
            "cases": self.cases,
            "split": "test",
            "seed": self.seed,
            "case_indices": [self.start, self.start + self.cases],
            "attack": None
            if self.attack is None
            else {"p_d": self.attack.p_d, "delta": self.attack.delta},
            "attack_seed": None if self.attack is None else self.episode_attack_seed,
        }


def sets_for(
    obstacle_sets: list[ObstacleSpec],
    cases: int,
    *,
    seed: int = 0,
    scenario: str = "circle-crossing",
    attack: Attack | None = None,
    attack_seed: int | None = None,
) -> list[TestSet]:
    """One :class:`TestSet` per obstacle spec, set ``j`` on index block ``j`` (module doc)."""
    return [
        TestSet(
            label=format_obstacles(o),
            obstacles=o,
            cases=cases,
            seed=seed,
            scenario=scenario,
            start=j * cases,
            attack=attack,
            attack_seed=attack_seed,
        )
        for j, o in enumerate(obstacle_sets)
    ]
