"""Lazy pymavlink import with MAVLink 2 forced on (the one place that touches ``MAVLINK20``).

pymavlink picks its wire version from the ``MAVLINK20`` environment variable *at import time*;
messages with ids above 255 and signing need version 2, so it must be set before the first import.
Doing it here (not at ``import cdplan``) keeps the package free of import-time side effects.
"""

from __future__ import annotations

import os
from types import ModuleType


def load_mavutil() -> ModuleType:
    """``pymavlink.mavutil`` with MAVLink 2 enabled; a clear error if pymavlink is missing."""
    os.environ["MAVLINK20"] = "1"
    try:
        from pymavlink import mavutil
    except ImportError as exc:  # pragma: no cover - depends on the install
        raise ImportError(
            "the MAVLink bridge needs pymavlink: pip install 'cdplan[mavlink]'"
        ) from exc
    if getattr(mavutil.mavlink, "WIRE_PROTOCOL_VERSION", "2.0") != "2.0":
        raise RuntimeError(
            "pymavlink was imported before MAVLINK20=1 was set, so it speaks MAVLink 1; "
            "import cdplan.bridges.mavlink before pymavlink or export MAVLINK20=1"
        )
    return mavutil


def load_mavlink() -> ModuleType:
    """The MAVLink 2 dialect module (message classes, enums, ``MAVLink`` encoder)."""
    return load_mavutil().mavlink
