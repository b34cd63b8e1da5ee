import re
import sys

import pytest

from cdplan.bridges.mavlink._connection import (
    key_from_passphrase,
    load_signing_key,
    open_link,
    parse_connection,
)

KEY_HEX = "00112233445566778899aabbccddeeff" * 2


@pytest.mark.parametrize(
    "text,scheme,host,port",
    [
        ("udpin:127.0.0.1:14540", "udpin", "127.0.0.1", 14540),
        ("udpout:localhost:14550", "udpout", "localhost", 14550),
        ("tcp:127.0.0.1:5760", "tcp", "127.0.0.1", 5760),
        ("tcpin:[::1]:5760".replace("[::1]", "::1"), "tcpin", "::1", 5760),
    ],
)
def test_network_strings(text, scheme, host, port):
    ep = parse_connection(text)
    assert (ep.scheme, ep.host, ep.port) == (scheme, host, port)


def test_serial_with_baud():
    ep = parse_connection("/dev/ttyACM0,921600")
    assert (ep.scheme, ep.text, ep.baud) == ("serial", "/dev/ttyACM0", 921600)


def test_non_loopback_needs_opt_in():
    message = (
        "connection: host '0.0.0.0' is not loopback; pass --allow-remote (allow_remote=True) to "
        "bind or connect to other hosts, got 'udpin:0.0.0.0:14540'"
    )
    with pytest.raises(ValueError, match=re.escape(message)):
        parse_connection("udpin:0.0.0.0:14540")
    assert parse_connection("udpin:0.0.0.0:14540", allow_remote=True).host == "0.0.0.0"


@pytest.mark.parametrize(
    "text,match",
    [
        ("", "expected a connection string"),
        ("udpin:14540", "expected udpin:HOST:PORT"),
        ("udpin:127.0.0.1:x", "port must be an integer"),
        ("udpin:127.0.0.1:70000", "port must be in 0..65535"),
        ("bogus", "expected udpin:HOST:PORT, udpout"),
        ("/dev/ttyUSB0,fast", "baud must be an integer"),
    ],
)
def test_bad_strings(text, match):
    with pytest.raises(ValueError, match=re.escape(match)):
        parse_connection(text)


def test_key_from_hex_and_files(tmp_path):
    assert load_signing_key(KEY_HEX) == bytes.fromhex(KEY_HEX)
    f = tmp_path / "key.hex"
    f.write_text(KEY_HEX + "\n")
    assert load_signing_key(str(f)) == bytes.fromhex(KEY_HEX)
    raw = tmp_path / "key.bin"
    raw.write_bytes(bytes(range(200, 232)))
    assert load_signing_key(str(raw)) == bytes(range(200, 232))
    assert len(key_from_passphrase("secret")) == 32


def test_bad_keys(tmp_path):
    with pytest.raises(
        ValueError, match=re.escape("signing key: expected 64 hex digits (32 bytes), got 6")
    ):
        load_signing_key("abcdef")
    with pytest.raises(ValueError, match=re.escape("not all hex")):
        load_signing_key("z" * 64)
    f = tmp_path / "short.hex"
    f.write_text("abcd")
    with pytest.raises(ValueError, match=re.escape("signing key file")):
        load_signing_key(str(f))


@pytest.mark.parametrize(
    "text,device,baud",
    [
        ("/dev/ttyACM0", "/dev/ttyACM0", None),
        ("/dev/ttyUSB0,57600", "/dev/ttyUSB0", 57600),
        ("COM3", "COM3", None),
        ("COM3,115200", "COM3", 115200),
    ],
)
def test_documented_serial_strings(text, device, baud):
    ep = parse_connection(text)
    assert (ep.scheme, ep.text, ep.baud) == ("serial", device, baud)


MISSING = "/dev/ttyCDPLAN_NO_SUCH_DEVICE"


def test_serial_device_that_does_not_exist_is_a_clear_error():
    pytest.importorskip("serial", reason="pyserial (the [mavlink] extra) not installed here")
    with pytest.raises(
        ValueError, match=re.escape(f"connection: cannot open the serial device '{MISSING}': ")
    ):
        open_link(parse_connection(MISSING + ",57600"), source_system=255, source_component=191)


def test_serial_without_pyserial_is_a_clear_error(monkeypatch):
    monkeypatch.setitem(sys.modules, "serial", None)  # as if pyserial were not installed
    with pytest.raises(
        ValueError,
        match=re.escape(
            f"connection: the serial device '{MISSING}' needs pyserial, which is not installed: "
            "pip install 'cdplan[mavlink]' (or pip install pyserial)"
        ),
    ):
        open_link(parse_connection(MISSING), source_system=255, source_component=191)


def test_cli_serial_error_is_one_line_and_exit_2(capsys):
    from cdplan.cli import main

    code = main(["mavlink", "--connection", MISSING, "--goal", "0,4", "--planner", "straight"])
    err = capsys.readouterr().err
    assert code == 2 and "Traceback" not in err
    assert err.startswith("cdplan mavlink: error: connection: ") and MISSING in err
