"""The replanner's view of the vehicle link: the :class:`Inbox` that follows what the vehicle
reports.

The Inbox is a pymavlink message hook, so it sees every message the connection decodes,
including those read while a mission transfer owns the link (the transfer client drops what it
did not ask for, the hook still has it): the vehicle's GLOBAL_POSITION_INT, MISSION_CURRENT and
MISSION_ITEM_REACHED, and THREAT messages from anyone on the link, queued (bounded) with their
receive time for the replan loop. A position out of range is not a position and is ignored; the
hook's exceptions are counted in the link's ``errors`` and logged once per kind
(:mod:`mavplan.mavlink.handler_errors`), never raised into a read.
"""

from __future__ import annotations

import select
import time
from collections import deque

from ..mavlink.connection import Link
from ..mavlink.handler_errors import recv_guarded
from ..mavlink.watch import in_range
from .track import Track


class Inbox:
    """What the vehicle reports, and THREAT messages received on its link (see module doc).

    ``waypoint_deg(seq)`` gives the (lat, lon) of a mission item for the track (set by the
    replanner as missions change). ``max_threats``: queue bound; ``dropped`` counts overflow.
    """

    def __init__(self, link: Link, *, max_threats: int = 4096, clock=time.monotonic):
        self.link = link
        self.clock = clock
        self.track = Track()
        self.position_deg: tuple[float, float] | None = None
        self.last_rx_s: float = clock()  # last message from the autopilot
        self.current_seq: int | None = None
        self.mission_state: int | None = None
        self.reached: list[int] = []
        self.threats: deque = deque()
        self.max_threats = int(max_threats)
        self.dropped = 0
        self.waypoint_deg = lambda seq: None
        #: the flown track is recorded from the mission's start (before it, an ArduPlane without
        #: a GPS fix reports positions near 0, 0)
        self.recording = False
        self.detach = link.add_hook(self._hook)  # detach(): the hook removed again

    def _hook(self, conn, m) -> None:
        t = m.get_type()
        if t == "THREAT":
            if len(self.threats) >= self.max_threats:
                self.dropped += 1
            else:
                self.threats.append((self.clock(), m))
            return
        if m.get_srcSystem() != self.link.target_system or m.get_srcComponent() != self.link.target_component:
            return
        self.last_rx_s = self.clock()
        if t == "GLOBAL_POSITION_INT":
            if (m.lat == 0 and m.lon == 0) or not in_range(m.lat, m.lon):
                return  # no position yet (ArduPlane reports 0, 0 before its GPS fix), or none at all
            lat, lon = m.lat / 1e7, m.lon / 1e7
            self.position_deg = (lat, lon)
            if self.recording:
                self.track.add(lat, lon)
        elif t == "MISSION_CURRENT":
            self.current_seq = int(m.seq)
            self.mission_state = getattr(m, "mission_state", None)
        elif t == "MISSION_ITEM_REACHED":
            self.reached.append(int(m.seq))
            del self.reached[:-256]
            p = self.waypoint_deg(int(m.seq))
            if p is not None and self.recording:
                self.track.add_corner(*p)

    def pump(self, wait_s: float = 0.0, wake=None) -> None:
        """Read every message waiting on the link (waiting up to ``wait_s`` for the first, or
        until ``wake``, a socket that becomes readable, has something); the hook does the rest.
        Sends the GCS heartbeat when due."""
        conn = self.link.conn
        self.link.heartbeat_tick()
        if wait_s > 0:
            fds = [conn.fd] + ([wake] if wake is not None else [])
            try:
                select.select(fds, [], [], wait_s)
            except (OSError, ValueError):  # pragma: no cover
                time.sleep(wait_s)
        for _ in range(10_000):
            if recv_guarded(conn, self.link.errors) is None:
                break

    def take_threats(self) -> list:
        out = []
        while self.threats:
            out.append(self.threats.popleft())
        return out
