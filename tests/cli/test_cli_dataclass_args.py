"""The dataclass -> argparse generator on a toy dataclass: help, types, defaults, errors."""

from __future__ import annotations

import argparse
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import pytest

from cdplan.cli._dataclass_args import DataclassOptions, arg_type, attribute_docstrings


def _percent(text: str) -> float:
    return float(text.rstrip("%")) / 100


@dataclass(frozen=True)
class Toy:
    rate_hz: float = 10.0
    """Control rate (Hz), 95% of ticks on time."""
    name: str = "toy"
    count: int = field(default=3, metadata={"help": "how many, from metadata"})
    verbose: bool = False
    """Print more."""
    limit: int | None = None
    """Optional limit; none for no limit."""
    mode: Literal["fast", "slow"] = "fast"
    """Speed mode."""
    band: tuple[int, int] = (1, 10)
    """Inclusive range."""
    weights: tuple[float, ...] = (0.5,)
    """Any number of weights."""
    out: Path | None = None
    """Where to write."""
    loss: float = field(default=0.0, metadata={"parse": _percent, "metavar": "PCT"})
    """Loss as a percentage, e.g. 5%."""

    def __post_init__(self) -> None:
        if self.count < 0:
            raise ValueError(f"count: expected >= 0, got {self.count}")


def _parser(**kw) -> tuple[argparse.ArgumentParser, DataclassOptions[Toy]]:
    p = argparse.ArgumentParser(prog="toy")
    opts = DataclassOptions(Toy, **kw)
    opts.add_to(p)
    return p, opts


def test_attribute_docstrings_are_read_from_the_source():
    docs = attribute_docstrings(Toy)
    assert docs["rate_hz"] == "Control rate (Hz), 95% of ticks on time."
    assert docs["band"] == "Inclusive range."
    assert "name" not in docs and "count" not in docs


def test_help_has_docstrings_metadata_meaningful_defaults_and_single_percent(capsys):
    p, _ = _parser()
    with pytest.raises(SystemExit):
        p.parse_args(["--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "--rate-hz X Control rate (Hz), 95% of ticks on time. (default: 10.0)" in text
    assert "--count N how many, from metadata (default: 3)" in text
    assert "--verbose, --no-verbose Print more. (default: false)" in text
    assert "--mode {fast,slow} Speed mode. (default: fast)" in text
    assert "--band INT,INT Inclusive range. (default: 1,10)" in text
    assert "--loss PCT Loss as a percentage, e.g. 5%. (default: 0.0)" in text
    assert "--limit N Optional limit; none for no limit." + " --mode" in text
    assert "(default: None)" not in text and "%%" not in text


def test_types_parse_and_unset_options_are_not_given():
    p, opts = _parser()
    args = p.parse_args(
        ["--rate-hz", "5", "--no-verbose", "--limit", "7", "--band", "0,4", "--weights", "(1, 2.5)"]
    )
    assert opts.given(args) == {
        "rate_hz": 5.0,
        "verbose": False,
        "limit": 7,
        "band": (0, 4),
        "weights": (1.0, 2.5),
    }
    toy = opts.build(p.parse_args(["--limit", "none", "--out", "a/b.json", "--loss", "5%"]))
    assert toy == Toy(limit=None, out=Path("a/b.json"), loss=0.05)


def test_build_merges_base_then_given_then_extra():
    p, opts = _parser()
    args = p.parse_args(["--count", "5"])
    assert opts.build(args, base={"count": 1, "name": "base"}) == Toy(count=5, name="base")
    assert opts.build(args, name="extra") == Toy(count=5, name="extra")


def test_bad_values_are_argparse_errors(capsys):
    p, _ = _parser()
    for argv, msg in (
        (["--band", "1,2,3"], "argument --band: invalid tuple value: '1,2,3'"),
        (["--mode", "medium"], "argument --mode: invalid choice: 'medium'"),
        (["--count", "x"], "argument --count: invalid int value: 'x'"),
    ):
        with pytest.raises(SystemExit) as exc:
            p.parse_args(argv)
        assert exc.value.code == 2
        assert msg in capsys.readouterr().err


def test_post_init_value_error_is_one_line_exit_2_with_a_parser(capsys):
    p, opts = _parser()
    args = p.parse_args(["--count", "-1"])
    with pytest.raises(ValueError, match=re.escape("count (--count): expected >= 0, got -1")):
        opts.build(args)
    with pytest.raises(SystemExit) as exc:
        opts.build(args, parser=p)
    assert exc.value.code == 2
    assert capsys.readouterr().err == "toy: error: count (--count): expected >= 0, got -1\n"


def test_exclude_options_and_no_defaults(capsys):
    p, _ = _parser(
        exclude=("out",), show_defaults=False, options={"name": {"help": "custom", "metavar": "N"}}
    )
    with pytest.raises(SystemExit):
        p.parse_args(["--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "--out" not in text and "(default:" not in text and "--name N custom" in text
    with pytest.raises(ValueError, match=re.escape("options: not fields of Toy: ['nope']")):
        DataclassOptions(Toy, options={"nope": {}})


@dataclass(frozen=True)
class Inner:
    seed: int = 0
    """Seed of the inner draws."""
    key: bytes | None = None
    """A ``bytes`` key; no generated option for it."""


def test_flags_prefix_default_text_and_a_command_type(capsys):
    p = argparse.ArgumentParser(prog="toy")
    toy = DataclassOptions(
        Toy,
        flags={"rate_hz": ("--rate", "--hz")},
        default_text={"name": "the run's name"},
    )
    inner = DataclassOptions(
        Inner, prefix="inner_", options={"key": {"type": str.encode, "metavar": "KEY"}}
    )
    toy.add_to(p)
    inner.add_to(p)
    args = p.parse_args(["--hz", "4", "--inner-seed", "2", "--inner-key", "k"])
    assert toy.given(args) == {"rate_hz": 4.0}
    assert inner.build(args) == Inner(seed=2, key=b"k")
    assert toy.option_name("rate_hz") == "--rate" and inner.dest("seed") == "inner_seed"
    with pytest.raises(SystemExit):
        p.parse_args(["--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "--rate X, --hz X Control rate (Hz)" in text and "--rate-hz" not in text
    assert "--name TEXT default: the run's name --count" in text
    assert "--inner-key KEY A bytes key; no generated option for it." in text
    with pytest.raises(TypeError, match=re.escape("key: no option for type <class 'bytes'>")):
        DataclassOptions(Inner).add_to(argparse.ArgumentParser())


def test_errors_name_the_flag_and_arg_type_keeps_the_message(capsys):
    p = argparse.ArgumentParser(prog="toy")
    opts = DataclassOptions(Toy, flags={"count": ("--n",)})
    opts.add_to(p)
    with pytest.raises(ValueError, match=re.escape("count (--n): expected >= 0, got -1")):
        opts.build(p.parse_args(["--n", "-1"]))

    def positive(text: str) -> int:
        if int(text) <= 0:
            raise ValueError(f"expected > 0, got {text}")
        return int(text)

    q = argparse.ArgumentParser(prog="toy")
    q.add_argument("--k", type=arg_type(positive))
    with pytest.raises(SystemExit):
        q.parse_args(["--k", "0"])
    assert (
        capsys.readouterr().err.splitlines()[-1] == "toy: error: argument --k: expected > 0, got 0"
    )
