"""Connection strings, the localhost-only rule, signing keys and opening a pymavlink link.

Connection strings are pymavlink's: ``udpin:HOST:PORT`` (listen; PX4 SITL's offboard link sends
to 14540, MAVProxy / ArduPilot SITL outputs to 14550), ``udpout:HOST:PORT`` (send first),
``tcp:HOST:PORT`` (connect), ``tcpin:HOST:PORT`` (listen) and serial devices
``/dev/ttyACM0[,BAUD]`` / ``COM3[,BAUD]``. Network links must name a loopback host unless the
caller opts in to other hosts (``allow_remote``), so nothing listens on a LAN by accident.
"""

from __future__ import annotations

import hashlib
import ipaddress
import os
import socket
from dataclasses import dataclass
from typing import Any

from ._pymavlink import load_mavutil

DEFAULT_CONNECTIONS = {"px4": "udpin:127.0.0.1:14540", "ardupilot": "udpin:127.0.0.1:14550"}
NETWORK_SCHEMES = ("udpin", "udpout", "udp", "tcp", "tcpin", "udpbcast")


@dataclass(frozen=True, slots=True)
class Endpoint:
    """A parsed connection string; ``host``/``port`` are None for serial devices."""

    text: str
    scheme: str  # one of NETWORK_SCHEMES, or "serial"
    host: str | None = None
    port: int | None = None
    baud: int | None = None


def parse_connection(text: str, *, allow_remote: bool = False) -> Endpoint:
    """Validate a pymavlink connection string; ``ValueError`` naming what is wrong.

    A network host must be loopback (``127.0.0.0/8``, ``::1``, ``localhost``) unless
    ``allow_remote`` is true.
    """
    if not isinstance(text, str) or not text.strip():
        raise ValueError(f"connection: expected a connection string, got {text!r}")
    text = text.strip()
    scheme, sep, rest = text.partition(":")
    if sep and scheme in NETWORK_SCHEMES:
        host, sep2, port_s = rest.rpartition(":")
        if not sep2 or not host:
            raise ValueError(f"connection: expected {scheme}:HOST:PORT, got {text!r}")
        try:
            port = int(port_s)
        except ValueError:
            raise ValueError(
                f"connection: port must be an integer, got {port_s!r} in {text!r}"
            ) from None
        if not 0 <= port <= 65535:
            raise ValueError(f"connection: port must be in 0..65535, got {port} in {text!r}")
        if not allow_remote and not _is_loopback(host):
            raise ValueError(
                f"connection: host {host!r} is not loopback; pass --allow-remote "
                f"(allow_remote=True) to bind or connect to other hosts, got {text!r}"
            )
        return Endpoint(text=text, scheme=scheme, host=host, port=port)
    if text.startswith("/dev/") or text.upper().startswith("COM"):
        dev, _, baud_s = text.partition(",")
        baud = None
        if baud_s:
            try:
                baud = int(baud_s)
            except ValueError:
                raise ValueError(f"connection: baud must be an integer, got {baud_s!r}") from None
        return Endpoint(text=dev, scheme="serial", baud=baud)
    raise ValueError(
        "connection: expected udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT, tcpin:HOST:PORT "
        f"or a serial device (/dev/ttyACM0,57600), got {text!r}"
    )


def _is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def open_link(endpoint: Endpoint, *, source_system: int, source_component: int) -> Any:
    """Open a pymavlink ``mavfile`` for the endpoint (non-blocking reads).

    A serial device that cannot be opened (missing, busy, no permission), or serial support
    missing (pyserial, part of the ``mavlink`` extra), is a ``ValueError`` naming the device.
    """
    mavutil = load_mavutil()
    kwargs: dict[str, Any] = {
        "source_system": source_system,
        "source_component": source_component,
        "autoreconnect": True,
    }
    if endpoint.scheme != "serial":
        return mavutil.mavlink_connection(endpoint.text, **kwargs)
    try:
        import serial  # noqa: F401  (pymavlink imports it only inside the connection)
    except ImportError:
        raise ValueError(
            f"connection: the serial device {endpoint.text!r} needs pyserial, which is not "
            "installed: pip install 'cdplan[mavlink]' (or pip install pyserial)"
        ) from None
    if endpoint.baud:
        kwargs["baud"] = endpoint.baud
    try:
        return mavutil.mavlink_connection(endpoint.text, **kwargs)
    except OSError as exc:  # serial.SerialException is an OSError
        raise ValueError(
            f"connection: cannot open the serial device {endpoint.text!r}: {exc} (is it plugged "
            "in, the right name (/dev/ttyACM0, /dev/ttyUSB0, COM3) and readable by this user?)"
        ) from None


def bound_port(link: Any) -> int | None:
    """The local port a UDP/TCP link's socket is bound to (for ``udpin:127.0.0.1:0``)."""
    sock = getattr(link, "port", None)
    if isinstance(sock, socket.socket):
        try:
            return int(sock.getsockname()[1])
        except OSError:
            return None
    return None


def free_udp_port(host: str = "127.0.0.1") -> int:
    """A UDP port that was free on ``host`` a moment ago (tests and ``--mock`` wiring)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])


def load_signing_key(value: str) -> bytes:
    """A MAVLink 2 signing key (32 bytes) from a 64-digit hex string or a file holding one.

    A file may hold the hex string (whitespace ignored) or exactly 32 raw bytes. Any other
    passphrase is refused rather than silently hashed, so both ends provably share one key; use
    :func:`key_from_passphrase` for MAVProxy-style passphrases.
    """
    if not isinstance(value, str) or not value:
        raise ValueError(f"signing key: expected a 64-digit hex string or a file, got {value!r}")
    if os.path.isfile(value):
        with open(value, "rb") as f:
            raw = f.read()
        if len(raw) == 32:
            try:
                text = raw.decode("ascii").strip()
            except UnicodeDecodeError:
                return raw
            if len(text) == 32 and not _is_hex(text):
                return raw
        try:
            text = raw.decode("ascii").strip()
        except UnicodeDecodeError:
            raise ValueError(
                f"signing key file {value!r}: expected 64 hex digits or 32 raw bytes, "
                f"got {len(raw)} bytes of binary"
            ) from None
        return _hex_key(text, source=f"signing key file {value!r}")
    return _hex_key(value.strip(), source="signing key")


def key_from_passphrase(passphrase: str) -> bytes:
    """MAVProxy's ``signing setup PASSPHRASE`` key: SHA-256 of the passphrase (32 bytes)."""
    return hashlib.sha256(passphrase.encode("utf-8")).digest()


def _is_hex(text: str) -> bool:
    try:
        bytes.fromhex(text)
    except ValueError:
        return False
    return True


def _hex_key(text: str, *, source: str) -> bytes:
    if len(text) != 64 or not _is_hex(text):
        raise ValueError(
            f"{source}: expected 64 hex digits (32 bytes), got {len(text)} characters"
            + ("" if _is_hex(text) else " that are not all hex")
        )
    return bytes.fromhex(text)


def setup_signing(link_or_mav: Any, key: bytes, *, link_id: int = 0) -> None:
    """Sign everything sent and accept only correctly signed messages on this link/encoder.

    Works on a ``mavfile`` (uses its ``mav``) or a bare ``MAVLink`` encoder. Unsigned messages
    are rejected (no ``allow_unsigned_callback``), as a signed autopilot does.
    """
    mav = getattr(link_or_mav, "mav", link_or_mav)
    if len(key) != 32:
        raise ValueError(f"signing key: expected 32 bytes, got {len(key)}")
    import time

    mav.signing.secret_key = key
    mav.signing.sign_outgoing = True
    mav.signing.allow_unsigned_callback = None
    mav.signing.link_id = int(link_id)
    # 10 us units since 2015-01-01, as the MAVLink spec (and mavfile.setup_signing) define it.
    mav.signing.timestamp = int((max(time.time(), 1420070400) - 1420070400) * 100_000)
