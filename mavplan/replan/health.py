"""The health of a flight's links, checked each turn of the replan loop: the autopilot's
silence (``link_lost`` after ``link_lost_s`` without a message from it, ``link_restored`` when it
is heard again) and the threads the flight depends on (the ``--threats`` link, the embedded
simulated vehicle). No message ends those threads (:mod:`mavplan.mavlink.handler_errors`); should
one end anyway, it is logged once as ``link_failed`` with the link's name and the reason, and
kept for the summary. The embedded vehicle's failure ends the flight (:attr:`LinkHealth.fatal`):
nothing flies any more; the threats link's does not (the vehicle flies on, no more threats come
from that link).
"""

from __future__ import annotations

import logging

log = logging.getLogger(__name__)

#: The link whose failure ends the flight.
VEHICLE = "vehicle"


def failure_reason(worker) -> str:
    """Why ``worker``'s thread ended: its exception, or that it ended without one."""
    e = getattr(worker, "error", None)
    return f"{type(e).__name__}: {e}" if e is not None else "its thread ended"


class LinkHealth:
    """See the module doc. ``workers``: name -> a started worker (``running``, ``error``) or None;
    ``inbox``: the vehicle link's :class:`~.vehicle_link.Inbox` (``last_rx_s``)."""

    def __init__(self, events, inbox, *, link_lost_s: float, clock, workers: dict):
        self.events, self.inbox, self.clock = events, inbox, clock
        self.link_lost_s = link_lost_s
        self.workers = {name: w for name, w in workers.items() if w is not None}
        self.failures: list[dict] = []
        self._failed: set[str] = set()
        self._lost = False

    @property
    def fatal(self) -> bool:
        """Whether a link the flight cannot do without failed (the embedded vehicle)."""
        return VEHICLE in self._failed

    def check(self) -> None:
        """Log what changed since the last check (see the module doc)."""
        silent_s = self.clock() - self.inbox.last_rx_s
        if not self._lost and silent_s > self.link_lost_s:
            self._lost = True
            self.events.emit("link_lost", silent_s=silent_s)
        elif self._lost and silent_s <= self.link_lost_s:
            self._lost = False
            self.events.emit("link_restored")
        for name, w in self.workers.items():
            if name in self._failed or w.running:
                continue
            self._failed.add(name)
            reason = failure_reason(w)
            log.error("the %s link failed: %s", name, reason)
            e = self.events.emit("link_failed", link=name, reason=reason, fatal=name == VEHICLE)
            self.failures.append({k: e[k] for k in ("link", "reason", "t_s")})
