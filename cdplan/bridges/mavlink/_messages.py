"""The fields of the received MAVLink messages the bridge reads, as typing protocols.

pymavlink's message classes are generated at import time and carry no type information, so the
bridge types what it reads structurally: any object with these attributes (a pymavlink message,
a test double) fits. Units are MAVLink's wire units, as named per field.
"""

from __future__ import annotations

from typing import Protocol


class LocalPositionNed(Protocol):
    """``LOCAL_POSITION_NED``: position (m) and velocity (m/s) in the vehicle's local NED."""

    x: float
    y: float
    z: float
    vx: float
    vy: float
    vz: float


class GlobalPositionInt(Protocol):
    """``GLOBAL_POSITION_INT``: lat / lon (degE7), altitudes (mm), velocity NED (cm/s)."""

    lat: int
    lon: int
    alt: int  # AMSL
    relative_alt: int  # above home
    vx: int
    vy: int
    vz: int


class AdsbVehicle(Protocol):
    """``ADSB_VEHICLE``: lat / lon (degE7), altitude AMSL (mm), heading (cdeg), speeds (cm/s)."""

    ICAO_address: int
    lat: int
    lon: int
    altitude: int
    heading: int
    hor_velocity: int
    ver_velocity: int  # positive up
