"""The ``--threats`` link: a second connection where mavplan answers as a vehicle would, so a
ground station (MAVProxy's ``fence`` module, QGroundControl) or another source can send it
threats.

It runs in a thread of its own and owns its connection (mavplan dialect, MAVLink 2, signed
when a key is given). It sends HEARTBEAT every second (``system_id``, component 1, a fixed-wing
of the vehicle's flavour; at once to a new sender); speaks the vehicle side of the mission
protocol for the FENCE type (:class:`mavplan.mavlink.mission_server.MissionServer`: atomic commit,
download of the fence it holds, clear); answers MISSION and RALLY uploads and clears
MAV_MISSION_UNSUPPORTED (a clear of MAV_MISSION_TYPE_ALL clears the fence; reads of MISSION and
RALLY answer an empty list);
answers REQUEST_MESSAGE / REQUEST_AUTOPILOT_CAPABILITIES with AUTOPILOT_VERSION (MAVLink 2,
MISSION_INT and MISSION_FENCE capabilities), PARAM_REQUEST_LIST with one parameter
(SYSID_THISMAV), other commands with MAV_RESULT_UNSUPPORTED.

What it hands to the replan loop (:meth:`ThreatLink.take`), bounded (``max_queue``, overflow
counted in ``dropped``): ``("threat", t_s, msg)`` for each THREAT, ``("fence", t_s, items,
sender)`` for each committed FENCE upload (a clear is an empty fence), ``("signing", t_s,
Rejection)`` for each THREAT refused by the signing check. ``t_s`` is the monotonic receive time.
"""

from __future__ import annotations

import socket
import threading
import time
from collections import deque

from ..mavlink import dialect
from ..mavlink.autopilots import profile_of
from ..mavlink.connection import bound_address, mavlink, open_mavfile, parse_connection
from ..mavlink.mission_server import MissionServer
from ..mavlink.mission_store import MissionStore
from ..mavlink.signing import guard_of, setup_signing
from ..mavlink.worker import EndpointWorker, peer_connect_string
from ..mission.flavour import Flavour
from ..mission.items import FENCE, Mission
from .intake import threat_rejections

_CAPABILITIES = (
    mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
    | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
)


class ThreatLink(EndpointWorker):
    """See the module doc. ``connect``: a pymavlink connection string (``udpin:127.0.0.1:14551``,
    ``tcpin:...``, ``udpout:...``, serial). Use :meth:`start` / :meth:`stop` or ``with``."""

    def __init__(
        self,
        connect: str,
        *,
        signing_key: bytes | None = None,
        system_id: int = 1,
        component_id: int = 1,
        flavour: Flavour | str = Flavour.ARDUPILOT,
        max_queue: int = 4096,
        heartbeat_period_s: float = 1.0,
        clock=time.monotonic,
    ):
        self.endpoint = parse_connection(connect, "threats")
        self.connect = connect
        self.signing_key = signing_key
        self.system_id, self.component_id = system_id, component_id
        self.flavour = Flavour.parse(flavour).layout
        self.max_queue = int(max_queue)
        self.heartbeat_period_s = heartbeat_period_s
        self.clock = clock
        self.store = MissionStore()
        self.queue: deque = deque()
        self.dropped = 0
        self.address = None
        self.server: MissionServer | None = None
        self._wake_r, self._wake_w = socket.socketpair()
        self._wake_r.setblocking(False)
        self._wake_w.setblocking(False)
        self._stop = threading.Event()
        self._rejected_seen = 0

    # -- lifecycle -------------------------------------------------------------------------
    def start(self) -> ThreatLink:
        conn = open_mavfile(
            self.endpoint, source_system=self.system_id, source_component=self.component_id, dialect=dialect.load()
        )
        if self.signing_key is not None:
            setup_signing(conn, self.signing_key)
        self._conn = conn
        self.address = bound_address(conn)
        self.server = MissionServer(
            conn.mav,
            self.store,
            system_id=self.system_id,
            component_id=self.component_id,
            profile=profile_of(self.flavour, mavlink.MAV_TYPE_FIXED_WING),
            flavour=self.flavour,
            on_commit=self._on_commit,
            upload_types=(FENCE,),
        )
        self._spawn(f"ThreatLink[{self.connect}]")
        return self

    @property
    def connect_string(self) -> str:
        """What a sender on this machine connects to (for udpin/tcpin with port 0 too)."""
        return peer_connect_string(self.endpoint, self.address)

    @property
    def signing_counters(self):
        g = guard_of(self._conn) if self._conn is not None else None
        return g.counters if g is not None else None

    def take(self) -> list:
        out = []
        try:
            while self._wake_r.recv(4096):  # the loop is awake: empty the wake-up socket
                pass
        except (BlockingIOError, OSError):
            pass
        while self.queue:
            out.append(self.queue.popleft())
        return out

    def _close(self) -> None:
        super()._close()
        for s in (self._wake_r, self._wake_w):
            s.close()

    @property
    def wake(self):
        """A socket that becomes readable when something is queued (for the loop's select)."""
        return self._wake_r

    # -- the thread ------------------------------------------------------------------------
    def _put(self, entry) -> None:
        if len(self.queue) >= self.max_queue:
            self.dropped += 1
        else:
            self.queue.append(entry)
            if len(self.queue) == 1:  # the loop takes all at once: wake it for the first only
                try:
                    self._wake_w.send(b"!")
                except OSError:
                    pass  # full or closed: the loop is awake or gone

    def _run(self) -> None:
        conn = self._conn
        next_hb = 0.0
        while not self._stop.is_set():
            self._read_all(conn)
            self._signing_rejections()
            now = time.monotonic()
            if now >= next_hb:
                self._send_heartbeat()
                next_hb = now + self.heartbeat_period_s
            self.server.tick(now)
            self._wait(conn, 0.02)

    def _signing_rejections(self) -> None:
        g = guard_of(self._conn)
        if g is None:
            return
        rejected, self._rejected_seen = threat_rejections(g, self._rejected_seen)
        for r in rejected:
            self._put(("signing", self.clock(), r))

    def _handle(self, m) -> None:
        t = m.get_type()
        if t == "BAD_DATA":
            return
        if t == "THREAT":
            self._put(("threat", self.clock(), m))
            return
        if self.server.handle(m):
            return
        if getattr(m, "target_system", 0) not in (0, self.system_id):
            return
        if t in ("COMMAND_LONG", "COMMAND_INT"):
            self._command(m)
        elif t in ("PARAM_REQUEST_LIST", "PARAM_REQUEST_READ"):
            self._conn.mav.param_value_send(b"SYSID_THISMAV", float(self.system_id), mavlink.MAV_PARAM_TYPE_INT32, 1, 0)

    def _command(self, m) -> None:
        cmd = m.command
        result = mavlink.MAV_RESULT_UNSUPPORTED
        version = False
        if cmd == mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            result, version = mavlink.MAV_RESULT_ACCEPTED, True
        elif cmd == mavlink.MAV_CMD_REQUEST_MESSAGE:
            wanted = m.param1  # a float (NaN matches nothing)
            if wanted == mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
                result, version = mavlink.MAV_RESULT_ACCEPTED, True
            elif wanted == mavlink.MAVLINK_MSG_ID_HEARTBEAT:
                result = mavlink.MAV_RESULT_ACCEPTED
        self._conn.mav.command_ack_send(cmd, result, 0, 0, m.get_srcSystem(), m.get_srcComponent())
        if version:
            self._conn.mav.autopilot_version_send(_CAPABILITIES, 0, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, 0)
        elif cmd == mavlink.MAV_CMD_REQUEST_MESSAGE and result == mavlink.MAV_RESULT_ACCEPTED:
            self._send_heartbeat()

    def _send_heartbeat(self) -> None:
        self._conn.mav.heartbeat_send(
            mavlink.MAV_TYPE_FIXED_WING, self.flavour.autopilot, 0, 0, mavlink.MAV_STATE_ACTIVE
        )

    def _on_commit(self, mission: Mission, sender: tuple[int, int]) -> None:
        if mission.mission_type == FENCE:
            self._put(("fence", self.clock(), tuple(mission.items), sender))
