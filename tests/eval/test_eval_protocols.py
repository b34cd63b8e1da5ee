"""Protocol definitions, test-set seeding, the paper data module and the runs convention."""

from __future__ import annotations

import re

import numpy as np
import pytest

from cdplan.cli import build_parser
from cdplan.eval import paper
from cdplan.eval.protocols import ATTACKS, PROTOCOLS, get_protocol
from cdplan.eval.runs import prepare, run_dirs
from cdplan.eval.testsets import parse_attack, parse_obstacles, sets_for


def test_protocol_names_match_the_cli():
    reproduce = build_parser()._subparsers._group_actions[0].choices["reproduce"]
    (protocol,) = [a for a in reproduce._actions if a.dest == "protocol"]
    assert tuple(protocol.choices) == tuple(PROTOCOLS)
    with pytest.raises(ValueError, match=re.escape("protocol: expected one of")):
        get_protocol("table9")


def test_table1_sets_are_nested_prefixes():
    sets = get_protocol("table1").test_sets(seed=0)
    assert [s.cases for s in sets] == list(range(100, 1501, 100))
    small = get_protocol("table1").test_sets(seed=0, sizes=[3, 5])
    a, b = (s.make_cases() for s in small)
    assert a == b[:3]  # the set of 3 is the first 3 cases of the set of 5
    assert get_protocol("table2").test_sets(seed=0) == sets


def test_table3_sets_are_independent_blocks():
    sets = get_protocol("table3").test_sets(seed=0)
    assert [s.obstacles for s in sets] == list(range(1, 11))
    assert [s.start for s in sets] == [500 * j for j in range(10)]
    assert all(s.cases == 500 and s.attack is None for s in sets)


def test_table4_has_nine_settings():
    sets = get_protocol("table4").test_sets(seed=0)
    assert len(sets) == 9 == len(ATTACKS)
    assert sets[0].attack is None and sets[0].label == "0%/0"
    attacks = {(s.attack.p_d, s.attack.delta) for s in sets[1:]}
    assert attacks == {(p, d) for p in (0.1, 0.2, 0.3, 0.4) for d in (0.5, 1.0)}
    # Same cases under every attack (the paper's attack-free row equals Table 1's 500 row).
    assert {(s.obstacles, s.start, s.cases, s.seed) for s in sets} == {((1, 10), 0, 500, 0)}
    assert get_protocol("fig5").test_sets(seed=0) == sets


def test_table5_and_fig4_sets():
    t5 = get_protocol("table5")
    assert t5.family == "t5"
    assert [s.obstacles for s in t5.test_sets(seed=0)] == [5, (1, 4), (6, 13)]
    f4 = get_protocol("fig4").test_sets(seed=0, case=3)
    assert [(s.obstacles, s.cases, s.start) for s in f4] == [(5, 1, 3), (10, 1, 3)]


def test_parse_obstacles_and_attack():
    assert parse_obstacles("1-10") == [(1, 10)]
    assert parse_obstacles("1,2,3") == [1, 2, 3]
    assert parse_obstacles("5,1-4,6-13") == [5, (1, 4), (6, 13)]
    with pytest.raises(ValueError, match=re.escape("--obstacles: expected a count like 5")):
        parse_obstacles("1-x")
    with pytest.raises(ValueError, match=re.escape("--obstacles: expected a count like 5")):
        parse_obstacles("10-1")
    with pytest.raises(ValueError, match=re.escape("--obstacles: expected a count like 5")):
        parse_obstacles("1,,2")
    with pytest.raises(ValueError, match=re.escape("each obstacle set may appear once")):
        parse_obstacles("3,3")
    a = parse_attack("10%,0.5")
    assert (a.p_d, a.delta) == (0.1, 0.5)
    assert parse_attack("0.4,1") == parse_attack("40%,1")
    assert parse_attack(None) is None and parse_attack("none") is None
    for bad in ("0.1", "1.5,0.5", "0.1,-1", "x,1", "0.1,0.5,2", "0.1,inf"):
        with pytest.raises(ValueError, match=re.escape("--attack: expected P,DELTA")):
            parse_attack(bad)


def test_sets_for_streams_differ():
    a, b = sets_for([3, 4], 2, seed=0)
    assert a.stream_key() != b.stream_key()
    ca, cb = a.make_cases(), b.make_cases()
    assert [c.origin["index"] for c in ca + cb] == [0, 1, 2, 3]


def test_paper_average_rows_match_their_tables():
    for m in paper.METHODS:
        for key, value in paper.TABLE1_AVERAGE[m].items():
            mean = np.mean([row[m][key] for row in paper.TABLE1.values()])
            assert mean == pytest.approx(value, abs=1e-3)  # the paper truncates
    assert len(paper.TABLE3) == 10 and len(paper.TABLE4) == 9
    assert paper.TABLE4[(0.0, 0.0)] == paper.TABLE1[500]  # the paper reuses the 500-case set


def test_runs_convention_and_missing_runs(tmp_path):
    dirs = run_dirs(tmp_path, "paper", [0, 1])
    assert [d.path.name for d in dirs] == [
        "paper-lstm-rl-noncausal-s0",
        "paper-lstm-rl-causal-s0",
        "paper-lstm-rl-noncausal-s1",
        "paper-lstm-rl-causal-s1",
    ]
    t5 = run_dirs(tmp_path, "t5", [2])[1]
    assert t5.train_command() == (
        f"cdplan train --backbone lstm-rl --state causal --preset paper --seed 2 "
        f"--obstacles-low 5 --obstacles-high 5 --out {t5.path}"
    )
    dirs[0].path.mkdir()  # a run in progress: never trained over
    with pytest.raises(ValueError, match=re.escape("exists without model.pt")) as err:
        prepare(dirs)
    assert "--train-missing" in str(err.value)
    assert "cdplan export" in str(err.value)
    with pytest.raises(ValueError, match=re.escape("exists without model.pt")):
        prepare(dirs, train_missing=True)
