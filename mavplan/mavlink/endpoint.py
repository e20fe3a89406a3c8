"""Connection strings: parsed and checked before anything is opened.

pymavlink's strings (as MAVProxy's ``--master`` takes them): ``udpin:HOST:PORT``,
``udpout:HOST:PORT``, ``tcp:HOST:PORT``, ``tcpin:HOST:PORT`` (``udp:`` is read as ``udpin:``),
``serial:DEVICE[:BAUD]``, or a plain device path (``/dev/ttyACM0``, ``/dev/ttyUSB0,115200``,
``COM3``). Every problem is an :class:`~mavplan.errors.InputError` naming the option (exit code 2):

* the port must be a number in 0..65535;
* the host: an IPv4 address must be a valid one (``256.0.0.1`` is not); a host name must be one
  (letters, digits, ``-``, dots) and must resolve (``socket.getaddrinfo``, IPv4 as pymavlink
  uses, given at most :data:`RESOLVE_TIMEOUT_S`); names under ``.invalid`` never resolve (RFC
  6761 reserves them for that) and are refused without asking a resolver;
* a serial device that exists must be a character device (``/etc/passwd`` is not); a missing
  one is left to the opening, which fails at run time (exit 1) naming the port, as a radio may
  be plugged in later.
"""

from __future__ import annotations

import ipaddress
import os
import re
import socket
import stat
import threading
from dataclasses import dataclass

from ..errors import InputError

#: The longest wait (s) for a host name to resolve.
RESOLVE_TIMEOUT_S = 5.0
#: The highest baud rate taken (the fastest USB serial adapters run at 12 Mbaud).
MAX_BAUD = 12_000_000

_LABEL = re.compile(r"^[A-Za-z0-9]([A-Za-z0-9-]{0,61}[A-Za-z0-9])?$")
_NET_KINDS = ("udpin", "udpout", "udp", "tcp", "tcpin")


@dataclass(frozen=True)
class Endpoint:
    """A parsed connection string: ``kind`` is udpin, udpout, tcp, tcpin or serial."""

    kind: str
    host: str = ""
    port: int = 0
    device: str = ""
    baud: int = 57600

    def device_string(self) -> str:
        """The string pymavlink's ``mavlink_connection`` takes."""
        if self.kind == "serial":
            return self.device
        return f"{self.kind}:{self.host}:{self.port}"


def parse_connection(text: str, field_name: str = "connect", baud: int = 57600, resolve: bool = True) -> Endpoint:
    """Parse and check a connection string (see the module doc); InputError naming
    ``field_name`` when it is malformed, names a host that does not resolve (``resolve``) or a
    file that is not a serial device."""
    if not isinstance(text, str) or not text.strip():
        raise InputError(field_name, text, "empty connection string")
    text = text.strip()
    kind, sep, rest = text.partition(":")
    if sep and kind in _NET_KINDS:
        host, sep2, port_s = rest.rpartition(":")
        if not sep2 or not host:
            raise InputError(field_name, text, f"expected {kind}:HOST:PORT")
        try:
            port = int(port_s)
        except ValueError:
            raise InputError(field_name, text, "the port is not a number") from None
        if not 0 <= port <= 65535:
            raise InputError(field_name, text, "the port must be in 0..65535")
        check_host(host, text, field_name, resolve=resolve)
        if kind == "udp":  # pymavlink's legacy form: listen
            kind = "udpin"
        return Endpoint(kind, host, port)
    if sep and kind == "serial":
        dev, _, b = rest.rpartition(":")
        if not (dev and b.isdigit()):
            dev, b = rest, ""
        return _serial(dev, b, baud, text, field_name)
    if text.startswith("/dev/") or text.upper().startswith("COM") or os.path.exists(text):
        dev, _, b = text.partition(",")
        if os.path.exists(text):  # a path with a comma in its name
            dev, b = text, ""
        return _serial(dev, b, baud, text, field_name)
    raise InputError(
        field_name,
        text,
        "unknown connection string; use udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT, "
        "tcpin:HOST:PORT or serial:DEVICE[:BAUD]",
    )


def _serial(device: str, baud_text: str, default_baud: int, text: str, field_name: str) -> Endpoint:
    if not device:
        raise InputError(field_name, text, "expected serial:DEVICE[:BAUD]")
    baud = int(baud_text) if baud_text.isdigit() else default_baud
    if not 1 <= baud <= MAX_BAUD:
        raise InputError(field_name, text, f"the baud rate must be in 1..{MAX_BAUD}")
    check_serial_device(device, text, field_name)
    return Endpoint("serial", device=device, baud=baud)


def check_serial_device(device: str, text: str, field_name: str) -> None:
    """A device that exists must be a character device (a tty); a missing one passes (the
    opening fails at run time, naming it)."""
    try:
        st = os.stat(device)
    except FileNotFoundError:
        return
    except OSError as e:
        raise InputError(field_name, text, f"cannot use {device}: {e.strerror or e}") from None
    if not stat.S_ISCHR(st.st_mode):
        what = "a folder" if stat.S_ISDIR(st.st_mode) else "a file"
        raise InputError(field_name, text, f"{device} is not a serial device ({what}, not a character device)")


def check_host(host: str, text: str, field_name: str, resolve: bool = True) -> None:
    """An IPv4 address must be valid; a host name well formed, not under ``.invalid``, and
    resolvable within :data:`RESOLVE_TIMEOUT_S` (when ``resolve``)."""
    if re.fullmatch(r"[0-9.]+", host):
        try:
            ipaddress.IPv4Address(host)
        except ValueError:
            raise InputError(field_name, text, f"{host} is not a valid IPv4 address") from None
        return
    name = host[:-1] if host.endswith(".") else host
    labels = name.split(".")
    if len(name) > 253 or not all(_LABEL.match(lab) for lab in labels):
        raise InputError(field_name, text, f"{host!r} is not a valid host name or IPv4 address")
    if labels[-1].lower() == "invalid":
        raise InputError(field_name, text, f"the host name {host} does not resolve (.invalid names never do, RFC 6761)")
    if resolve and resolve_ipv4(name) is None:
        raise InputError(field_name, text, f"the host name {host} does not resolve (to an IPv4 address)")


def resolve_ipv4(name: str, timeout_s: float = RESOLVE_TIMEOUT_S) -> str | None:
    """An IPv4 address of ``name``, or None when it does not resolve within ``timeout_s``
    (the lookup runs in a daemon thread, so a slow resolver cannot hold the command)."""
    found: list[str] = []

    def lookup():
        try:
            found.extend(a[4][0] for a in socket.getaddrinfo(name, None, socket.AF_INET))
        except (OSError, UnicodeError):
            pass

    t = threading.Thread(target=lookup, name="mavplan-resolve", daemon=True)
    t.start()
    t.join(timeout_s)
    return found[0] if found else None
