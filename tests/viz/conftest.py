"""Fixtures for the viewer tests: an in-process viser server on a free local port."""

from __future__ import annotations

import contextlib
import io

import pytest

viser = pytest.importorskip("viser")

from cdplan.viz._recording import free_port  # noqa: E402


@pytest.fixture
def server():
    """A viser server on 127.0.0.1 and a free port, stopped after the test."""
    with contextlib.redirect_stdout(io.StringIO()):  # viser prints a banner whatever verbose says
        srv = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    yield srv
    with contextlib.redirect_stdout(io.StringIO()):
        srv.stop()
