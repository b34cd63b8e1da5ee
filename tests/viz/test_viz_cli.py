"""``cdplan view``: options, recording mode, serving on 127.0.0.1, clear errors."""

from __future__ import annotations

import threading
import time
import urllib.request

import pytest

from cdplan.cli import build_parser, main
from cdplan.viz._recording import free_port


def test_serves_on_localhost_by_default():
    args = build_parser().parse_args(["view"])
    assert args.host == "127.0.0.1" and args.port == 8080
    assert args.planner is None and args.compare is None


def test_help_explains_every_option(capsys):
    with pytest.raises(SystemExit):
        main(["view", "--help"])
    out = capsys.readouterr().out
    for opt in (
        "--host",
        "--port",
        "--scenario",
        "--obstacles",
        "--seed",
        "--case",
        "--planner",
        "--compare",
        "--attack-p",
        "--attack-delta",
        "--speed",
        "--paused",
        "--record",
        "--load",
        "--play",
        "--duration",
    ):
        assert opt in out


def test_record_then_load_and_serve(tmp_path, capsys):
    rec = tmp_path / "ep.viser"
    code = main(
        [
            "view",
            "--record",
            str(rec),
            "--planner",
            "orca",
            "--compare",
            "straight",
            "--obstacles",
            "3",
            "--seed",
            "1",
        ]
    )
    assert code == 0
    out = capsys.readouterr().out
    assert "orca: " in out and "straight: " in out and f"wrote {rec}" in out
    assert rec.is_file() and (tmp_path / "ep.episode.json").is_file()

    port = free_port()
    result: dict[str, int] = {}
    t = threading.Thread(
        target=lambda: result.update(
            code=main(
                ["view", "--load", str(rec), "--port", str(port), "--duration", "1.5", "--paused"]
            )
        )
    )
    t.start()
    try:
        page = b""
        for _ in range(50):
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=2) as r:
                    page = r.read()
                break
            except OSError:
                time.sleep(0.1)
        assert b'<div id="root">' in page
    finally:
        t.join(timeout=10)
    assert result == {"code": 0}
    assert f"open http://127.0.0.1:{port}" in capsys.readouterr().out


def test_bad_input_exits_2_with_a_message(tmp_path, capsys):
    assert main(["view", "--load", str(tmp_path / "x.txt")]) == 2
    assert "expected a .viser recording or a .json episode log" in capsys.readouterr().err
    assert main(["view", "--record", str(tmp_path / "r.viser"), "--planner", "sarl"]) == 2
    assert "planner: expected a bundled planner" in capsys.readouterr().err
    assert main(["view", "--port", "0"]) == 2
    assert "--port: expected 1..65535, got 0" in capsys.readouterr().err
    assert main(["view", "--speed", "20"]) == 2
    assert "--speed: expected 0.25..8.0, got 20.0" in capsys.readouterr().err
    assert main(["view", "--obstacles", "30"]) == 2  # fails before anything is served
    assert "cannot place 30 obstacles in circle-crossing" in capsys.readouterr().err
