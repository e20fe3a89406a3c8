"""Threat intake of a flight: everything the two links received about threats, into the
threat feed, each outcome logged.

Sources: THREAT messages queued by the vehicle link's Inbox, and the ``--threats`` link's
queue (THREAT messages, committed FENCE uploads, THREATs refused by its signing check); THREATs
refused by the vehicle link's signing check are read from its SigningGuard. Each verdict becomes
a ``threat_accepted`` or ``threat_rejected`` event, except those shed by the rate limit, which
are counted and logged together at most once a second (``threats_rate_limited``), so a flood
cannot flood the log either.
"""

from __future__ import annotations

import time
from collections import Counter

from ..mavlink.dialect import MSG_ID_THREAT
from ..mavlink.signing import guard_of
from ..threats.intake import Reason
from ..threats.store import CHANGING


def threat_rejections(guard, seen: int) -> tuple[list, int]:
    """The THREAT messages ``guard`` (a SigningGuard) refused since it had refused ``seen``
    messages in all (those it still keeps in ``recent``), and its total now: the next ``seen``."""
    total = guard.counters.rejected
    new = total - seen
    recent = list(guard.recent)[-min(new, len(guard.recent)) :] if new > 0 else []
    return [r for r in recent if r.msg_id == MSG_ID_THREAT], total


class ThreatIntake:
    """Moves threat reports from ``inbox`` (and ``threat_link``, optional) into ``feed``,
    logging to ``events``; ``link``: the vehicle link (for its signing guard)."""

    def __init__(
        self, feed, events, inbox, link, threat_link=None, *, clock=time.monotonic, report_every_s: float = 1.0
    ):
        self.feed, self.events, self.inbox, self.link = feed, events, inbox, link
        self.threat_link = threat_link
        self.clock = clock
        self.report_every_s = report_every_s
        self._rate_limited = 0
        self._reported_at = -float("inf")
        self._vehicle_rejected_seen = 0

    def _log(self, verdicts, link_name: str) -> None:
        for v in verdicts:
            if v.reason is Reason.RATE_LIMITED:
                self._rate_limited += 1
                continue
            d = v.as_event()
            d["link"] = link_name
            self.events.write(d)

    def _fence(self, items, source, t) -> None:
        """A committed FENCE upload: each change it makes is logged (``threat_accepted``), the
        rest counted in one ``fence_received`` event (a fence of thousands of circles must not
        make thousands of lines)."""
        verdicts = self.feed.offer_fence(items, source=source, now_s=t)
        outcomes, refused = Counter(), Counter()
        for v in verdicts:
            if v.accepted:
                outcomes[str(v.outcome.kind)] += 1
                if v.outcome.kind in CHANGING:
                    self._log([v], "threats")
            else:
                refused[str(v.reason)] += 1
        self.events.emit("fence_received", items=len(items), source=source, outcomes=outcomes, refused=refused)

    def _signing(self, r, link_name: str) -> None:
        self.events.emit(
            "threat_rejected",
            reason=r.reason,
            link=link_name,
            source=([r.src_system, r.src_component] if r.src_system is not None else None),
            threat_id=None,
            detail="refused by the signing check",
        )

    def _vehicle_signing(self) -> None:
        g = guard_of(self.link.conn)
        if g is None:
            return
        rejected, self._vehicle_rejected_seen = threat_rejections(g, self._vehicle_rejected_seen)
        for r in rejected:
            self._signing(r, "vehicle")

    def take(self) -> int:
        """Take everything waiting; returns how many reports it took."""
        n = 0
        # on the vehicle link the planner is one ground station among others and a THREAT may be
        # addressed to the vehicle it flies: any target is taken (unless the feed's validator was
        # given own ids). On the threats link the planner is the addressee: 0 or its ids.
        for t, m in self.inbox.take_threats():
            self._log([self.feed.offer(m, now_s=t)], "vehicle")
            n += 1
        if self.threat_link is not None:
            own = (self.threat_link.system_id, self.threat_link.component_id)
            for entry in self.threat_link.take():
                kind, t = entry[0], entry[1]
                n += 1
                if kind == "threat":
                    self._log([self.feed.offer(entry[2], now_s=t, own=own)], "threats")
                elif kind == "fence":
                    self._fence(entry[2], entry[3], t)
                elif kind == "signing":
                    self._signing(entry[2], "threats")
        self._vehicle_signing()
        if self._rate_limited and self.clock() - self._reported_at >= self.report_every_s:
            self.flush()
        return n

    def flush(self) -> None:
        """Log the messages shed by the rate limit since the last report."""
        if self._rate_limited:
            self.events.emit("threats_rate_limited", count=self._rate_limited)
            self._rate_limited = 0
            self._reported_at = self.clock()
