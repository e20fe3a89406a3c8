"""One side of the mission protocol's exchanges, as the ground station sees them: the resend
timing (adaptive, :mod:`.retry`), the patience and the deadline of an operation, cancelling,
failing with a :class:`~.results.TransferResult`, and the report of an operation. The
operations themselves (upload, download, clear, set-current) are :class:`.transfer.MissionClient`.

Timeouts and retries follow the protocol guide and QGroundControl (1.5 s, 5 retries), with one
refinement: the wait before a resend adapts to the link (RFC 6298's smoothed round-trip time
plus four deviations, Karn's rule, between ``min_timeout_s`` = 0.03 s and ``timeout_s`` = 1.5 s),
so a fast link recovers a lost message in a fraction of a second. An operation gives up when
nothing new has come for ``timeout_s * (retries + 1)`` (9 s by default: QGC's five retries of
1.5 s), and is bounded by a deadline (by default 30 s + 0.25 s per item).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, field

from pymavlink.dialects.v20 import common as mavlink

from ..errors import InputError
from ..mission.items import MISSION, MissionItem
from ..mission.wire import item_int_fields
from .connection import Link, LinkError
from .results import MissionTransferError, TransferResult
from .retry import Exchange, RttEstimator

log = logging.getLogger(__name__)

#: progress(phase, done, total): phase is "upload", "download" or "verify"; done/total in items.
ProgressFn = Callable[[str, int, int], None]

_REQUESTS = ("MISSION_REQUEST_INT", "MISSION_REQUEST")
_ITEMS = ("MISSION_ITEM_INT", "MISSION_ITEM")
MAX_ITEMS = 65535
DEFAULT_TIMEOUT_S = 1.5
DEFAULT_RETRIES = 5
DEFAULT_MIN_TIMEOUT_S = 0.03
#: MISSION_ACK OPERATION_CANCELLED is sent this many times when an upload is abandoned.
CANCEL_COPIES = 3


@dataclass
class TransferReport:
    """What a completed operation took: ``elapsed_s`` wall time in seconds, ``sent`` messages
    sent by us, ``resent`` of them sent again (retries and re-requests)."""

    operation: str
    mission_type: int
    count: int
    elapsed_s: float = 0.0
    sent: int = 0
    resent: int = 0
    verified: bool = False
    verify_s: float = 0.0
    warnings: list[str] = field(default_factory=list)


class MissionExchange:
    """The exchanges of mission transfers with the autopilot of ``link`` (see the module doc).

    ``timeout_s``: the longest wait before a resend (s); ``min_timeout_s``: the shortest (the
    wait adapts to the measured round trip in between); ``retries``: the transfer gives up
    after ``timeout_s * (retries + 1)`` s without progress; ``deadline_s``: bound on one whole
    operation (s), by default ``30 + 0.25 * count``. Tests and benchmarks scale them down.
    """

    def __init__(
        self,
        link: Link,
        *,
        timeout_s: float = DEFAULT_TIMEOUT_S,
        retries: int = DEFAULT_RETRIES,
        min_timeout_s: float = DEFAULT_MIN_TIMEOUT_S,
        deadline_s: float | None = None,
    ):
        if not timeout_s > 0:
            raise InputError("timeout_s", timeout_s, "must be > 0")
        if not 0 < min_timeout_s <= timeout_s:
            raise InputError("min_timeout_s", min_timeout_s, "must be in (0, timeout_s]")
        if retries < 0:
            raise InputError("retries", retries, "must be >= 0")
        if deadline_s is not None and not deadline_s > 0:
            raise InputError("deadline_s", deadline_s, "must be > 0")
        self.link = link
        self.timeout_s = float(timeout_s)
        self.retries = int(retries)
        self.deadline_s = deadline_s
        self._abandoned: set[int] = set()  # mission types whose last upload failed here
        self._command_set_current = True  # MAV_CMD_DO_SET_MISSION_CURRENT, until UNSUPPORTED
        self.rtt = RttEstimator(min_timeout_s, timeout_s)
        self.last_report: TransferReport | None = None

    @property
    def patience_s(self) -> float:
        """How long a transfer waits without progress before it fails (s)."""
        return self.timeout_s * (self.retries + 1)

    def _deadline(self, count: int) -> float:
        span = self.deadline_s if self.deadline_s is not None else 30.0 + 0.25 * count
        return time.monotonic() + span

    def _recv(self, ex: Exchange, deadline: float, types, mission_type: int):
        """The next message of ``types`` about ``mission_type`` (another type's are dropped),
        waiting until a resend is due (the adaptive timeout), the patience runs out, or the
        deadline; None then."""
        while True:
            now = time.monotonic()
            wait = min(self.timeout_s, self.rtt.rto_s * ex.backoff)
            end = min(ex.sent_at + wait, ex.progress_at + self.patience_s, deadline)
            if end <= now:
                return None
            try:
                m = self.link.recv(end - now, types)
            except LinkError as e:
                raise MissionTransferError(TransferResult.LINK_ERROR, mission_type, str(e)) from None
            if m is None:
                return None
            if getattr(m, "mission_type", MISSION) == mission_type or m.get_type() == "MISSION_CURRENT":
                return m

    def _answered(self, ex: Exchange, now: float) -> None:
        if not ex.resent:
            self.rtt.sample(now - ex.sent_at)

    def _out_of_time(self, ex: Exchange, deadline: float) -> str | None:
        now = time.monotonic()
        if now >= deadline:
            return "deadline"
        if now - ex.progress_at >= self.patience_s:
            return "patience"
        return None

    def _ts(self):
        return self.link.target_system, self.link.target_component

    def _send_item(self, item: MissionItem) -> None:
        self.link.mav.mission_item_int_send(*self._ts(), *item_int_fields(item))

    def _cancel(self, mission_type: int, copies: int = 1) -> None:
        """Tell the vehicle we abandon the operation (MISSION_ACK OPERATION_CANCELLED),
        ``copies`` times (a lossy link may drop some)."""
        try:
            for _ in range(copies):
                self.link.mav.mission_ack_send(*self._ts(), mavlink.MAV_MISSION_OPERATION_CANCELLED, mission_type)
        except OSError:  # pragma: no cover
            pass

    def _fail(self, result: TransferResult, mission_type: int, detail: str, cancel: bool = True):
        log.info("transfer failed: %s: %s", result.name, detail)
        if cancel:
            self._cancel(mission_type, CANCEL_COPIES)
        raise MissionTransferError(result, mission_type, detail)

    def _ack_result(self, m, mt: int, answered: str) -> TransferResult:
        """The result of MISSION_ACK ``m``. An error other than INVALID_SEQUENCE (which
        ArduPilot sends for a duplicate) fails the operation, saying what it ``answered``."""
        result = TransferResult.from_mav(m.type)
        if result not in (TransferResult.SUCCESS, TransferResult.INVALID_SEQUENCE):
            self._fail(
                result, mt, f"the vehicle answered {answered} with {result.value} ({result.description})", cancel=False
            )
        return result

    def _waited(self, why: str) -> str:
        if why == "deadline":
            return "within the deadline"
        return f"for {self.patience_s:g} s"

    def _await(
        self,
        ex: Exchange,
        deadline: float,
        types,
        mt: int,
        rep: TransferReport,
        resend,
        timeout_detail: str,
        cancel: bool = False,
    ):
        """The next message of ``types``; on silence ``resend()`` (counted in ``rep``) until the
        patience or the deadline runs out, then fail with TIMEOUT and ``timeout_detail``, in
        which ``{waited}`` says how long was waited."""
        while True:
            m = self._recv(ex, deadline, types, mt)
            if m is not None:
                return m
            why = self._out_of_time(ex, deadline)
            if why is not None:
                self._fail(
                    TransferResult.TIMEOUT, mt, timeout_detail.replace("{waited}", self._waited(why)), cancel=cancel
                )
            log.debug("%s: no answer in %.3f s, resending", rep.operation, time.monotonic() - ex.sent_at)
            resend()
            ex.sent(time.monotonic(), True)
            rep.sent += 1
            rep.resent += 1
