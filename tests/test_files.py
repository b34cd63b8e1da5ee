"""cdplan.files: the one atomic writer (mode, crash safety, bytes / text / JSON) and sha256_file."""

from __future__ import annotations

import hashlib
import os
import re
import stat
import subprocess
import sys
from pathlib import Path

import pytest

from cdplan.files import atomic_write, atomic_write_json, atomic_writer, sha256_file

ROOT = Path(__file__).resolve().parents[1]


def _mode(path: Path) -> int:
    return stat.S_IMODE(path.stat().st_mode)


def _leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.endswith(".tmp"))


@pytest.mark.parametrize("umask", [0o022, 0o077, 0o002])
def test_mode_is_what_a_plain_open_gives(tmp_path, umask):
    old = os.umask(umask)
    try:
        atomic_write(tmp_path / "a.json", "{}")
        with open(tmp_path / "plain", "w") as f:
            f.write("{}")
    finally:
        os.umask(old)
    assert _mode(tmp_path / "a.json") == 0o666 & ~umask == _mode(tmp_path / "plain")


def test_bytes_text_and_json_round_trip(tmp_path):
    assert atomic_write(tmp_path / "b.bin", b"\x00\xff") == tmp_path / "b.bin"
    assert (tmp_path / "b.bin").read_bytes() == b"\x00\xff"
    atomic_write(tmp_path / "t.txt", "a\r\nb\u00e9\n")
    assert (tmp_path / "t.txt").read_bytes() == "a\r\nb\u00e9\n".encode()  # newlines as given
    atomic_write_json(tmp_path / "sub" / "dir" / "j.json", {"b": 1, "a": [1.5, None]})
    text = (tmp_path / "sub" / "dir" / "j.json").read_text()
    assert text == '{\n  "b": 1,\n  "a": [\n    1.5,\n    null\n  ]\n}\n'
    atomic_write_json(tmp_path / "c.json", {"b": 1, "a": 2}, indent=None, sort_keys=True)
    assert (tmp_path / "c.json").read_text() == '{"a":2,"b":1}\n'
    assert _leftovers(tmp_path) == []


def test_overwrites_an_existing_file(tmp_path):
    path = tmp_path / "x.txt"
    path.write_text("old")
    atomic_write(path, "new")
    assert path.read_text() == "new"
    assert _leftovers(tmp_path) == []


def test_streaming_writer(tmp_path):
    with atomic_writer(tmp_path / "s.bin") as f:
        f.write(b"ab")
        f.write(b"cd")
    assert (tmp_path / "s.bin").read_bytes() == b"abcd"


def test_error_while_writing_keeps_the_old_file_and_no_temp_file(tmp_path):
    path = tmp_path / "x.txt"
    path.write_text("old")
    with pytest.raises(RuntimeError, match=re.escape("disk on fire")):
        with atomic_writer(path) as f:
            f.write(b"half of the new")
            raise RuntimeError("disk on fire")
    assert path.read_text() == "old"
    assert _leftovers(tmp_path) == []


def test_refused_json_keeps_the_old_file(tmp_path):
    path = tmp_path / "r.json"
    path.write_text("{}\n")
    with pytest.raises(ValueError, match=re.escape("Out of range float values")):
        atomic_write_json(path, {"x": float("nan")})
    assert path.read_text() == "{}\n"
    assert _leftovers(tmp_path) == []


def test_failed_rename_removes_the_temp_file(tmp_path):
    target = tmp_path / "d"
    target.mkdir()
    (target / "inside").write_text("keep")  # os.replace cannot put a file over a non-empty dir
    with pytest.raises(OSError):
        atomic_write(target, b"x")
    assert (target / "inside").read_text() == "keep"
    assert _leftovers(tmp_path) == []


def test_killed_process_leaves_the_old_file_intact(tmp_path):
    path = tmp_path / "x.txt"
    path.write_text("old")
    code = (
        "import os, sys\n"
        "from cdplan.files import atomic_writer\n"
        "with atomic_writer(sys.argv[1]) as f:\n"
        "    f.write(b'half')\n"
        "    f.flush()\n"
        "    os._exit(3)\n"
    )
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    rc = subprocess.run([sys.executable, "-c", code, str(path)], env=env, check=False).returncode
    assert rc == 3
    assert path.read_text() == "old"  # a hard kill may leave its .tmp; never a torn target


def test_rejects_other_data_types(tmp_path):
    with pytest.raises(ValueError, match=re.escape("data: expected bytes or str, got dict")):
        atomic_write(tmp_path / "x", {"a": 1})  # type: ignore[arg-type]
    assert list(tmp_path.iterdir()) == []


def test_sha256_file(tmp_path):
    data = os.urandom(3 << 20)  # several read chunks
    atomic_write(tmp_path / "m.onnx", data)
    assert sha256_file(tmp_path / "m.onnx") == hashlib.sha256(data).hexdigest()


def test_one_atomic_writer_in_the_repo():
    """Every file write with a rename goes through cdplan.files (no second definition)."""
    hits = []
    for folder in ("cdplan", "exporters", "tools", "examples"):
        for path in sorted((ROOT / folder).rglob("*.py")):
            text = path.read_text(encoding="utf-8")
            if re.search(r"os\.replace\(|os\.rename\(|mkstemp\(|def sha256_file", text):
                hits.append(str(path.relative_to(ROOT)))
    assert hits == ["cdplan/files.py"]


def test_write_report_writes_only_the_files_asked_for(tmp_path):
    from cdplan.files import write_report

    md, js = tmp_path / "r.md", tmp_path / "r.json"
    write_report(markdown=md, text="| a |", json_path=None, doc={"b": 1, "a": 2})
    assert md.read_text() == "| a |\n" and not js.exists()
    write_report(markdown=None, text="", json_path=js, doc={"b": 1, "a": 2})
    assert js.read_text() == '{\n  "a": 2,\n  "b": 1\n}\n'
