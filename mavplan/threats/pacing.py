"""The pace of threat input: a rate limit per sender and overall (:class:`RateLimiter`, token
buckets), and when changes make a replan batch (:class:`Coalescer`). Times are seconds of a
monotonic clock, passed in; see :mod:`.feed` for how the feed uses them."""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Hashable


class TokenBucket:
    """``rate_hz`` tokens a second, at most ``burst`` stored; one token per message."""

    __slots__ = ("rate_hz", "burst", "tokens", "t")

    def __init__(self, rate_hz: float, burst: float, now_s: float):
        if not (rate_hz > 0 and burst >= 1):
            raise ValueError("rate_hz must be > 0 and burst >= 1")
        self.rate_hz = float(rate_hz)
        self.burst = float(burst)
        self.tokens = float(burst)
        self.t = float(now_s)

    def _refill(self, now_s: float) -> None:
        if now_s > self.t:
            self.tokens = min(self.burst, self.tokens + (now_s - self.t) * self.rate_hz)
            self.t = now_s

    def allow(self, now_s: float) -> bool:
        self._refill(now_s)
        if self.tokens >= 1.0:
            self.tokens -= 1.0
            return True
        return False


class RateLimiter:
    """A token bucket per sender (system, component) and one for all senders together.

    At most ``max_sources`` sender buckets are kept (least recently seen dropped), so spoofed
    sender ids cannot grow memory; the shared bucket bounds the total rate whatever the ids.
    """

    def __init__(
        self,
        rate_hz: float = 50.0,
        burst: float = 200.0,
        total_rate_hz: float = 200.0,
        total_burst: float = 400.0,
        max_sources: int = 64,
        now_s: float = 0.0,
    ):
        self.rate_hz, self.burst = rate_hz, burst
        self.max_sources = int(max_sources)
        self._total = TokenBucket(total_rate_hz, total_burst, now_s)
        self._sources: OrderedDict[Hashable, TokenBucket] = OrderedDict()

    def allow(self, source: Hashable, now_s: float) -> bool:
        b = self._sources.get(source)
        if b is None:
            b = self._sources[source] = TokenBucket(self.rate_hz, self.burst, now_s)
            while len(self._sources) > self.max_sources:
                self._sources.popitem(last=False)
        else:
            self._sources.move_to_end(source)
        if not b.allow(now_s):
            return False
        return self._total.allow(now_s)

    def __len__(self) -> int:
        return len(self._sources)


class Coalescer:
    """Decides when pending changes make a batch (see the module docstring)."""

    def __init__(
        self, quiet_s: float = 0.05, max_delay_s: float = 0.25, min_interval_s: float = 0.25, settle_s: float = 0.005
    ):
        self.quiet_s, self.max_delay_s, self.min_interval_s = quiet_s, max_delay_s, min_interval_s
        self.settle_s = settle_s
        self.settling = False  # the pending changes opened a quiet period
        self.first_s: float | None = None
        self.last_s: float | None = None
        self.last_batch_s: float | None = None

    @property
    def pending(self) -> bool:
        return self.first_s is not None

    def note(self, now_s: float) -> None:
        if self.first_s is None:
            self.first_s = now_s
            self.settling = self.last_batch_s is None or now_s - self.last_batch_s >= self.min_interval_s
        self.last_s = now_s

    def due_at(self) -> float | None:
        """Monotonic time when the pending changes are due; None if nothing is pending."""
        if self.first_s is None:
            return None
        if self.settling:
            return min(self.last_s + self.settle_s, self.first_s + self.max_delay_s)
        t = min(self.last_s + self.quiet_s, self.first_s + self.max_delay_s)
        if self.last_batch_s is not None:
            t = max(t, self.last_batch_s + self.min_interval_s)
        return t

    def seen(self, now_s: float) -> None:
        """More reports were taken at ``now_s`` (they may have been received well before, while
        the loop was busy): the quiet time counts from now."""
        if self.first_s is not None:
            self.last_s = max(self.last_s, now_s)

    def take(self, now_s: float) -> tuple[float, float] | None:
        """(first_s, last_s) of the pending changes if due at ``now_s`` (and reset), else None."""
        due = self.due_at()
        if due is None or now_s < due:
            return None
        span = (self.first_s, self.last_s)
        self.first_s = self.last_s = None
        self.last_batch_s = now_s
        return span
