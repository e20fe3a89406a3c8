"""The vehicle side of the MAVLink mission protocol, for MISSION, FENCE and RALLY.

Used by the simulated vehicle (:mod:`.vehicle`); it owns no socket: it reads messages given to
:meth:`MissionServer.handle`, sends with a pymavlink encoder, and keeps time in :meth:`tick`.

Upload: on MISSION_COUNT it requests items one by one (MISSION_REQUEST_INT, or the legacy
MISSION_REQUEST as ArduPilot does), asks again every ``request_retry_s`` while the expected
item has not come (a repeat of the previous item, which says the sender missed our request,
is answered by asking again at once, at most every ``request_retry_s / 4``; other duplicates
and wrong items are dropped, so a duplicating link cannot multiply the traffic), and
commits atomically: the new mission replaces the old one only when its last item has
arrived, then MISSION_ACK ACCEPTED. A repeat of the last item after that repeats the final ACK
(the ground station lost it). A new MISSION_COUNT restarts the upload;
the ground station's MISSION_ACK with an error (OPERATION_CANCELLED) abandons it, not its
ACCEPTED (which ends one of its downloads and may arrive late). After ``upload_timeout_s``
(5 s, PX4's limit) without a message from the sender it gives up, keeps its old mission and sends
MISSION_ACK OPERATION_CANCELLED (as ArduPilot does). Items are checked: an unknown command
(MAV_MISSION_UNSUPPORTED), an unknown frame (UNSUPPORTED_FRAME), a latitude or longitude out of
range (INVALID_PARAM5_X / INVALID_PARAM6_Y), a FENCE item that is not a fence command or a RALLY
item that is not NAV_RALLY_POINT (UNSUPPORTED), more items than ``max_items`` (NO_SPACE); a bad
item ends the upload with that result and the old mission stays.

Download: MISSION_REQUEST_LIST answers MISSION_COUNT and snapshots the mission, so the items a
ground station then requests all come from one version even if an upload commits meanwhile;
MISSION_REQUEST_INT is answered with MISSION_ITEM_INT, the legacy MISSION_REQUEST with
MISSION_ITEM; a request out of range gets MISSION_ACK INVALID_SEQUENCE. An ArduPilot vehicle
with an empty MISSION answers a one-item list, its home, as ArduPilot does.

Clear: MISSION_CLEAR_ALL (MISSION, FENCE, RALLY or ALL) empties the type and ACKs ACCEPTED.

A :class:`Deviations` object bends these rules at named points (the simulated vehicle's
failure modes, after QGroundControl's MockLink); the default bends none.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, field

from pymavlink.dialects.v20 import common as mavlink

from ..mission.flavour import Flavour
from ..mission.items import MISSION, Mission, MissionItem
from ..mission.wire import MISSION_TYPES, item_float_fields, item_from_message, item_int_fields
from .mission_store import MissionStore, ServerStats
from .server_rules import NO_DEVIATIONS, Deviations, check_item

DEFAULT_MAX_ITEMS = 10000
log = logging.getLogger(__name__)
#: A repeat of the previous item re-requests at once, but not sooner after the last request
#: than this fraction of ``request_retry_s``.
DUPLICATE_REREQUEST_FRACTION = 0.25


@dataclass
class _Upload:
    mission_type: int
    count: int
    sender: tuple[int, int]
    last_rx: float
    last_request: float = 0.0
    expected: int = 0
    items: list = field(default_factory=list)
    stalled: bool = False  # a fault mode: ask for nothing more


@dataclass
class _Finished:
    sender: tuple[int, int]
    count: int
    result: int


@dataclass
class _Download:
    mission: Mission
    last_rx: float
    flags: set = field(default_factory=set)


class MissionServer:
    """The vehicle's mission protocol endpoint.

    ``mav``: a pymavlink encoder (``conn.mav``); ``system_id``/``component_id``: the vehicle's
    ids (only messages addressed to them or broadcast are taken); ``flavour``: ``"ardupilot"``
    (asks with legacy MISSION_REQUEST unless ``legacy_requests=False``; answers an empty
    MISSION with its home) or ``"px4"`` (MISSION_REQUEST_INT); ``upload_timeout_s``: give-up
    time without a message from the sender (s); ``request_retry_s``: re-request period (s);
    ``deviations``: a :class:`Deviations` (default: none); ``home_item``: returns
    the home as a MissionItem (or None); ``on_commit(mission, sender)`` runs after each commit
    (``sender``: the (system, component) whose upload or clear it was);
    ``upload_types``: the MAV_MISSION_TYPEs it takes uploads and clears of (others are answered
    MAV_MISSION_UNSUPPORTED; a clear of MAV_MISSION_TYPE_ALL clears these); downloads of every
    type are answered (an empty list for a type it does not take), as ground stations ask for
    them on connecting.
    """

    def __init__(
        self,
        mav,
        store: MissionStore,
        *,
        system_id: int = 1,
        component_id: int = 1,
        flavour: Flavour | str = Flavour.ARDUPILOT,
        deviations: Deviations = NO_DEVIATIONS,
        upload_timeout_s: float = 5.0,
        request_retry_s: float = 0.25,
        max_items: int = DEFAULT_MAX_ITEMS,
        legacy_requests: bool | None = None,
        home_item: Callable[[], MissionItem | None] | None = None,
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
        self.deviations = deviations
        self.upload_timeout_s = float(upload_timeout_s)
        self.request_retry_s = float(request_retry_s)
        self.max_items = int(max_items)
        self.legacy_requests = (self.flavour is Flavour.ARDUPILOT) if legacy_requests is None else legacy_requests
        self.home_item = home_item or (lambda: None)
        self.on_commit = on_commit
        self.clock = clock
        self.upload_types = tuple(upload_types)
        #: what the vehicle stores of an item (an AutopilotProfile; None: the item as received)
        self.profile = profile
        self.stats = ServerStats()
        self._uploads: dict[int, _Upload] = {}
        self._finished: dict[int, _Finished] = {}
        self._downloads: dict[tuple, _Download] = {}

    # -- dispatch --------------------------------------------------------------------------
    def handle(self, m) -> bool:
        """Take one received message; True when it belonged to the mission protocol."""
        handler = _HANDLERS.get(m.get_type())
        if handler is None:
            return False
        if getattr(m, "target_system", 0) not in (0, self.system_id):
            return True
        if getattr(m, "target_component", 0) not in (0, self.component_id):
            return True
        handler(self, m, (m.get_srcSystem(), m.get_srcComponent()), self.clock())
        return True

    def tick(self, now: float | None = None) -> None:
        """Re-request missing items and give up stale uploads and downloads."""
        now = self.clock() if now is None else now
        for mt, up in list(self._uploads.items()):
            if now - up.last_rx > self.upload_timeout_s:
                del self._uploads[mt]
                self.stats.timed_out += 1
                log.warning(
                    "upload of type %d from %s timed out at item %d of %d", mt, up.sender, up.expected, up.count
                )
                self._ack(up.sender, mavlink.MAV_MISSION_OPERATION_CANCELLED, mt)
            elif not up.stalled and now - up.last_request >= self.request_retry_s:
                self._request(up, up.expected, first=False, now=now)
        for key, d in list(self._downloads.items()):
            if now - d.last_rx > self.upload_timeout_s:
                del self._downloads[key]

    def next_deadline(self) -> float | None:
        """When :meth:`tick` next has work (monotonic s), or None."""
        times = []
        for up in self._uploads.values():
            times.append(up.last_rx + self.upload_timeout_s)
            if not up.stalled:
                times.append(up.last_request + self.request_retry_s)
        return min(times) if times else None

    # -- sending ---------------------------------------------------------------------------
    def _ack(self, to, result: int, mission_type: int) -> None:
        self.mav.mission_ack_send(to[0], to[1], result, mission_type)

    def _reject(self, mission_type: int, sender, result: int) -> None:
        """End the upload of ``mission_type`` (if one is open) without a commit: ACK ``result``."""
        self._uploads.pop(mission_type, None)
        self.stats.rejected += 1
        log.warning("upload of type %d from %s refused: MAV_MISSION_RESULT %d", mission_type, sender, result)
        self._ack(sender, result, mission_type)

    def _request(self, up: _Upload, seq: int, *, first: bool, now: float) -> None:
        dev = self.deviations
        ask = seq
        if first:
            if dev.stall_at(seq):
                up.stalled = True
                return
            if dev.error_at(seq):
                self._reject(up.mission_type, up.sender, dev.fail_result)
                return
            ask = dev.ask_first(seq)
        if self.legacy_requests:
            self.mav.mission_request_send(up.sender[0], up.sender[1], ask, up.mission_type)
        else:
            self.mav.mission_request_int_send(up.sender[0], up.sender[1], ask, up.mission_type)
        self.stats.requests_sent += 1
        if not first:
            log.debug("re-requesting item %d of type %d from %s", seq, up.mission_type, up.sender)
        up.last_request = now

    # -- upload ----------------------------------------------------------------------------
    def _on_count(self, m, sender, now) -> None:
        mt, n = m.mission_type, m.count
        if mt not in self.upload_types:
            self._ack(sender, mavlink.MAV_MISSION_UNSUPPORTED, mt)
            return
        if n == 0:
            self._uploads.pop(mt, None)
            self._commit(Mission((), mt), sender)
            self._finished[mt] = _Finished(sender, 0, mavlink.MAV_MISSION_ACCEPTED)
            self._ack(sender, mavlink.MAV_MISSION_ACCEPTED, mt)
            return
        if n > self.max_items:
            self._reject(mt, sender, mavlink.MAV_MISSION_NO_SPACE)
            return
        if not self.deviations.take_count(mt):
            return
        up = _Upload(mt, n, sender, last_rx=now)
        self._uploads[mt] = up
        self._finished.pop(mt, None)
        self.stats.uploads_started += 1
        self._request(up, 0, first=True, now=now)

    def _on_item(self, m, sender, now) -> None:
        mt = getattr(m, "mission_type", MISSION)
        up = self._uploads.get(mt)
        if up is None or up.sender != sender:
            fin = self._finished.get(mt)
            if (
                fin is not None
                and fin.sender == sender
                and fin.count
                and m.seq == fin.count - 1
                and self.deviations.final_ack() != "silent"
            ):
                self._ack(sender, fin.result, mt)  # the ground station lost our final ACK
            return
        up.last_rx = now
        if up.stalled:
            return
        if m.seq != up.expected:
            if (
                m.seq == up.expected - 1
                and now - up.last_request >= self.request_retry_s * DUPLICATE_REREQUEST_FRACTION
            ):
                # The sender repeated the item we already have: it did not hear our request
                # for the next one. Ask again now rather than at the retry timer (rate-limited,
                # so a duplicating link does not multiply the traffic).
                self._request(up, up.expected, first=False, now=now)
            return  # other wrong items: the retry timer asks again for the expected one
        item = item_from_message(m)
        result = check_item(item)
        if result != mavlink.MAV_MISSION_ACCEPTED:
            self._reject(mt, sender, result)
            return
        up.items.append(item if self.profile is None else self.profile.stored(item))
        up.expected += 1
        if up.expected < up.count:
            if self.deviations.accept_early(up.expected):
                self._reject(mt, sender, mavlink.MAV_MISSION_ACCEPTED)
                return
            self._request(up, up.expected, first=True, now=now)
            return
        final = self.deviations.final_ack()
        if final == "error":
            fail = self.deviations.fail_result
            self._finished[mt] = _Finished(sender, up.count, fail)
            self._reject(mt, sender, fail)
            return
        del self._uploads[mt]
        self._commit(Mission.renumbered(up.items, mt), sender)
        self._finished[mt] = _Finished(sender, up.count, mavlink.MAV_MISSION_ACCEPTED)
        if final != "silent":
            self._ack(sender, mavlink.MAV_MISSION_ACCEPTED, mt)

    def _commit(self, mission: Mission, sender: tuple[int, int]) -> None:
        self.store.set(mission)
        self.stats.commits += 1
        log.info("committed %d items of type %d from %s", len(mission), mission.mission_type, sender)
        if self.on_commit is not None:
            self.on_commit(mission, sender)

    def _on_ack(self, m, sender, now) -> None:
        mt = getattr(m, "mission_type", MISSION)
        up = self._uploads.get(mt)
        if up is not None and up.sender == sender and m.type != mavlink.MAV_MISSION_ACCEPTED:
            # the ground station abandoned the upload (an ACCEPTED is the end of one of its
            # downloads, perhaps late: it must not end an upload that has just begun)
            del self._uploads[mt]
            self.stats.cancelled_by_sender += 1
            log.info("upload of type %d cancelled by its sender %s", mt, sender)
        self._downloads.pop((sender, mt), None)

    # -- download --------------------------------------------------------------------------
    def _snapshot(self, mt: int) -> Mission:
        mission = self.store.get(mt)
        if mt == MISSION and not len(mission) and self.flavour is Flavour.ARDUPILOT:
            home = self.home_item()
            if home is not None:
                return Mission((home,), MISSION)
        return mission

    def _on_request_list(self, m, sender, now) -> None:
        mt = getattr(m, "mission_type", MISSION)
        if mt not in MISSION_TYPES:
            self._ack(sender, mavlink.MAV_MISSION_UNSUPPORTED, mt)
            return
        if not self.deviations.take_list(mt):
            return
        d = _Download(self._snapshot(mt), now)
        self._downloads[(sender, mt)] = d
        self.stats.downloads += 1
        self.mav.mission_count_send(sender[0], sender[1], len(d.mission), mt)

    def _on_request(self, m, sender, now) -> None:
        mt = getattr(m, "mission_type", MISSION)
        d = self._downloads.get((sender, mt))
        if d is None:
            d = _Download(self._snapshot(mt), now)
            self._downloads[(sender, mt)] = d
        d.last_rx = now
        seq = m.seq
        n = len(d.mission)
        if seq >= n:
            self._ack(sender, mavlink.MAV_MISSION_INVALID_SEQUENCE, mt)
            return
        how = self.deviations.read(seq, d)
        if how == "ignore":
            return
        if how == "error":
            self._ack(sender, self.deviations.fail_result, mt)
            return
        if isinstance(how, int):
            seq = min(how, n - 1)
        it = d.mission[seq]
        if m.get_type() == "MISSION_REQUEST":
            self.mav.mission_item_send(sender[0], sender[1], *item_float_fields(it))
        else:
            self.mav.mission_item_int_send(sender[0], sender[1], *item_int_fields(it))

    # -- clear -----------------------------------------------------------------------------
    def _on_clear(self, m, sender, now) -> None:
        mt = getattr(m, "mission_type", MISSION)
        types = self.upload_types if mt == mavlink.MAV_MISSION_TYPE_ALL else (mt,)
        if not set(types) <= set(self.upload_types):
            self._ack(sender, mavlink.MAV_MISSION_UNSUPPORTED, mt)
            return
        for t in types:
            self._uploads.pop(t, None)
            if len(self.store.get(t)):
                self._commit(Mission((), t), sender)
        self._ack(sender, mavlink.MAV_MISSION_ACCEPTED, mt)


_HANDLERS = {
    "MISSION_COUNT": MissionServer._on_count,
    "MISSION_ITEM_INT": MissionServer._on_item,
    "MISSION_ITEM": MissionServer._on_item,
    "MISSION_ACK": MissionServer._on_ack,
    "MISSION_REQUEST_LIST": MissionServer._on_request_list,
    "MISSION_REQUEST_INT": MissionServer._on_request,
    "MISSION_REQUEST": MissionServer._on_request,
    "MISSION_CLEAR_ALL": MissionServer._on_clear,
}
