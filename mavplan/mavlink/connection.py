"""Open a MAVLink 2 connection with pymavlink and find the autopilot on it.

Connection strings are pymavlink's (as MAVProxy's ``--master`` takes them):

- ``udpin:HOST:PORT``  listen for UDP on HOST:PORT (PX4 SITL: ``udpin:127.0.0.1:14540``);
- ``udpout:HOST:PORT`` send UDP to HOST:PORT and take the answers (``mavplan sitl``'s default
  ``--listen udpin:127.0.0.1:14550`` is reached with ``udpout:127.0.0.1:14550``);
- ``tcp:HOST:PORT``    connect to a TCP server (ArduPilot SITL: ``tcp:127.0.0.1:5760``);
- ``tcpin:HOST:PORT``  accept one TCP client;
- ``serial:DEVICE[:BAUD]`` or a plain device path (``/dev/ttyACM0``, ``COM3``) for a serial port
  (pyserial, 57600 baud unless given).

Strings are parsed and checked by :mod:`mavplan.mavlink.endpoint` (re-exported here:
:class:`Endpoint`, :func:`parse_connection`) before anything is opened.

MAVLink 2 is forced: ``MAVLINK20`` is set before pymavlink's ``mavutil`` is imported (and the
dialect reloaded if ``mavutil`` was imported earlier without it), so every message goes out as
MAVLink 2 and the mission messages carry their ``mission_type`` extension.

:func:`open_link` waits for the HEARTBEAT of an autopilot (component 1, MAV_COMP_ID_AUTOPILOT1,
not a GCS), takes the target system and component from it, and reads the flavour from its
``autopilot`` field (:class:`mavplan.mission.flavour.Flavour`: MAV_AUTOPILOT_ARDUPILOTMEGA ->
ARDUPILOT, MAV_AUTOPILOT_PX4 -> PX4, anything else -> GENERIC). While it waits, and every
second afterwards whenever the link is read, it sends a GCS HEARTBEAT, which also tells a
``udpin`` vehicle where to answer.

A :class:`Link` is used from one thread at a time (pymavlink's encoder is not thread-safe).
Messages the caller does not ask for still pass through pymavlink's ``message_hooks`` and its
``messages`` table, so telemetry can be followed during a transfer. No message ends a read: an
exception raised in pymavlink's parser or a message hook is counted in ``Link.errors``
(:mod:`.handler_errors`), logged once per kind, and reading goes on.
"""

from __future__ import annotations

import contextlib
import os
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

from ..errors import InputError, MavplanError
from ..mission.flavour import Flavour
from .endpoint import Endpoint, parse_connection
from .handler_errors import HandlerErrors, recv_guarded
from .signing import setup_signing

os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil

if mavutil.mavlink.WIRE_PROTOCOL_VERSION != "2.0":  # pragma: no cover - mavutil imported earlier
    mavutil.set_dialect(mavutil.current_dialect)

mavlink = mavutil.mavlink


#: Ground-station identity: system 255, component MAV_COMP_ID_MISSIONPLANNER (190), as QGC/MAVProxy.
GCS_SYSTEM_ID = 255
GCS_COMPONENT_ID = mavlink.MAV_COMP_ID_MISSIONPLANNER
HEARTBEAT_PERIOD_S = 1.0


class LinkError(MavplanError):
    """The link could not be opened, or no autopilot answered on it (exit code 1)."""


def open_mavfile(
    endpoint: Endpoint | str,
    *,
    source_system: int = GCS_SYSTEM_ID,
    source_component: int = GCS_COMPONENT_ID,
    dialect=None,
    field_name: str = "connect",
) -> mavutil.mavfile:
    """A pymavlink connection for ``endpoint``, MAVLink 2. ``dialect`` is an optional generated
    dialect module (pymavlink mavgen output) to encode and decode with instead of ardupilotmega.
    A port that cannot be opened is a LinkError naming it (exit 1); a device that is no serial
    port (not a terminal) an InputError naming ``field_name``."""
    ep = parse_connection(endpoint, field_name) if isinstance(endpoint, str) else endpoint
    if ep.kind == "udpin" and ep.port:
        _check_udp_free(ep)
    try:
        if ep.kind == "serial":
            conn = mavutil.mavlink_connection(
                ep.device, baud=ep.baud, source_system=source_system, source_component=source_component
            )
        else:
            conn = mavutil.mavlink_connection(
                ep.device_string(), source_system=source_system, source_component=source_component, retries=3
            )
    except (OSError, ValueError) as e:
        if ep.kind == "serial":
            raise _serial_error(ep, e, field_name) from None
        raise LinkError(f"cannot open {ep.device_string()}: {e}") from None
    if dialect is not None:
        conn.mav = dialect.MAVLink(conn, srcSystem=source_system, srcComponent=source_component)
        conn.mav.robust_parsing = True
    conn.WIRE_PROTOCOL_VERSION = "2.0"
    conn.first_byte = False  # no auto-switching: we speak MAVLink 2 from the first byte
    return conn


def _serial_error(ep: Endpoint, e: Exception, field_name: str) -> MavplanError:
    """What pyserial's failure to open ``ep`` means: no such port (exit 1), or a device that is
    not a terminal (exit 2: pyserial cannot configure it, "Inappropriate ioctl for device")."""
    errno_ = getattr(e, "errno", None)
    if errno_ is None and not os.path.exists(ep.device):
        errno_ = 2
    if errno_ is not None:
        return LinkError(f"cannot open serial port {ep.device}: {os.strerror(errno_)}")
    try:
        fd = os.open(ep.device, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
    except OSError as oe:
        return LinkError(f"cannot open serial port {ep.device}: {oe.strerror or oe}")
    try:
        tty = os.isatty(fd)
    finally:
        os.close(fd)
    if not tty:
        return InputError(field_name, ep.device, f"{ep.device} is not a serial device (not a terminal)")
    return LinkError(f"cannot open serial port {ep.device}: {e}")


def _check_udp_free(ep: Endpoint) -> None:
    """pymavlink binds ``udpin`` with SO_REUSEADDR, so a second listener on a busy port would
    start silently and share (or steal) its datagrams: probe the port without it first."""
    import socket

    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        probe.bind((ep.host, ep.port))
    except OSError as e:
        raise LinkError(f"cannot listen on {ep.device_string()}: {e.strerror or e}") from None
    finally:
        probe.close()


def bound_address(conn) -> tuple[str, int] | None:
    """The local (host, port) a udpin/tcpin connection is bound to (useful with port 0)."""
    sock = getattr(conn, "listen", None) or getattr(conn, "port", None)
    try:
        return sock.getsockname()[:2]
    except (AttributeError, OSError):
        return None


@dataclass
class Link:
    """A connection to one autopilot: the pymavlink connection and the target found on it.

    ``target_system`` / ``target_component`` come from the autopilot's HEARTBEAT; ``autopilot``
    and ``mav_type`` are its MAV_AUTOPILOT and MAV_TYPE values. ``watch`` (a
    :class:`~.watch.VehicleWatch`, set by :func:`open_link`) follows what the autopilot reports.
    ``errors`` counts the exceptions of message handlers caught on this link.
    """

    conn: mavutil.mavfile
    target_system: int
    target_component: int
    autopilot: int
    mav_type: int
    description: str = ""
    heartbeat_period_s: float = HEARTBEAT_PERIOD_S
    _next_heartbeat: float = field(default=0.0, repr=False)
    watch: object = field(default=None, repr=False)
    errors: HandlerErrors = field(default=None, repr=False)

    def __post_init__(self):
        if self.errors is None:
            self.errors = HandlerErrors(f"link {self.description or 'to the vehicle'}")

    @property
    def flavour(self) -> Flavour:
        return Flavour.of_autopilot(self.autopilot)

    @property
    def profile(self):
        """What this autopilot does with a mission (:class:`~.autopilots.AutopilotProfile`)."""
        from .autopilots import profile_of

        return profile_of(self.flavour, self.mav_type)

    @property
    def mav(self):
        """pymavlink's encoder (``link.mav.mission_count_send(...)``)."""
        return self.conn.mav

    @property
    def source_system(self) -> int:
        return self.conn.mav.srcSystem

    @property
    def source_component(self) -> int:
        return self.conn.mav.srcComponent

    def add_hook(self, fn: Callable) -> Callable[[], None]:
        """Call ``fn(conn, msg)`` for every message pymavlink parses on this link, its exceptions
        counted in ``errors`` (no message ends a receive loop); returns the function that
        removes the hook again (safe to call twice)."""
        guarded = self.errors.hook(fn)
        self.conn.message_hooks.append(guarded)

        def remove() -> None:
            with contextlib.suppress(ValueError):
                self.conn.message_hooks.remove(guarded)

        return remove

    def heartbeat_tick(self, now: float | None = None) -> None:
        """Send the GCS HEARTBEAT if one is due."""
        now = time.monotonic() if now is None else now
        if now >= self._next_heartbeat:
            send_gcs_heartbeat(self.conn)
            self._next_heartbeat = now + self.heartbeat_period_s

    def _from_target(self, m) -> bool:
        return m.get_srcSystem() == self.target_system and m.get_srcComponent() == self.target_component

    def _for_us(self, m) -> bool:
        ts = getattr(m, "target_system", 0)
        tc = getattr(m, "target_component", 0)
        return ts in (0, self.source_system) and tc in (0, self.source_component)

    def recv(self, timeout_s: float, types: Iterable[str] | None = None, condition: Callable | None = None):
        """The next message from the target addressed to us (or broadcast) of one of ``types``
        (all when None) for which ``condition(msg)`` holds, or None after ``timeout_s`` seconds.
        Other messages are read and dropped here (pymavlink's hooks and tables still see them)."""
        wanted = None if types is None else set(types)
        deadline = time.monotonic() + max(0.0, timeout_s)
        while True:
            now = time.monotonic()
            self.heartbeat_tick(now)
            try:
                m = recv_guarded(self.conn, self.errors)
            except OSError as e:
                raise LinkError(f"{self.description or 'link'}: {e}") from None
            if m is None:
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    return None
                self.conn.select(min(remaining, self.heartbeat_period_s))
                continue
            if m.get_type() == "BAD_DATA" or not self._from_target(m) or not self._for_us(m):
                continue
            if wanted is not None and m.get_type() not in wanted:
                continue
            if condition is not None and not condition(m):
                continue
            return m

    def idle(self, seconds: float) -> None:
        """Read the link for ``seconds`` (the hooks and tables see every message; HEARTBEATs go out)."""
        self.recv(seconds, ())

    def drain(self) -> int:
        """Read and drop every message already waiting; returns how many."""
        n = 0
        while True:
            try:
                m = recv_guarded(self.conn, self.errors)
            except OSError:
                return n
            if m is None:
                return n
            n += 1

    def close(self) -> None:
        if self.watch is not None:
            self.watch.detach()
        try:
            self.conn.close()
        except OSError:  # pragma: no cover
            pass

    def __enter__(self) -> Link:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def send_gcs_heartbeat(conn) -> None:
    conn.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, mavlink.MAV_STATE_ACTIVE)


def wait_autopilot(conn, timeout_s: float, target_system: int | None = None, heartbeat_period_s: float = 0.5):
    """Wait for an autopilot HEARTBEAT (component 1, not a GCS) and return it, or None.
    A GCS HEARTBEAT goes out every ``heartbeat_period_s`` meanwhile."""
    deadline = time.monotonic() + timeout_s
    next_hb = 0.0
    errors = HandlerErrors("waiting for the autopilot")
    while True:
        now = time.monotonic()
        if now >= next_hb:
            send_gcs_heartbeat(conn)
            next_hb = now + heartbeat_period_s
        m = recv_guarded(conn, errors)
        if m is None:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return None
            conn.select(min(remaining, max(0.0, next_hb - time.monotonic())) or 0.01)
            continue
        if m.get_type() != "HEARTBEAT":
            continue
        if m.get_srcComponent() != mavlink.MAV_COMP_ID_AUTOPILOT1:
            continue
        if m.type == mavlink.MAV_TYPE_GCS or m.autopilot == mavlink.MAV_AUTOPILOT_INVALID:
            continue
        if target_system is not None and m.get_srcSystem() != target_system:
            continue
        return m


def open_link(
    connect: str,
    *,
    timeout_s: float = 10.0,
    target_system: int | None = None,
    source_system: int = GCS_SYSTEM_ID,
    source_component: int = GCS_COMPONENT_ID,
    baud: int = 57600,
    dialect=None,
    signing_key: bytes | None = None,
    field_name: str = "connect",
) -> Link:
    """Open ``connect`` (a connection string), wait up to ``timeout_s`` for the autopilot's
    HEARTBEAT and return the :class:`Link`. With ``signing_key`` (32 bytes) the link signs from
    its first byte and refuses unsigned, badly signed and replayed messages
    (:func:`mavplan.mavlink.signing.setup_signing`). Raises InputError for a malformed string (naming
    ``field_name``) and LinkError when the port cannot be opened or no autopilot answers in time."""
    ep = parse_connection(connect, field_name, baud=baud)
    conn = open_mavfile(
        ep, source_system=source_system, source_component=source_component, dialect=dialect, field_name=field_name
    )
    try:
        if signing_key is not None:
            setup_signing(conn, signing_key)
        hb = wait_autopilot(conn, timeout_s, target_system)
    except BaseException:
        conn.close()
        raise
    if hb is None:
        conn.close()
        signed = " (with signing on, the vehicle must sign with the same key)" if signing_key is not None else ""
        raise LinkError(f"no autopilot HEARTBEAT (component 1) on {connect} within {timeout_s:g} s{signed}")
    link = Link(conn, hb.get_srcSystem(), hb.get_srcComponent(), hb.autopilot, hb.type, description=connect)
    link._next_heartbeat = time.monotonic() + link.heartbeat_period_s
    from .watch import VehicleWatch

    link.watch = VehicleWatch(link)
    link.conn.message_hooks[-1](link.conn, hb)  # the HEARTBEAT that found it
    return link
