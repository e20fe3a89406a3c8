"""The vehicle side of the MAVLink mission protocol, for MISSION, FENCE and RALLY, as the
autopilot of a :class:`~.server_rules.ProtocolRules` runs it: ArduPilot's
(``libraries/GCS_MAVLink/MissionItemProtocol*.cpp``: MISSION_REQUEST, MISSION and RALLY written
item by item as they arrive after truncating at MISSION_COUNT, one upload per type, the ground
station's MISSION_ACK ignored, OPERATION_CANCELLED on giving up, MISSION_WRITE_PARTIAL_LIST,
home as item 0 of a download) or PX4's (``src/modules/mavlink/mavlink_mission.cpp``:
MISSION_REQUEST_INT, one transfer at a time for every type and for downloads, atomic commit,
no commit of an unchanged mission, silent give-up); row by row in ``docs/link.md``.

A mission type other than MISSION, FENCE and RALLY is answered as ArduPilot answers it, for
every flavour (:func:`~.server_rules.unknown_type_answer`): MISSION_ACK MAV_MISSION_UNSUPPORTED,
or nothing to a request for an item.

Used by the simulated vehicle and the threats link; it owns no socket: it reads messages given
to :meth:`MissionServer.handle`, sends with a pymavlink encoder, and keeps time in :meth:`tick`
(in its clock's seconds: timers given here are already divided by any speedup). Items are
checked (:func:`~.server_rules.check_item`; a bad one ends the upload with its result) and
stored as the vehicle's ``profile`` stores them (:mod:`.autopilots`). A
:class:`~.server_rules.Deviations` bends the rules at named points (the simulated vehicle's
failure modes); the default bends none.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable

from pymavlink.dialects.v20 import common as mavlink

from ..mission.flavour import Flavour
from ..mission.items import MISSION, Mission, MissionItem
from ..mission.wire import MISSION_TYPES, item_from_message
from .mission_store import Download, MissionStore, ServerStats, Upload, same_items
from .server_download import DownloadSide
from .server_rules import (
    NO_DEVIATIONS,
    Deviations,
    OneTransfer,
    check_item,
    check_legacy_xy,
    known_mission_type,
    rules_of,
    unknown_type_answer,
)

DEFAULT_MAX_ITEMS = 10000
log = logging.getLogger(__name__)
_OK, _ERR = mavlink.MAV_MISSION_ACCEPTED, mavlink.MAV_MISSION_ERROR


class MissionServer(DownloadSide, OneTransfer):
    """The vehicle's mission protocol endpoint (see the module doc).

    ``mav``: a pymavlink encoder; ``system_id``/``component_id``: the vehicle's ids (only
    messages to them or broadcast are taken); ``rules``: a ProtocolRules (default: the
    ``flavour``'s); ``upload_timeout_s``, ``request_retry_s``: give-up time and re-request
    period in clock seconds (default: the rules'); ``legacy_requests``: overrides the rules';
    ``home_item()``: the home as a MissionItem or None; ``ready()``: whether the vehicle takes
    a MISSION upload yet; ``text(severity, text)``: sends a STATUSTEXT; ``on_commit(mission,
    sender)``: after each change of a stored mission (a commit, a clear, and on a vehicle that
    writes item by item each item and truncation); :attr:`last_current` is then the seq of the
    last item flagged ``current`` in a committed upload (None when none was);
    ``upload_types``: the types it takes uploads and clears of (others are UNSUPPORTED);
    downloads of every type are answered. ``profile``: what the vehicle stores of an item.
    """

    def __init__(
        self,
        mav,
        store: MissionStore,
        *,
        system_id: int = 1,
        component_id: int = 1,
        flavour: Flavour | str = Flavour.ARDUPILOT,
        rules=None,
        deviations: Deviations = NO_DEVIATIONS,
        upload_timeout_s: float | None = None,
        request_retry_s: float | None = None,
        max_items: int = DEFAULT_MAX_ITEMS,
        legacy_requests: bool | None = None,
        home_item: Callable[[], MissionItem | None] | None = None,
        ready: Callable[[], bool] | None = None,
        text: Callable[[int, str], None] | None = None,
        on_commit: Callable[[Mission, tuple[int, int]], None] | None = None,
        clock: Callable[[], float] = time.monotonic,
        upload_types: tuple[int, ...] = MISSION_TYPES,
        profile=None,
    ):
        if not set(upload_types) <= set(MISSION_TYPES):
            raise ValueError(f"upload_types must be among {MISSION_TYPES}, got {upload_types!r}")
        self.mav = mav
        self.store = store
        self.system_id = system_id
        self.component_id = component_id
        self.flavour = Flavour.parse(flavour)
        self.rules = rules or rules_of(self.flavour)
        self.deviations = deviations
        self.upload_timeout_s = float(self.rules.timeout_s if upload_timeout_s is None else upload_timeout_s)
        self.request_retry_s = float(self.rules.retry_s if request_retry_s is None else request_retry_s)
        self.max_items = int(max_items)
        self.legacy_requests = self.rules.legacy_requests if legacy_requests is None else legacy_requests
        self.home_item = home_item or (lambda: None)
        self.ready = ready or (lambda: True)
        self.text = text or (lambda severity, text: None)
        self.on_commit = on_commit
        self.clock = clock
        self.upload_types = tuple(upload_types)
        self.profile = profile
        self.stats = ServerStats()
        self.last_current: int | None = None
        self._uploads: dict[int, Upload] = {}
        self._downloads: dict[tuple, Download] = {}  # ArduPilot: only the fault modes' flags
        self._sendlist: tuple[int, Download] | None = None  # PX4's open download (type, state)
        self._done: tuple[tuple[int, int], int, int] | None = None  # PX4: (partner, type, seq) of the last transfer

    # -- dispatch --------------------------------------------------------------------------
    def handle(self, m) -> bool:
        """Take one received message; True when it belonged to the mission protocol."""
        t = m.get_type()
        handler = _HANDLERS.get(t)
        if handler is None:
            return False
        if getattr(m, "target_system", 0) not in (0, self.system_id):
            return True
        if getattr(m, "target_component", 0) not in (0, self.component_id):
            return True
        sender, mt = (m.get_srcSystem(), m.get_srcComponent()), getattr(m, "mission_type", MISSION)
        if t == "MISSION_ITEM" and (bad := check_legacy_xy(m)) != _OK:
            self._ack(sender, bad, mt)  # convert_MISSION_ITEM_to_MISSION_ITEM_INT: before anything else
            return True
        if not known_mission_type(t, mt):
            answer = unknown_type_answer(t)
            if answer is not None:
                self._ack(sender, answer, mt)
            return True
        handler(self, m, sender, self.clock())
        return True

    @property
    def busy(self) -> bool:
        """Whether a transfer is open (PX4 then ignores MISSION_SET_CURRENT)."""
        return bool(self._uploads) or self._sendlist is not None

    def tick(self, now: float | None = None) -> None:
        """Re-request missing items and give up stale uploads and downloads."""
        now = self.clock() if now is None else now
        for mt, up in list(self._uploads.items()):
            if now - up.last_rx > self.upload_timeout_s:
                del self._uploads[mt]
                self.stats.timed_out += 1
                log.warning("upload of type %d from %s timed out at item %d", mt, up.sender, up.expected)
                if self.rules.timeout_ack:
                    self._ack(up.sender, mavlink.MAV_MISSION_OPERATION_CANCELLED, mt)
                if mt in self.rules.timeout_texts:
                    self.text(mavlink.MAV_SEVERITY_WARNING, self.rules.timeout_texts[mt])
            elif not up.stalled and now - up.last_request >= self.request_retry_s:
                self._request(up, up.expected, first=False, now=now)
        if self._sendlist is not None and now - self._sendlist[1].last_rx > self.upload_timeout_s:
            self._sendlist = None
            self.text(mavlink.MAV_SEVERITY_CRITICAL, "Operation timeout")
        for key, d in list(self._downloads.items()):
            if now - d.last_rx > self.upload_timeout_s:
                del self._downloads[key]

    def next_deadline(self) -> float | None:
        """When :meth:`tick` next has work (clock s), or None."""
        times = [d.last_rx + self.upload_timeout_s for d in ([self._sendlist[1]] if self._sendlist else [])]
        for up in self._uploads.values():
            times.append(up.last_rx + self.upload_timeout_s)
            if not up.stalled:
                times.append(up.last_request + self.request_retry_s)
        return min(times) if times else None

    # -- sending ---------------------------------------------------------------------------
    def _ack(self, to, result: int, mission_type: int) -> None:
        self.mav.mission_ack_send(to[0], to[1], result, mission_type)

    def _end(self, mission_type: int, sender, result: int) -> None:
        """End the upload of ``mission_type`` (if one is open) without a commit: ACK ``result``."""
        self._uploads.pop(mission_type, None)
        self.stats.rejected += 1
        log.warning("upload of type %d from %s ended: MAV_MISSION_RESULT %d", mission_type, sender, result)
        self._ack(sender, result, mission_type)

    def _request(self, up: Upload, seq: int, *, first: bool, now: float) -> None:
        dev = self.deviations
        ask = seq
        if first:
            if dev.stall_at(seq):
                up.stalled = True
                return
            if dev.error_at(seq):
                self._end(up.mission_type, up.sender, dev.fail_result)
                return
            ask = dev.ask_first(seq)
        if up.legacy:
            self.mav.mission_request_send(up.sender[0], up.sender[1], ask, up.mission_type)
        else:
            self.mav.mission_request_int_send(up.sender[0], up.sender[1], ask, up.mission_type)
        self.stats.requests_sent += 1
        up.last_request = now

    def _changed(self, mission: Mission, sender) -> None:
        if self.on_commit is not None:
            self.on_commit(mission, sender)

    def _commit(self, mission: Mission, sender, current: int | None = None) -> None:
        self.store.set(mission)
        self.stats.commits += 1
        self.last_current = current
        log.info("committed %d items of type %d from %s", len(mission), mission.mission_type, sender)
        self._changed(mission, sender)
        self.last_current = None

    def _deny(self, sender, mission_type: int, result: int = mavlink.MAV_MISSION_DENIED) -> None:
        self.stats.denied += 1
        self._ack(sender, result, mission_type)

    # -- upload ----------------------------------------------------------------------------
    def _on_count(self, m, sender, now) -> None:
        mt, n = m.mission_type, m.count
        if mt not in self.upload_types:
            self._ack(sender, mavlink.MAV_MISSION_UNSUPPORTED, mt)
            return
        if not self.deviations.take_count(mt):
            return
        r = self.rules
        if r.one_transfer:
            if self._busy_count(mt, sender, now):
                return
        elif mt in self._uploads and self._uploads[mt].sender != sender:
            return self._deny(sender, mt)
        limit = self.max_items if (self.ready() or mt != MISSION) else 0
        if n > limit:
            self._uploads.pop(mt, None)
            if r.no_space_text:
                self.text(mavlink.MAV_SEVERITY_WARNING, r.no_space_text.format(n=limit))
            self._end(mt, sender, mavlink.MAV_MISSION_NO_SPACE)
            return
        incremental = mt in r.incremental
        if incremental and self.store.truncate(mt, n):
            self._changed(self.store.get(mt), sender)
        self._uploads.pop(mt, None)
        if n == 0:
            if not incremental and len(self.store.get(mt)):
                self._commit(Mission((), mt), sender)
            self._done = (sender, mt, 0)
            self._ack(sender, _OK, mt)
            return
        self._open(mt, n, sender, now, first=0, last=n - 1)

    def _open(self, mt: int, n: int, sender, now: float, *, first: int, last: int) -> None:
        up = Upload(mt, n, sender, last_rx=now, expected=first, last=last, legacy=self.legacy_requests)
        self._uploads[mt] = up
        self.stats.uploads_started += 1
        self._request(up, first, first=True, now=now)

    def _on_partial(self, m, sender, now) -> None:
        mt = getattr(m, "mission_type", MISSION)
        if not self.rules.partial_write:
            return
        if mt not in self.upload_types or mt not in self.rules.incremental:
            return self._ack(sender, mavlink.MAV_MISSION_UNSUPPORTED, mt)
        n = len(self.store.get(mt))
        if m.start_index < 0 or m.start_index > n or m.end_index > n or m.end_index < m.start_index:
            self.text(mavlink.MAV_SEVERITY_WARNING, "Flight plan update rejected")
            return self._ack(sender, _ERR, mt)
        self._open(mt, n, sender, now, first=m.start_index, last=m.end_index)

    def _on_item(self, m, sender, now) -> None:
        mt = getattr(m, "mission_type", MISSION)
        if self.rules.one_transfer:
            return self._one_item(m, mt, sender, now)
        up = self._uploads.get(mt)
        if up is None:
            return self._ack(sender, _ERR, mt)  # GCS_MAVLINK::handle_mission_item: not receiving
        if up.stalled:
            return
        if m.seq != up.expected:  # (the give-up timer counts from the last item taken)
            return self._ack(sender, mavlink.MAV_MISSION_INVALID_SEQUENCE, mt)
        if up.sender != sender:
            return self._ack(sender, mavlink.MAV_MISSION_DENIED, mt)
        self._take(up, item_from_message(m), now)

    def _take(self, up: Upload, item: MissionItem, now: float) -> None:
        mt, sender = up.mission_type, up.sender
        up.last_rx = now
        result = check_item(item, strict=self.rules.one_transfer)
        if result != _OK:
            if self.rules.one_transfer:
                self.text(mavlink.MAV_SEVERITY_CRITICAL, "IGN MISSION_ITEM: Invalid item")
            return self._end(mt, sender, result)
        if item.current:
            up.current = item.seq
        stored = item if self.profile is None else self.profile.stored(item)
        if mt in self.rules.incremental:
            if not self.store.write(stored):
                return self._end(mt, sender, _ERR)
            self._changed(self.store.get(mt), sender)
        else:
            up.items.append(stored)
        up.expected += 1
        if up.expected <= up.last:
            if self.deviations.accept_early(up.expected):
                self._end(mt, sender, _OK)
                return
            self._request(up, up.expected, first=True, now=now)
            return
        del self._uploads[mt]
        final = self.deviations.final_ack()
        self._done = (sender, mt, up.expected)
        if final == "error":
            return self._end(mt, sender, self.deviations.fail_result)
        if mt not in self.rules.incremental:
            new = Mission.renumbered(up.items, mt)
            old = self.store.get(mt)
            if not (self.rules.skip_unchanged and same_items(new, old)):
                self._commit(new, sender, up.current)
        if mt in self.rules.done_texts:
            self.text(mavlink.MAV_SEVERITY_INFO, self.rules.done_texts[mt])
        if final != "silent":
            self._ack(sender, _OK, mt)

    def _on_ack(self, m, sender, now) -> None:
        if self.rules.cancel_by_ack:  # (ArduPilot: "not used", GCS_MAVLINK::handle_common_mission_message)
            self._one_ack(m, getattr(m, "mission_type", MISSION), sender, now)

    # -- clear -----------------------------------------------------------------------------
    def _on_clear(self, m, sender, now) -> None:
        mt = getattr(m, "mission_type", MISSION)
        types = self.upload_types if mt == mavlink.MAV_MISSION_TYPE_ALL else (mt,)
        if not set(types) <= set(self.upload_types):
            return self._ack(sender, mavlink.MAV_MISSION_UNSUPPORTED, mt)
        if self.rules.one_transfer and self.busy:
            return self.text(mavlink.MAV_SEVERITY_CRITICAL, "WPM: IGN CLEAR CMD: Busy")
        if not self.rules.one_transfer and any(t in self._uploads for t in types):
            return self._deny(sender, mt)
        for t in types:
            if len(self.store.get(t)):
                self._commit(Mission((), t), sender)
        self._ack(sender, _OK, mt)


_HANDLERS = {
    "MISSION_COUNT": MissionServer._on_count,
    "MISSION_ITEM_INT": MissionServer._on_item,
    "MISSION_ITEM": MissionServer._on_item,
    "MISSION_ACK": MissionServer._on_ack,
    "MISSION_REQUEST_LIST": MissionServer._on_request_list,
    "MISSION_REQUEST_INT": MissionServer._on_request,
    "MISSION_REQUEST": MissionServer._on_request,
    "MISSION_CLEAR_ALL": MissionServer._on_clear,
    "MISSION_WRITE_PARTIAL_LIST": MissionServer._on_partial,
}
