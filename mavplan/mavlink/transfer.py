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
sequence on download is a PROTOCOL_ERROR.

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
from .compare import mission_differences
from .exchange import _ITEMS, _REQUESTS, MAX_ITEMS, Exchange, MissionExchange, ProgressFn, TransferReport
from .results import MissionTransferError, TransferResult

log = logging.getLogger(__name__)


class MissionClient(MissionExchange):
    """Mission transfers with the autopilot of ``link``: upload, download, clear, set-current.
    The timing arguments are :class:`~.exchange.MissionExchange`'s."""

    # -- upload ----------------------------------------------------------------------------
    def upload(self, mission: Mission, *, verify: bool = False, progress: ProgressFn | None = None) -> TransferReport:
        """Send ``mission`` (its items as they are, of its mission type). With ``verify``,
        download it again and compare. Returns the report; raises MissionTransferError."""
        mt = check_mission_type(mission.mission_type)
        n = len(mission)
        if n > MAX_ITEMS:
            raise InputError("mission", n, f"at most {MAX_ITEMS} items fit the protocol")
        t0 = time.monotonic()
        deadline = self._deadline(n)
        rep = TransferReport("upload", mt, n)
        self.link.drain()
        ex = Exchange(t0)
        if mt in self._abandoned:
            # Our last upload of this type failed: the vehicle may still hold it open (if every
            # MISSION_ACK OPERATION_CANCELLED was lost); end it, it must not take our new items.
            self._cancel(mt)
            self._abandoned.discard(mt)
        try:
            ack_missing = self._upload_items(mission, mt, n, rep, ex, deadline, progress)
        except MissionTransferError:
            self._abandoned.add(mt)
            raise
        rep.elapsed_s = time.monotonic() - t0
        if ack_missing:
            if not verify:
                self._fail(
                    TransferResult.TIMEOUT,
                    mt,
                    f"all {n} items sent but no final MISSION_ACK {self._waited('patience')}",
                    cancel=False,
                )
            rep.warnings.append("no final MISSION_ACK; the read-back decides")
            log.warning("upload: all %d items sent but no final MISSION_ACK; reading back", n)
        if verify:
            tv = time.monotonic()
            try:
                got = self.download(mt, progress=progress, _phase="verify")
            except MissionTransferError as e:
                done = "all items sent, no final MISSION_ACK" if ack_missing else "the vehicle accepted the upload"
                raise MissionTransferError(e.result, mt, f"{done}, but the read-back failed: {e.detail}") from None
            diffs = mission_differences(mission, got, profile=self.link.profile)
            rep.verify_s = time.monotonic() - tv
            if diffs:
                extra = " (and no final MISSION_ACK)" if ack_missing else ""
                raise MissionTransferError(
                    TransferResult.VERIFY_FAILED, mt, "read-back differs" + extra + ": " + "; ".join(diffs)
                )
            rep.verified = True
            if ack_missing:
                rep.warnings[-1] = "no final MISSION_ACK, but the read-back equals the mission sent"
        self.last_report = rep
        return rep

    def _upload_items(
        self, mission: Mission, mt: int, n: int, rep: TransferReport, ex: Exchange, deadline: float, progress
    ) -> bool:
        """The protocol of an upload up to the final ACK; True when that ACK never came."""
        sent: set[int] = set()
        last_sent: int | None = None
        noted = ""
        ack_missing = False
        self.link.mav.mission_count_send(*self._ts(), n, mt)
        rep.sent += 1
        while True:
            m = self._recv(ex, deadline, _REQUESTS + ("MISSION_ACK",), mt)
            if m is None:
                why = self._out_of_time(ex, deadline)
                if why is not None:
                    if last_sent is None:
                        self._fail(
                            TransferResult.TIMEOUT,
                            mt,
                            f"no MISSION_REQUEST for item 0 {self._waited(why)} after MISSION_COUNT{noted}",
                        )
                    if len(sent) < n:
                        self._fail(
                            TransferResult.TIMEOUT,
                            mt,
                            f"the vehicle stopped requesting items: {len(sent)} of {n} sent, "
                            f"no request for a new one {self._waited(why)}{noted}",
                        )
                    ack_missing = True
                    break
                if last_sent is None:
                    log.debug("upload: no request for item 0, resending MISSION_COUNT %d", n)
                    self.link.mav.mission_count_send(*self._ts(), n, mt)
                else:
                    log.debug("upload: no request after item %d, resending it", last_sent)
                    self._send_item(mission[last_sent])
                ex.sent(time.monotonic(), True, backoff=last_sent is None)
                rep.sent += 1
                rep.resent += 1
                continue
            now = time.monotonic()
            if m.get_type() == "MISSION_ACK":
                result = TransferResult.from_mav(m.type)
                if result is TransferResult.INVALID_SEQUENCE:
                    noted = " (the vehicle had answered an item with MAV_MISSION_INVALID_SEQUENCE)"
                    log.info("upload: MAV_MISSION_INVALID_SEQUENCE after item %s, going on", last_sent)
                    continue
                if result is not TransferResult.SUCCESS:
                    where = "before item 0" if last_sent is None else f"after item {last_sent}"
                    self._fail(
                        result, mt, f"the vehicle answered {result.value} {where} ({result.description})", cancel=False
                    )
                if len(sent) < n:
                    self._fail(
                        TransferResult.PROTOCOL_ERROR,
                        mt,
                        f"the vehicle sent MISSION_ACK ACCEPTED after {len(sent)} of {n} "
                        f"items; it cannot have the whole mission",
                        cancel=False,
                    )
                self._answered(ex, now)
                break
            seq = m.seq
            if last_sent is None and seq != 0:
                # Before item 0 is asked for, a request for another item belongs to an older
                # upload the vehicle has not given up yet (our MISSION_COUNT has not reached
                # it): answering would mix that upload's items with ours. The vehicle asks
                # for item 0 once our COUNT arrives (or re-asks after a wrong first request).
                continue
            if seq >= n:
                self._fail(TransferResult.PROTOCOL_ERROR, mt, f"the vehicle requested item {seq} of a {n}-item mission")
            if seq not in sent and (last_sent is None or seq == last_sent + 1):
                self._answered(ex, now)  # an answer to what we sent, not the vehicle's re-request
            self._send_item(mission[seq])
            ex.sent(time.monotonic(), False)
            rep.sent += 1
            if seq in sent:
                rep.resent += 1
            else:
                sent.add(seq)
                ex.progress_at = now
                if progress is not None:
                    progress("upload", len(sent), n)
            last_sent = seq

        return ack_missing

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
                items.append(item_from_message(m))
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
        """Make item ``seq`` of the MISSION the current one (MISSION_SET_CURRENT, confirmed by
        the vehicle's MISSION_CURRENT). A vehicle that will not go there fails with TIMEOUT."""
        if not 0 <= int(seq) <= MAX_ITEMS:
            raise InputError("seq", seq, f"must be in 0..{MAX_ITEMS}")
        seq = int(seq)
        t0 = time.monotonic()
        rep = TransferReport("set_current", MISSION, 0)
        deadline = self._deadline(0)
        ex = Exchange(t0)

        def send_set_current():
            self.link.mav.mission_set_current_send(*self._ts(), seq)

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
