"""A user's error is one line and exit 2, found before any work (and before torch loads)."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

import cdplan
from cdplan.cli import COMMANDS, build_parser, main
from cdplan.cli._checks import check_output_dir, check_output_file

REPO = Path(cdplan.__file__).resolve().parent.parent


@pytest.mark.parametrize("command", [None, *COMMANDS])
def test_help_has_no_default_none_and_no_double_percent(command, capsys):
    with pytest.raises(SystemExit):
        build_parser().parse_args(["--help"] if command is None else [command, "--help"])
    text = capsys.readouterr().out
    assert "(default: None)" not in text
    assert "%%" not in text


def _paths(tmp_path: Path) -> tuple[Path, Path]:
    """A folder, and a file path below a plain file (cannot be created)."""
    blocker = tmp_path / "blocker"
    blocker.write_text("")
    return tmp_path, blocker / "out.json"


# argv template: {dir} is a folder, {bad} a path whose "folder" is a plain file.
OUTPUT_CASES = [
    (["train", "--preset", "smoke", "--out", "{blocker}"], "--out", "expected a folder"),
    (["export", "{dir}", "-o", "{dir}"], "-o/--output", "folder"),
    (["export", "{dir}", "-o", "{bad}"], "-o/--output", "bad"),
    (["export", "{dir}", "-o", "{dir}/m.onnx", "--json", "{bad}"], "--json", "bad"),
    (["eval", "straight", "--cases", "1", "--json", "{bad}"], "--json", "bad"),
    (["eval", "straight", "--cases", "1", "--csv", "{dir}"], "--csv", "folder"),
    (["sim", "--cases", "1", "--json", "{bad}"], "--json", "bad"),
    (["demo", "--cases", "1", "--json", "{bad}"], "--json", "bad"),
    (["mavlink", "--json", "{bad}"], "--json", "bad"),
    (["mavlink", "--trajectory", "{dir}"], "--trajectory", "folder"),
    (["mock-autopilot", "--record", "{bad}"], "--record", "bad"),
]


@pytest.mark.parametrize(("argv", "flag", "kind"), OUTPUT_CASES)
def test_bad_output_paths_are_refused_before_any_work(argv, flag, kind, tmp_path, capsys):
    folder, bad = _paths(tmp_path)
    subs = {"{dir}": str(folder), "{bad}": str(bad), "{blocker}": str(bad.parent)}
    args = [subs.get(a, a.replace("{dir}", str(folder))) for a in argv]
    assert main(args) == 2
    if kind == "bad":
        why = f"cannot write {str(bad)!r}: {str(bad.parent)!r} is not a folder"
    elif kind == "folder":
        why = f"expected a file path, got the folder {str(folder)!r}"
    else:
        why = f"expected a folder, got the file {str(bad.parent)!r}"
    assert capsys.readouterr().err == f"cdplan {argv[0]}: error: {flag}: {why}\n"


def test_unwritable_folder_is_named(tmp_path):
    with pytest.raises(
        ValueError,
        match=re.escape("--json: cannot write '/proc/x/e.json': folder '/proc' is not writable ("),
    ):
        check_output_file("/proc/x/e.json", flag="--json")
    check_output_file(tmp_path / "new" / "deeper" / "e.json", flag="--json")
    check_output_dir(tmp_path / "run", flag="--out")
    assert not (tmp_path / "new").exists() and list(tmp_path.iterdir()) == []


def test_export_of_a_file_that_is_not_a_checkpoint(tmp_path, capsys):
    pytest.importorskip("torch")
    notes = tmp_path / "notes.pt"
    notes.write_text("hello world\n" * 20)  # torch.load alone: a bare KeyError: 101
    assert main(["export", str(notes), "-o", str(tmp_path / "m.onnx")]) == 2
    err = capsys.readouterr().err
    assert err.splitlines()[-1] == (
        f"cdplan export: error: path: {str(notes)!r} is not a cdplan checkpoint or model file "
        "(truncated, or another format; torch.load failed with KeyError)"
    )
    assert "cdplan export: loading" in err  # the stage lines on stderr
    assert not (tmp_path / "m.onnx").exists()


def test_export_of_a_missing_source(tmp_path, capsys):
    assert main(["export", str(tmp_path / "nope"), "-o", str(tmp_path / "m.onnx")]) == 2
    assert capsys.readouterr().err == (
        f"cdplan export: error: RUN_OR_CHECKPOINT: no such file or directory "
        f"{str(tmp_path / 'nope')!r}\n"
    )


def test_eval_with_a_missing_onnx_says_no_such_file(tmp_path, capsys):
    missing = tmp_path / "missing.onnx"
    assert main(["eval", str(missing), "--cases", "1", "--no-progress"]) == 2
    assert capsys.readouterr().err == f"cdplan eval: error: model: no such file {str(missing)!r}\n"


def test_demo_with_an_unknown_model(capsys):
    assert main(["demo", "--models", "nope", "--cases", "1", "--no-progress"]) == 2
    assert capsys.readouterr().err == (
        "cdplan demo: error: --models: no such file 'nope' "
        "(bundled names: ['cd-lstm-rl', 'lstm-rl'])\n"
    )


# Run in one fresh interpreter: after each call, is torch (or pymavlink) loaded? (The CLI
# imports them only to do the work, so help and every argument error must leave them out.)
_PROBE = """
import json, sys, time
from cdplan.cli import main
out = []
for argv in json.loads(sys.argv[1]):
    t0 = time.perf_counter()
    try:
        rc = main(argv)
    except SystemExit as exc:
        rc = exc.code
    heavy = [m for m in ("torch", "pymavlink") if m in sys.modules]
    out.append([argv, rc, heavy, time.perf_counter() - t0])
print(json.dumps(out))
"""


def test_help_and_argument_errors_never_import_torch_or_pymavlink(tmp_path):
    run = str(tmp_path / "run")
    calls = [
        ["train", "--help"],
        ["train", "--out", run, "--rl-episodes", "many"],
        ["train", "--out", run, "--obstacles-low", "5", "--obstacles-high", "2"],
        ["train", "--out", run, "--epsilon-start", "2"],
        ["train", "--out", "/proc/x/run", "--preset", "smoke"],
        ["export", "--help"],
        ["export", run, "-o", str(tmp_path / "m.onnx"), "--samples", "0"],
        ["export", str(tmp_path), "-o", "/proc/x/m.onnx"],
        ["eval", "--help"],
        ["eval", "straight", "--cases", "0"],
        ["eval", "straight", "--json", "/proc/x/e.json"],
        ["mavlink", "--help"],
        ["mavlink", "--goal", "x"],
        ["mavlink", "--goal", "0,4", "--altitude", "-1"],
        ["mavlink", "--goal", "0,4", "--connection", "udpin:10.0.0.1:14540"],
        ["mock-autopilot", "--help"],
        ["mock-autopilot", "--obstacles", "99"],
        ["mock-autopilot", "--drop-heartbeats", "x"],
    ]
    proc = subprocess.run(
        [sys.executable, "-c", _PROBE, json.dumps(calls)],
        capture_output=True,
        text=True,
        cwd=REPO,
        env={"PYTHONPATH": str(REPO), "PATH": "/usr/bin:/bin"},
        timeout=120,
    )
    assert "Traceback" not in proc.stderr
    results = json.loads(proc.stdout.strip().splitlines()[-1])
    for argv, rc, heavy, _seconds in results:
        assert rc == (0 if "--help" in argv else 2), argv
        assert heavy == [], argv
    errors = [line for line in proc.stderr.splitlines() if ": error: " in line]
    assert len(errors) == sum("--help" not in argv for argv in calls)  # one line per bad call
