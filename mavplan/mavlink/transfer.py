"""The ground-station side of the MAVLink mission protocol: upload, download, clear and
set-current, for the MISSION, FENCE and RALLY mission types (MAVLink 2 ``mission_type``).

Upload: MISSION_COUNT; the vehicle pulls each item with MISSION_REQUEST_INT or the legacy
MISSION_REQUEST (ArduPilot asks with it), both answered with MISSION_ITEM_INT; the vehicle ends
with MISSION_ACK. Download: MISSION_REQUEST_LIST -> MISSION_COUNT, then MISSION_REQUEST_INT for
each item (answered with MISSION_ITEM_INT, or MISSION_ITEM from an old vehicle), then our
MISSION_ACK. Clear: MISSION_CLEAR_ALL -> MISSION_ACK. Set-current: MISSION_SET_CURRENT,
confirmed by the vehicle's MISSION_CURRENT.

Timeouts and retries follow the protocol guide and QGroundControl (1.5 s, 5 retries), with one
refinement: the wait before a resend adapts to the link (RFC 6298's smoothed round-trip time
plus four deviations, Karn's rule, between ``min_timeout_s`` = 0.03 s and ``timeout_s`` = 1.5 s),
so a fast link recovers a lost message in a fraction of a second. What is resent is what the
vehicle may have missed: MISSION_COUNT until item 0 is requested, then the last item sent
(which also makes a vehicle repeat a lost final ACK); on download MISSION_REQUEST_LIST and each
MISSION_REQUEST_INT. The transfer gives up when nothing new has come for
``timeout_s * (retries + 1)`` (9 s by default: QGC's five retries of 1.5 s). Items are sent
again whenever the vehicle asks for them again. The whole operation is bounded by a deadline
(by default 30 s + 0.25 s per item). Failure raises
:class:`~mavplan.mavlink.results.MissionTransferError` naming the :class:`TransferResult`; an
upload that fails is cancelled at the vehicle with MISSION_ACK OPERATION_CANCELLED, as the
protocol allows, so it keeps its old mission.

Handled on the way: messages of another mission type are ignored; a request for an item
outside 0..count-1 is a PROTOCOL_ERROR; an ACCEPTED before every item was sent is a
PROTOCOL_ERROR (the vehicle cannot have the whole mission); an error ACK fails with its
MAV_MISSION_RESULT, except INVALID_SEQUENCE, which ArduPilot sends for an item it did not
expect (a duplicate) while the transfer goes on, so it is noted and the transfer continues
(a vehicle that really stopped then times out); a stale duplicate (an old request, a repeated
MISSION_COUNT) is answered or dropped as the protocol implies. Requests may come in any order (a
client that answers what
is asked survives a vehicle's wrong-sequence request); an item answered with the wrong
sequence on download, or one that cannot be read (a legacy MISSION_ITEM whose x/y are NaN or
beyond int32), is a PROTOCOL_ERROR.

Read-back verification (``upload(..., verify=True)``) downloads the mission again and compares
it on the wire (:mod:`.compare`); for an ArduPilot MISSION only the command of item 0 is
compared, since ArduPilot answers item 0 with its own home position. If an upload gets no
final ACK but the read-back equals what was sent, the upload counts as done, with a warning.
"""

from __future__ import annotations

import logging
import time

from pymavlink.dialects.v20 import common as mavlink

from ..errors import InputError
from ..mission.items import MISSION, Mission, MissionItem
from ..mission.wire import check_mission_type, item_from_message
from .commands import CommandError, send_command
from .exchange import _ITEMS, MAX_ITEMS, Exchange, ProgressFn, TransferReport
from .results import MissionTransferError, TransferResult
from .upload import Uploader

log = logging.getLogger(__name__)


class MissionClient(Uploader):
    """Mission transfers with the autopilot of ``link``: upload and partial writes
    (:class:`~.upload.Uploader`), download, clear, set-current. The timing arguments are
    :class:`~.exchange.MissionExchange`'s."""

    # -- download --------------------------------------------------------------------------
    def download(
        self, mission_type: int = MISSION, *, progress: ProgressFn | None = None, _phase: str = "download"
    ) -> Mission:
        """The vehicle's mission of ``mission_type``; raises MissionTransferError."""
        mt = check_mission_type(mission_type)
        t0 = time.monotonic()
        self.link.drain()
        rep = TransferReport("download", mt, 0)
        deadline = self._deadline(0)
        ex = Exchange(t0)

        def request_list():
            self.link.mav.mission_request_list_send(*self._ts(), mt)

        request_list()
        rep.sent += 1
        while True:
            m = self._await(
                ex,
                deadline,
                ("MISSION_COUNT", "MISSION_ACK"),
                mt,
                rep,
                request_list,
                "no MISSION_COUNT {waited} after MISSION_REQUEST_LIST",
            )
            if m.get_type() == "MISSION_ACK":
                self._ack_result(m, mt, "the request for the list")
                continue  # a stale ACK of something earlier
            self._answered(ex, time.monotonic())
            break
        n = m.count
        rep.count = n
        deadline = self._deadline(n)
        items: list[MissionItem] = []
        for seq in range(n):

            def request_item(seq=seq):
                self.link.mav.mission_request_int_send(*self._ts(), seq, mt)

            request_item()
            ex = Exchange(time.monotonic())
            rep.sent += 1
            while True:
                m = self._await(
                    ex,
                    deadline,
                    _ITEMS + ("MISSION_ACK",),
                    mt,
                    rep,
                    request_item,
                    f"no answer to the request for item {seq} of {n} {{waited}}",
                    cancel=True,
                )
                if m.get_type() == "MISSION_ACK":
                    self._ack_result(m, mt, f"the request for item {seq}")
                    continue
                if m.seq < seq:
                    continue  # a late duplicate of an item we already have
                if m.seq > seq:
                    self._fail(
                        TransferResult.PROTOCOL_ERROR,
                        mt,
                        f"the vehicle answered the request for item {seq} with item {m.seq}",
                    )
                self._answered(ex, time.monotonic())
                try:
                    items.append(item_from_message(m))
                except ValueError as e:  # a legacy MISSION_ITEM whose x/y do not fit int32 (NaN, too large)
                    self._fail(TransferResult.PROTOCOL_ERROR, mt, f"item {seq} cannot be read: {e}")
                break
            if progress is not None:
                progress(_phase, seq + 1, n)
        self.link.mav.mission_ack_send(*self._ts(), mavlink.MAV_MISSION_ACCEPTED, mt)
        rep.sent += 1
        rep.elapsed_s = time.monotonic() - t0
        if _phase == "download":
            self.last_report = rep
        return Mission(tuple(items), mt)

    # -- clear and set-current -------------------------------------------------------------
    def clear(self, mission_type: int = MISSION) -> TransferReport:
        """Clear the vehicle's mission of ``mission_type`` (MISSION_CLEAR_ALL)."""
        mt = check_mission_type(mission_type)
        t0 = time.monotonic()
        self.link.drain()
        rep = TransferReport("clear", mt, 0)
        deadline = self._deadline(0)
        ex = Exchange(t0)

        def clear_all():
            self.link.mav.mission_clear_all_send(*self._ts(), mt)

        clear_all()
        rep.sent += 1
        while True:
            m = self._await(
                ex, deadline, ("MISSION_ACK",), mt, rep, clear_all, "no MISSION_ACK to MISSION_CLEAR_ALL {waited}"
            )
            if self._ack_result(m, mt, "MISSION_CLEAR_ALL") is TransferResult.INVALID_SEQUENCE:
                continue
            self._answered(ex, time.monotonic())
            break
        rep.elapsed_s = time.monotonic() - t0
        self.last_report = rep
        return rep

    def set_current(self, seq: int) -> TransferReport:
        """Make item ``seq`` of the MISSION the current one: MAV_CMD_DO_SET_MISSION_CURRENT, confirmed
        by its COMMAND_ACK (ArduPilot; MISSION_SET_CURRENT is deprecated there, and its
        MISSION_CURRENT says seq 0 until the mission has run once), or, where the command is
        UNSUPPORTED (the PX4 of early 2026), the MISSION_SET_CURRENT message, confirmed by
        MISSION_CURRENT (PX4 drops it while a transfer is open, so it is sent again until then). A
        vehicle that will not go there fails with TIMEOUT (or DENIED for an index it does not have).
        The flight mode is not changed."""
        if not 0 <= int(seq) <= MAX_ITEMS:
            raise InputError("seq", seq, f"must be in 0..{MAX_ITEMS}")
        seq = int(seq)
        t0 = time.monotonic()
        rep = TransferReport("set_current", MISSION, 0)
        deadline = self._deadline(0)
        if self._command_set_current:
            try:
                send_command(
                    self.link,
                    mavlink.MAV_CMD_DO_SET_MISSION_CURRENT,
                    (seq, 0),
                    timeout_s=self.timeout_s,
                    retries=self.retries,
                )
                rep.sent += 1
            except CommandError as e:
                if e.result == mavlink.MAV_RESULT_DENIED:
                    raise MissionTransferError(
                        TransferResult.DENIED, MISSION, f"the vehicle has no item {seq}"
                    ) from None
                if e.result != mavlink.MAV_RESULT_UNSUPPORTED:
                    raise MissionTransferError(TransferResult.TIMEOUT, MISSION, str(e)) from None
                self._command_set_current = False  # remember: use the message from now on
        if not self._command_set_current:

            def send_set_current():
                self.link.mav.mission_set_current_send(*self._ts(), seq)

            ex = Exchange(time.monotonic())
            send_set_current()
            rep.sent += 1
            while True:
                m = self._await(
                    ex,
                    deadline,
                    ("MISSION_CURRENT",),
                    MISSION,
                    rep,
                    send_set_current,
                    f"the vehicle did not report item {seq} as current {{waited}}",
                )
                if m.seq == seq:
                    break
        rep.elapsed_s = time.monotonic() - t0
        self.last_report = rep
        return rep
