"""The threat pipeline the replanner calls: rate limit, check, apply, coalesce into replan batches.

:class:`ThreatFeed` ties :class:`~.pacing.RateLimiter`, :class:`mavplan.threats.intake.ThreatValidator`,
:class:`mavplan.threats.store.ThreatSet` and :class:`~.pacing.Coalescer` together:

* :meth:`ThreatFeed.offer` takes one received THREAT message and returns a :class:`Verdict` at
  once (accepted and what it changed, or refused with the reason) for the event log. The rate
  limit comes first and costs a few dict operations, so a flood is shed before any
  validation or geodesy; a flood of updates to one id costs no memory, a flood of new ids
  stops at the store's ``max_threats``.
* :meth:`ThreatFeed.offer_fence` takes the items of a completed FENCE upload.
* :meth:`ThreatFeed.poll` returns a :class:`Batch` -- the new threat tuple to replan with --
  when one is due, else None. The first change of a quiet period (nothing pending, no batch
  for ``min_interval_s``) is due ``settle_s`` (5 ms) after the last change that follows it: a
  burst sent back to back arrives within that and stays one batch, and the replan starts at
  once. Changes that come while a replan runs (or soon after a batch) are coalesced: due
  ``quiet_s`` after the last of them, or ``max_delay_s`` after the first, and never sooner
  than ``min_interval_s`` after the previous batch. Changes that cancel out (add then remove)
  make none. :meth:`ThreatFeed.time_until_due`
  tells the loop how long it may block waiting for messages.

Times are seconds of a monotonic clock (``time.monotonic`` unless passed in), so tests and
benchmarks can drive the feed with their own time. Not thread-safe: one loop owns a feed.
"""

from __future__ import annotations

import logging
import time
from collections import Counter
from collections.abc import Iterable
from dataclasses import dataclass, field

from ..planning.scenario import Threat
from .intake import Reason, Rejected, ThreatValidator, ToEnu
from .pacing import Coalescer, RateLimiter
from .store import Kind, Outcome, ThreatSet

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Verdict:
    """What became of one report. ``accepted``: it passed the rate limit and the checks and the
    threat set took it (``outcome.kind``: ``added``, ``replaced``, ``removed``, ``cleared``,
    ``matched`` or, for a repeat, ``unchanged``). ``reason`` of a refused report:
    ``rate_limited``, ``stale`` or ``full`` (then ``outcome`` says what the set did), or a code of
    :data:`mavplan.threats.intake.REASONS` (then ``rejected`` has the field and the details).
    ``received_s``: when it was offered (monotonic s)."""

    accepted: bool
    received_s: float
    source: tuple[int, int] | None
    threat_id: int | None = None
    action: str | None = None
    outcome: Outcome | None = None
    reason: Reason | None = None
    rejected: Rejected | None = None

    @property
    def changed(self) -> bool:
        return self.outcome is not None and self.outcome.changed

    def as_event(self) -> dict:
        """A JSON-ready dict for the event log (``event``: ``threat_accepted``/``threat_rejected``)."""
        d: dict = {
            "event": "threat_accepted" if self.accepted else "threat_rejected",
            "source": list(self.source) if self.source else None,
            "threat_id": self.threat_id,
        }
        if self.action:
            d["action"] = self.action
        if self.outcome is not None:
            d["outcome"] = self.outcome.kind
            if self.outcome.key is not None:
                d["key"] = key_name(self.outcome.key)
            t = self.outcome.after
            if t is not None:
                d["threat"] = _threat_dict(t)
            if self.outcome.kind is Kind.CLEARED:
                d["count"] = self.outcome.count
        if not self.accepted:
            d["reason"] = self.reason
            if self.rejected is not None:
                d["field"] = self.rejected.field
                d["detail"] = str(self.rejected)
        return d


def key_name(key) -> int | str:
    """A threat-set key for logs: the id, or ``fence[3]`` / ``scenario[1]``."""
    if isinstance(key, tuple) and len(key) == 2:
        return f"{key[0]}[{key[1]}]"
    return key


def _verdict(now, source, tid, action, outcome: Outcome) -> Verdict:
    if outcome.kind in REFUSING:
        return Verdict(False, now, source, tid, action, outcome, reason=Reason(outcome.kind.value))
    return Verdict(True, now, source, tid, action, outcome)


#: Threat-set outcomes that refuse a report.
REFUSING = (Kind.STALE, Kind.FULL)


def _threat_dict(t: Threat) -> dict:
    return {
        "x_km": round(t.x_km, 6),
        "y_km": round(t.y_km, 6),
        "sigma_km": round(t.sigma_km, 6),
        "pk_max": round(t.pk_max, 6),
        "id": t.id,
    }


@dataclass(frozen=True)
class Batch:
    """Threat changes to replan for. ``threats``: the whole new threat tuple (pass it to
    ``Scenario.with_threats``). ``changes``: the changing outcomes since the last batch, at most
    ``Batch.MAX_CHANGES`` (``omitted`` counts the rest). ``first_s``/``last_s``: monotonic
    receive times of the first and last change (latency is measured from ``first_s``).
    ``revision``: the threat set's revision."""

    threats: tuple[Threat, ...]
    changes: tuple[Outcome, ...]
    omitted: int
    first_s: float
    last_s: float
    revision: int

    MAX_CHANGES = 256

    def as_event(self) -> dict:
        kinds = Counter(c.kind for c in self.changes)
        return {
            "event": "threats_changed",
            "threats": len(self.threats),
            "changes": dict(kinds),
            "omitted": self.omitted,
            "revision": self.revision,
        }


@dataclass
class FeedStats:
    """Counters of a feed, for the event log and tests."""

    offered: int = 0
    rate_limited: int = 0
    rejected: Counter = field(default_factory=Counter)
    outcomes: Counter = field(default_factory=Counter)
    fence_uploads: int = 0
    batches: int = 0
    batches_suppressed: int = 0

    def as_dict(self) -> dict:
        return {
            "offered": self.offered,
            "rate_limited": self.rate_limited,
            "rejected": dict(self.rejected),
            "outcomes": dict(self.outcomes),
            "fence_uploads": self.fence_uploads,
            "batches": self.batches,
            "batches_suppressed": self.batches_suppressed,
        }


class ThreatFeed:
    """The threat pipeline of one flight (module docstring).

    ``scenario``: gives the area, the origin and the initial threats. ``to_enu_km``: position
    conversion (default: :mod:`mavplan.geo` about the origin). ``validator_kw``: limits for
    :class:`ThreatValidator` (``margin_km``, ``max_sigma_km``, ``own_system``...).
    ``max_link_threats``: how many threats THREAT messages may add beyond the scenario's;
    ``max_fence_threats``: how many circles a FENCE upload may hold (a budget of its own).
    Rate limit: ``rate_hz``/``burst`` per sender, ``total_rate_hz``/``total_burst`` overall.
    Coalescing: ``settle_s``, ``quiet_s``, ``max_delay_s``, ``min_interval_s`` (module doc).
    """

    def __init__(
        self,
        scenario,
        to_enu_km: ToEnu | None = None,
        *,
        max_link_threats: int = 1000,
        max_fence_threats: int = 1000,
        rate_hz: float = 50.0,
        burst: float = 200.0,
        total_rate_hz: float = 200.0,
        total_burst: float = 400.0,
        max_sources: int = 64,
        quiet_s: float = 0.05,
        max_delay_s: float = 0.25,
        min_interval_s: float = 0.25,
        settle_s: float = 0.005,
        clock=time.monotonic,
        **validator_kw,
    ):
        self.clock = clock
        now = clock()
        self.validator = ThreatValidator.for_scenario(scenario, to_enu_km, **validator_kw)
        self.store = ThreatSet(
            scenario.threats,
            max_threats=len(scenario.threats) + int(max_link_threats),
            fence_level=self.validator.fence_level,
            max_fence=max_fence_threats,
        )
        self.limiter = RateLimiter(rate_hz, burst, total_rate_hz, total_burst, max_sources, now)
        self.coalescer = Coalescer(quiet_s, max_delay_s, min_interval_s, settle_s)
        self.stats = FeedStats()
        self._emitted = self.store.threats()
        self._changes: list[Outcome] = []
        self._omitted = 0

    @property
    def threats(self) -> tuple[Threat, ...]:
        """The threats as they stand now (batched or not)."""
        return self.store.threats()

    def _now(self, now_s):
        return self.clock() if now_s is None else float(now_s)

    def _record(self, outcome: Outcome, now: float) -> None:
        self.stats.outcomes[outcome.kind] += 1
        if outcome.changed:
            self.coalescer.note(now)
            if len(self._changes) < Batch.MAX_CHANGES:
                self._changes.append(outcome)
            else:
                self._omitted += 1

    def offer(self, msg, now_s: float | None = None, own: tuple[int, int] | None = None) -> Verdict:
        """Take one received THREAT message (decoded by the mavplan dialect); ``own``: the
        planner's (system, component) on the link it came in on (a THREAT addressed to other ids
        is refused as ``not_for_us``; None: the validator's own ids)."""
        if msg.get_type() != "THREAT":
            raise ValueError(f"ThreatFeed.offer takes THREAT messages, not {msg.get_type()}")
        now = self._now(now_s)
        self.stats.offered += 1
        try:
            source = (int(msg.get_srcSystem()), int(msg.get_srcComponent()))
        except Exception:
            source = None
        if not self.limiter.allow(source, now):
            self.stats.rate_limited += 1
            return Verdict(False, now, source, reason=Reason.RATE_LIMITED)
        checked = self.validator.threat_message(msg, own)
        if isinstance(checked, Rejected):
            self.stats.rejected[checked.reason] += 1
            return Verdict(False, now, source, checked.threat_id, reason=checked.reason, rejected=checked)
        outcome = self.store.apply(checked)
        self._record(outcome, now)
        return _verdict(now, source, checked.threat_id, checked.action, outcome)

    def offer_fence(
        self, items: Iterable, source: tuple[int, int] | None = None, now_s: float | None = None
    ) -> list[Verdict]:
        """Take the items of a completed FENCE upload (the whole new fence): one Verdict per
        fence threat the new fence no longer has (``removed``), one per exclusion circle
        (``added``, ``replaced``, ``unchanged``, ``matched``; refused if ``full``), one per
        refused item."""
        now = self._now(now_s)
        self.stats.fence_uploads += 1
        circles, rejected = self.validator.fence_items(items, source)
        result = self.store.set_fence(circles)
        verdicts = []
        for o in result.removed + result.circles:
            self._record(o, now)
            verdicts.append(_verdict(now, source, None, "fence", o))
        for r in rejected:
            self.stats.rejected[r.reason] += 1
            verdicts.append(Verdict(False, now, source, None, "fence", reason=r.reason, rejected=r))
        return verdicts

    def seen(self, now_s: float | None = None) -> None:
        """Reports were taken just now (see :meth:`~.pacing.Coalescer.seen`)."""
        self.coalescer.seen(self._now(now_s))

    def time_until_due(self, now_s: float | None = None) -> float | None:
        """Seconds until :meth:`poll` will return a batch (0 if now); None if nothing is pending."""
        due = self.coalescer.due_at()
        if due is None:
            return None
        return max(0.0, due - self._now(now_s))

    def poll(self, now_s: float | None = None) -> Batch | None:
        """The batch of threat changes due now, or None (nothing pending, not yet due, or the
        changes cancelled out)."""
        now = self._now(now_s)
        span = self.coalescer.take(now)
        if span is None:
            return None
        threats = self.store.threats()
        changes, omitted = tuple(self._changes), self._omitted
        self._changes, self._omitted = [], 0
        if threats == self._emitted:
            self.stats.batches_suppressed += 1
            return None
        self._emitted = threats
        self.stats.batches += 1
        log.info("threat batch: %d changes, %d threats in all", len(changes) + omitted, len(threats))
        return Batch(threats, changes, omitted, span[0], span[1], self.store.revision)

    @property
    def memory_items(self) -> int:
        """Entries held in the feed's tables (bounded by its limits)."""
        return self.store.memory_items + len(self.limiter) + len(self._changes)
