"""The paper's experiments as named presets (section 6.2-6.4): which models, which test sets.

=========  ==============================================================================
protocol   what it runs (circle-crossing, split "test", test seed ``--test-seed``)
=========  ==============================================================================
table1     sets of 100, 200, ..., 1500 cases with 1-10 obstacles (``--sizes``); nested: the
           set of n cases is the first n cases of the largest set (as the paper's Table 1)
table2     Levene's test and the t-test between the two planners over table1's sets
table3     ten independent 500-case sets with exactly 1, 2, ..., 10 obstacles
table4     one 500-case 1-10 obstacle set, attack-free and under the eight attacks
           P_D in {10, 20, 30, 40}% x delta in {0.5, 1} m (paper eq. 9)
table5     planners trained on 5 obstacles (``t5`` runs); seen = a 5-obstacle set, unseen =
           a 1-4 and a 6-13 obstacle set (500 cases each; "unseen" = mean of the two)
fig4       trajectories of both planners on test case ``--case`` with 5 and with 10 obstacles
fig5       success, failure, nav time and reward against attack strength (table4's sets)
=========  ==============================================================================

The models of a protocol come from training runs (``family`` "paper" or "t5", see
:mod:`cdplan.eval.runs`) or from ``--models``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from cdplan.sim import Attack

from .testsets import TestSet, sets_for

#: Table 1's set sizes.
TABLE1_SIZES = tuple(range(100, 1501, 100))
#: Table 4's attack settings, in the paper's row order: (P_D, delta m); the first is no attack.
ATTACKS: tuple[tuple[float, float], ...] = (
    (0.0, 0.0),
    (0.1, 0.5),
    (0.1, 1.0),
    (0.2, 0.5),
    (0.2, 1.0),
    (0.3, 0.5),
    (0.3, 1.0),
    (0.4, 0.5),
    (0.4, 1.0),
)
SET_CASES = 500


def attack_label(p_d: float, delta: float) -> str:
    """``(0.1, 0.5)`` -> ``"10%/0.5"``; the attack-free setting is ``"0%/0"``."""
    return f"{round(p_d * 100):d}%/{delta:g}"


@dataclass(frozen=True)
class Protocol:
    """A named experiment: ``paper`` (what it reproduces), ``family`` (the training runs it
    needs: ``"paper"`` = trained on 1-10 obstacles, ``"t5"`` = on 5), ``kind`` (``"table"`` or
    ``"figure"``)."""

    name: str
    paper: str
    family: str
    kind: str
    summary: str

    def test_sets(
        self,
        *,
        seed: int = 0,
        sizes: Sequence[int] | None = None,
        cases: int | None = None,
        case: int = 0,
    ) -> list[TestSet]:
        """The protocol's test sets. ``sizes``: table1/table2 set sizes; ``cases``: cases per
        set of table3/table4/table5/fig5 (default 500); ``case``: fig4's case index."""
        n = SET_CASES if cases is None else int(cases)
        if n < 1:
            raise ValueError(f"cases: expected >= 1, got {cases}")
        if self.name in ("table1", "table2"):
            chosen = TABLE1_SIZES if sizes is None else tuple(int(s) for s in sizes)
            if not chosen or any(s < 1 for s in chosen) or len(set(chosen)) != len(chosen):
                raise ValueError(f"sizes: expected distinct set sizes >= 1, got {sizes!r}")
            return [TestSet(label=str(s), obstacles=(1, 10), cases=s, seed=seed) for s in chosen]
        if self.name == "table3":
            return sets_for(list(range(1, 11)), n, seed=seed)
        if self.name in ("table4", "fig5"):
            return [
                TestSet(
                    label=attack_label(p, d),
                    obstacles=(1, 10),
                    cases=n,
                    seed=seed,
                    attack=None if p == 0.0 else Attack(p, d),
                )
                for p, d in ATTACKS
            ]
        if self.name == "table5":
            return sets_for([5, (1, 4), (6, 13)], n, seed=seed)
        if self.name == "fig4":
            if case < 0:
                raise ValueError(f"case: expected >= 0, got {case}")
            return [
                TestSet(label=str(k), obstacles=k, cases=1, seed=seed, start=case) for k in (5, 10)
            ]
        raise ValueError(f"protocol {self.name!r} has no test sets")  # pragma: no cover


PROTOCOLS: dict[str, Protocol] = {
    p.name: p
    for p in (
        Protocol(
            "table1", "Table 1", "paper", "table", "test sets of 100..1500 cases, 1-10 obstacles"
        ),
        Protocol(
            "table2",
            "Table 2",
            "paper",
            "table",
            "Levene's test and t-test over table1's sets (success, failure, nav time, reward)",
        ),
        Protocol(
            "table3", "Table 3", "paper", "table", "500-case sets with 1, 2, ..., 10 obstacles"
        ),
        Protocol(
            "table4",
            "Table 4",
            "paper",
            "table",
            "no attack and eight position attacks (P_D 10-40%, delta 0.5/1 m), 500 cases",
        ),
        Protocol(
            "table5",
            "Table 5",
            "t5",
            "table",
            "trained on 5 obstacles: seen (5) and unseen (1-4, 6-13) obstacle counts",
        ),
        Protocol("fig4", "Fig. 4", "paper", "figure", "trajectories with 5 and 10 obstacles"),
        Protocol(
            "fig5",
            "Fig. 5",
            "paper",
            "figure",
            "success, failure, nav time, reward against attack strength",
        ),
    )
}


def get_protocol(name: str) -> Protocol:
    """The named protocol of :data:`PROTOCOLS`; an unknown ``name`` raises ``ValueError``."""
    if name not in PROTOCOLS:
        raise ValueError(f"protocol: expected one of {list(PROTOCOLS)}, got {name!r}")
    return PROTOCOLS[name]
