"""Recordings: the .viser file viser's client plays, its episode log, and the playback server."""

from __future__ import annotations

import re
import urllib.request

import msgspec
import pytest
import zstandard

from cdplan.viz import CaseSpec, live_model
from cdplan.viz._recording import (
    PLAYBACK_PATH,
    episode_log_path,
    load_episode,
    record_viser,
    serve_recording,
)


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    model = live_model(CaseSpec(obstacles=5, seed=6), ["orca", "straight"])
    model.run_to_end()
    path = tmp_path_factory.mktemp("rec") / "episode.viser"
    return model.episode, record_viser(model.episode, path)


def _decode(data: bytes) -> dict:
    """Decode the .viser layout: 8-byte size, zstd(8-byte msgpack length + msgpack + buffers)."""
    size = int.from_bytes(data[:8], "little")
    inner = zstandard.ZstdDecompressor().decompress(data[8:], max_output_size=size)
    n = int.from_bytes(inner[:8], "little")
    return msgspec.msgpack.decode(inner[8 : 8 + n])


def test_recording_holds_the_whole_episode_on_a_timeline(recorded):
    episode, (rec, log) = recorded
    payload = _decode(rec.read_bytes())
    assert payload["durationSeconds"] == pytest.approx(episode.n_ticks * episode.dt)
    times = [t for t, _ in payload["messages"]]
    assert times == sorted(times) and times[-1] == pytest.approx((episode.n_ticks - 1) * 0.25)
    names = {m.get("name") for _, m in payload["messages"]}
    assert {"/cdplan/obstacles", "/cdplan/robot0", "/cdplan/robot1", "/cdplan/trails"} <= names
    assert log == episode_log_path(rec) and log.name == "episode.episode.json"


def test_load_episode_reads_the_log_beside_the_recording(recorded, tmp_path):
    episode, (rec, log) = recorded
    back = load_episode(rec)
    assert back.n_ticks == episode.n_ticks
    assert [t.name for t in back.tracks] == ["orca", "straight"]
    assert load_episode(log).n_ticks == episode.n_ticks
    lone = tmp_path / "lone.viser"
    lone.write_bytes(rec.read_bytes())
    message = (
        f"--load: {str(lone)!r} has no episode log beside it "
        f"(expected {str(tmp_path / 'lone.episode.json')!r}, written by `cdplan view --record`)"
    )
    with pytest.raises(ValueError, match=re.escape(message)):
        load_episode(lone)
    with pytest.raises(
        ValueError, match=re.escape("expected a .viser recording or a .json episode")
    ):
        load_episode(tmp_path / "x.txt")


def test_playback_server_serves_the_client_and_the_recording(recorded):
    _, (rec, _) = recorded
    httpd, url = serve_recording(rec, port=0)
    try:
        assert url.endswith(f"/?playbackPath={PLAYBACK_PATH}") and "127.0.0.1" in url
        with urllib.request.urlopen(url, timeout=5) as r:
            assert b'<div id="root">' in r.read()
        base = url.split("/?")[0]
        with urllib.request.urlopen(base + PLAYBACK_PATH, timeout=5) as r:
            assert r.read() == rec.read_bytes()
    finally:
        httpd.shutdown()
        httpd.server_close()
    missing = rec.with_name("missing.viser")
    with pytest.raises(
        ValueError, match=re.escape(f"--play: recording {str(missing)!r} does not exist")
    ):
        serve_recording(missing)
