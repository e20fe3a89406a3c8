"""The ground-station side of a mission upload: the whole mission (MISSION_COUNT) or a part of
it written in place (MISSION_WRITE_PARTIAL_LIST), each optionally read back and verified.

The vehicle pulls each item with MISSION_REQUEST_INT or the legacy MISSION_REQUEST (ArduPilot
asks with it), both answered with MISSION_ITEM_INT; it ends with MISSION_ACK. What is resent on
silence is what the vehicle may have missed: the MISSION_COUNT (or the partial list) until the
first item is requested, then the last item sent, which also makes PX4 repeat a lost final ACK.
ArduPilot answers that repeat with MAV_MISSION_ERROR instead, as an item that comes when no
upload is open (``GCS_Common.cpp`` handle_mission_item): so an ERROR that comes after every
item was sent and the last one was sent again means "the final ACK was lost", and the read-back
decides. An upload that fails is cancelled at the vehicle with MISSION_ACK OPERATION_CANCELLED
(PX4 then keeps its old mission; ArduPilot ignores it and keeps what it has written).

Before ArduPilot's mission store is up (the first ~2.5 s after boot) a MISSION_COUNT gets
MAV_MISSION_NO_SPACE with the text "Only 0 items are supported": with ``ready_wait_s`` the
upload is tried again until then.

Partial writes (ArduPilot only, ``MissionItemProtocol::handle_mission_write_partial_list``)
replace items ``start`` ... ``end`` in place; ``end`` may be the vehicle's item count (the item
is appended), not more, so a mission longer than the vehicle's grows one item per write.
Nothing before ``start`` is touched, which is what a replan in flight needs on an autopilot
that does not commit uploads atomically (``docs/link.md``).
"""

from __future__ import annotations

import logging
import re
import time

from ..errors import InputError
from ..mission.items import Mission
from ..mission.wire import check_mission_type
from .compare import mission_differences
from .exchange import _REQUESTS, MAX_ITEMS, Exchange, MissionExchange, ProgressFn, TransferReport
from .results import MissionTransferError, TransferResult

log = logging.getLogger(__name__)

_ONLY_N = re.compile(r"Only (\d+) items are supported")
#: How long to wait between tries of an upload the vehicle is not ready for (s).
NOT_READY_RETRY_S = 0.5


class Uploader(MissionExchange):
    """Uploads: :meth:`upload` (the whole mission) and :meth:`write_partial` (a part in place)."""

    def upload(
        self, mission: Mission, *, verify: bool = False, progress: ProgressFn | None = None, ready_wait_s: float = 0.0
    ) -> TransferReport:
        """Send ``mission`` (its items as they are, of its mission type). With ``verify``,
        download it again and compare with what the autopilot stores of it. ``ready_wait_s``:
        how long to keep trying while the vehicle answers "not ready" (see the module doc).
        Returns the report; raises MissionTransferError."""
        mt = check_mission_type(mission.mission_type)
        if len(mission) > MAX_ITEMS:
            raise InputError("mission", len(mission), f"at most {MAX_ITEMS} items fit the protocol")
        t0 = time.monotonic()
        while True:
            try:
                return self._write(mission, mt, None, verify, progress, t0)
            except MissionTransferError as e:
                if not (e.result is TransferResult.NO_SPACE and self._not_ready(t0, len(mission))):
                    raise
                if time.monotonic() - t0 + NOT_READY_RETRY_S > ready_wait_s:
                    raise
                log.info("upload: the vehicle is not ready for a mission yet, trying again")
                self.link.idle(NOT_READY_RETRY_S)

    def write_partial(
        self,
        mission: Mission,
        start: int,
        vehicle_count: int,
        *,
        verify: bool = False,
        progress: ProgressFn | None = None,
    ) -> TransferReport:
        """Write items ``start`` ... of ``mission`` in place on a vehicle that holds
        ``vehicle_count`` items and the same items as ``mission`` before ``start``
        (MISSION_WRITE_PARTIAL_LIST; ArduPilot). ``mission`` must not be shorter than what the
        vehicle holds: a partial write cannot shorten a mission. With ``verify`` the whole
        mission is read back and compared."""
        mt = check_mission_type(mission.mission_type)
        n = len(mission)
        if not 0 < start < n:
            raise InputError("start", start, f"must be in 1..{n - 1} (item 0 is home)")
        if n < vehicle_count:
            raise InputError("mission", n, f"a partial write cannot shorten the vehicle's {vehicle_count} items")
        if start > vehicle_count:
            raise InputError("start", start, f"must be at most the vehicle's item count {vehicle_count}")
        t0 = time.monotonic()
        # the first list replaces start .. the last item the vehicle has and may append one;
        # each further list appends one item
        chunks = [(start, min(n - 1, vehicle_count))]
        while chunks[-1][1] < n - 1:
            chunks.append((chunks[-1][1] + 1, chunks[-1][1] + 1))
        rep = None
        for i, (a, b) in enumerate(chunks):
            rep_i = self._write(mission, mt, (a, b), verify and i == len(chunks) - 1, progress, t0)
            if rep is None:
                rep = rep_i
            else:
                rep.sent += rep_i.sent
                rep.resent += rep_i.resent
                rep.warnings += rep_i.warnings
                rep.verified, rep.verify_s = rep_i.verified, rep_i.verify_s
        rep.operation, rep.count, rep.elapsed_s = "write_partial", b - start + 1, time.monotonic() - t0
        self.last_report = rep
        return rep

    # -- one exchange: MISSION_COUNT or a partial list, the items, the ACK, the read-back -----
    def _not_ready(self, since_s: float, count: int) -> bool:
        """After NO_SPACE: whether the vehicle only is not ready yet. ArduPilot says "Only N
        items are supported", N = 0 (or another size the mission fits) before its storage is up;
        a text with 0 < N < ``count`` means the mission is too big. The text may come just after
        the ACK, or not at all."""
        watch = self.link.watch
        if watch is None:
            return False
        self.link.idle(0.2)
        sizes = [int(m.group(1)) for t in watch.texts_since(since_s) if (m := _ONLY_N.search(t))]
        log.debug("upload: NO_SPACE; the vehicle said it takes %s items", sizes or "?")
        return not sizes or sizes[-1] == 0 or sizes[-1] >= count

    def _write(self, mission: Mission, mt: int, part, verify: bool, progress, t0: float) -> TransferReport:
        n = len(mission)
        first, last = (0, n - 1) if part is None else part
        deadline = self._deadline(last - first + 1)
        rep = TransferReport("upload" if part is None else "write_partial", mt, last - first + 1)
        self.link.drain()
        ex = Exchange(time.monotonic())
        if mt in self._abandoned:
            # Our last upload of this type failed: the vehicle may still hold it open (if every
            # MISSION_ACK OPERATION_CANCELLED was lost); end it, it must not take our new items.
            self._cancel(mt)
            self._abandoned.discard(mt)
        try:
            ack_missing = self._send_items(mission, mt, part, rep, ex, deadline, progress)
        except MissionTransferError:
            self._abandoned.add(mt)
            raise
        rep.elapsed_s = time.monotonic() - t0
        if ack_missing:
            if not verify:
                self._fail(
                    TransferResult.TIMEOUT,
                    mt,
                    f"all {last - first + 1} items sent but no final MISSION_ACK {self._waited('patience')}",
                    cancel=False,
                )
            rep.warnings.append("no final MISSION_ACK; the read-back decides")
            log.warning("upload: all items sent but no final MISSION_ACK; reading back")
        if verify:
            self._verify(mission, mt, rep, ack_missing, progress)
        self.last_report = rep
        return rep

    def _verify(self, mission: Mission, mt: int, rep: TransferReport, ack_missing: bool, progress) -> None:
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

    def _open(self, mt: int, n: int, part) -> None:
        if part is None:
            self.link.mav.mission_count_send(*self._ts(), n, mt)
        else:
            self.link.mav.mission_write_partial_list_send(*self._ts(), part[0], part[1], mt)

    def _send_items(self, mission, mt, part, rep, ex, deadline, progress) -> bool:
        """The protocol up to the final ACK (``part``: None for the whole mission, else the
        (first, last) seqs of a partial write); True when that ACK never came (or was lost)."""
        n = len(mission)
        first, last = (0, n - 1) if part is None else part
        count = last - first + 1
        sent: set[int] = set()
        last_sent: int | None = None
        resent_last = False  # the last item was sent again (silence after every item)
        noted = ""
        self._open(mt, n, part)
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
                            f"no MISSION_REQUEST for item {first} "
                            f"{self._waited(why)} after the request to write{noted}",
                        )
                    if len(sent) < count:
                        self._fail(
                            TransferResult.TIMEOUT,
                            mt,
                            f"the vehicle stopped requesting items: {len(sent)} of "
                            f"{count} sent, no request for a new one {self._waited(why)}{noted}",
                        )
                    return True
                if last_sent is None:
                    log.debug("upload: no request for item %d, asking to write again", first)
                    self._open(mt, n, part)
                else:
                    log.debug("upload: no request after item %d, resending it", last_sent)
                    self._send_item(mission[last_sent])
                    resent_last = len(sent) == count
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
                if result is TransferResult.ERROR and resent_last:
                    log.info("upload: MAV_MISSION_ERROR to the repeated last item: the final ACK was lost")
                    return True
                if result is not TransferResult.SUCCESS:
                    where = f"before item {first}" if last_sent is None else f"after item {last_sent}"
                    self._fail(
                        result, mt, f"the vehicle answered {result.value} {where} ({result.description})", cancel=False
                    )
                if len(sent) < count:
                    self._fail(
                        TransferResult.PROTOCOL_ERROR,
                        mt,
                        f"the vehicle sent MISSION_ACK ACCEPTED after "
                        f"{len(sent)} of {count} items; it cannot have the whole mission",
                        cancel=False,
                    )
                self._answered(ex, now)
                return False
            seq = m.seq
            if last_sent is None and seq != first:
                # Before the first item is asked for, a request for another belongs to an older
                # upload the vehicle has not given up yet (our request has not reached it):
                # answering would mix that upload's items with ours. The vehicle asks for the
                # first item once our request arrives (or re-asks after a wrong first request).
                continue
            if not first <= seq <= last:
                self._fail(
                    TransferResult.PROTOCOL_ERROR,
                    mt,
                    f"the vehicle requested item {seq} when items {first}..{last} were written",
                )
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
                    progress("upload", len(sent), count)
            last_sent = seq
