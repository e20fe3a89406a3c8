"""What the autopilot on a link reports about itself, followed as it arrives: its flight mode and
armed state (HEARTBEAT), the mission's progress (MISSION_CURRENT), its home (HOME_POSITION), its
position (GLOBAL_POSITION_INT) and what it says (STATUSTEXT).

A :class:`VehicleWatch` is a pymavlink message hook, so it sees every message the connection
decodes, also those read while a transfer or a command owns the link. Units: degrees, metres
(altitudes AMSL unless named ``_rel_``), seconds of the monotonic clock.

STATUSTEXT: PX4 sends a long text in 50-character chunks with the same ``id``; they are joined
(the MAVLink STATUSTEXT definition), at most :data:`MAX_OPEN_TEXTS` texts at a time. PX4 sends
STATUSTEXT only once it has heard a ground station's HEARTBEAT on the link (``STATUSTEXT.hpp``),
which :class:`~.connection.Link` sends.

Positions out of range (a latitude beyond 90 degrees, a longitude beyond 180) are not positions
and are ignored. The hook's exceptions are counted in the link's ``errors``
(:mod:`.handler_errors`), never raised into the read.
"""

from __future__ import annotations

import time
from collections import deque
from dataclasses import dataclass

from .modes import mode_table

SAFETY_ARMED = 128  # MAV_MODE_FLAG_SAFETY_ARMED
#: Chunked STATUSTEXTs being joined at a time (a flood of ids cannot grow memory).
MAX_OPEN_TEXTS = 16


def in_range(lat_e7: int, lon_e7: int) -> bool:
    """Whether degE7 ``lat_e7``, ``lon_e7`` are within +-90 and +-180 degrees."""
    return abs(lat_e7) <= 900_000_000 and abs(lon_e7) <= 1_800_000_000


@dataclass(frozen=True)
class MissionProgress:
    """MISSION_CURRENT: the current item ``seq``, ``total`` items, MISSION_STATE and mission_mode."""

    seq: int
    total: int
    state: int | None
    mission_mode: int | None
    t_s: float


@dataclass(frozen=True)
class StatusText:
    """One STATUSTEXT (its chunks joined): when it came, MAV_SEVERITY, the text, PX4's chunk id."""

    t_s: float
    severity: int
    text: str
    chunk_id: int = 0


class VehicleWatch:
    """Follows the autopilot of ``link`` (see the module doc); ``detach()`` removes the hook."""

    def __init__(self, link, keep_texts: int = 64, clock=time.monotonic):
        self.link = link
        self.clock = clock
        self.modes = mode_table(link.flavour, link.mav_type)
        self.custom_mode: int | None = None
        self.armed: bool | None = None
        self.heartbeat_s: float | None = None
        self.progress: MissionProgress | None = None
        self.home: tuple[float, float, float] | None = None  # lat_deg, lon_deg, alt_m AMSL
        self.home_s: float | None = None
        self.position: tuple[float, float, float] | None = None  # lat_deg, lon_deg, alt_rel_m
        self.texts: deque[StatusText] = deque(maxlen=keep_texts)
        self._chunks: dict[int, list[str]] = {}
        self.detach = link.add_hook(self._hook)  # detach(): the hook removed again

    @property
    def mode(self) -> str | None:
        """The flight mode's name (:mod:`.modes`), or None before a HEARTBEAT or when unknown."""
        return None if self.custom_mode is None else self.modes.name(self.custom_mode)

    @property
    def in_mission(self) -> bool:
        """Whether the vehicle flies its mission (AUTO; PX4 AUTO.MISSION)."""
        return self.custom_mode is not None and self.modes.is_mission(self.custom_mode)

    def texts_since(self, t_s: float) -> list[str]:
        return [s.text for s in self.texts if s.t_s >= t_s]

    def _hook(self, conn, m) -> None:
        link = self.link
        if m.get_srcSystem() != link.target_system or m.get_srcComponent() != link.target_component:
            return
        t = m.get_type()
        now = self.clock()
        if t == "HEARTBEAT":
            self.custom_mode = int(m.custom_mode)
            self.armed = bool(m.base_mode & SAFETY_ARMED)
            self.heartbeat_s = now
        elif t == "MISSION_CURRENT":
            self.progress = MissionProgress(
                int(m.seq),
                int(getattr(m, "total", 0)),
                getattr(m, "mission_state", None),
                getattr(m, "mission_mode", None),
                now,
            )
        elif t == "HOME_POSITION" and in_range(m.latitude, m.longitude):
            self.home = (m.latitude / 1e7, m.longitude / 1e7, m.altitude / 1000.0)
            self.home_s = now
        elif t == "GLOBAL_POSITION_INT" and (m.lat or m.lon) and in_range(m.lat, m.lon):  # 0, 0: no fix yet
            self.position = (m.lat / 1e7, m.lon / 1e7, m.relative_alt / 1000.0)
        elif t == "STATUSTEXT":
            self._text(m, now)

    def _text(self, m, now: float) -> None:
        text = m.text if isinstance(m.text, str) else bytes(m.text).decode(errors="replace")
        text = text.rstrip("\x00")
        tid, chunk = getattr(m, "id", 0), getattr(m, "chunk_seq", 0)
        if tid:
            if tid not in self._chunks and len(self._chunks) >= MAX_OPEN_TEXTS:
                del self._chunks[next(iter(self._chunks))]  # the oldest text still open
            parts = self._chunks.setdefault(tid, [])
            if chunk == 0:
                parts.clear()
            parts.append(text)
            if len(text) == 50:  # a full chunk: more may follow; keep the joined text so far
                self._replace_last(tid, now, m.severity, "".join(parts))
                return
            text = "".join(self._chunks.pop(tid))
            self._replace_last(tid, now, m.severity, text)
            return
        self.texts.append(StatusText(now, int(m.severity), text))

    def _replace_last(self, tid: int, now: float, severity: int, text: str) -> None:
        if self.texts and self.texts[-1].chunk_id == tid:
            self.texts.pop()
        self.texts.append(StatusText(now, int(severity), text, tid))
